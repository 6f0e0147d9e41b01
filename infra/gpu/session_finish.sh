#!/usr/bin/env bash
# GPU session, last call: the training jobs finished (session_wait.sh), the models packed into $OUT
# (files under 16 MB), then the GPU benchmarks and the held-out evaluation (run_benches.sh), each at most
# BENCH_LIMIT s (default 180: a slow one must not cost the models); TRAIN_BENCH_FLAGS default --compile.
#   BENCH_LIMIT=80 TRAIN_BENCH_FLAGS= bash infra/gpu/session_finish.sh WAIT_SECONDS
set -uo pipefail
bash infra/gpu/session_wait.sh ${1:-420}
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
cd /root/repo; mkdir -p /root/bench
bash infra/gpu/pack_models.sh  # the models first
LIMIT=${BENCH_LIMIT:-180}; TRAIN_BENCH_FLAGS=${TRAIN_BENCH_FLAGS---compile}
source infra/gpu/run_benches.sh
