#!/usr/bin/env bash
# GPU session, last call: the training jobs finished (session_wait.sh), run the GPU benchmarks and the held-out
# evaluation, and pack the models (files under 16 MB) and reports into $OUT.
set -uo pipefail
# each benchmark gets at most BENCH_LIMIT s (default 180): a slow one must not cost the models
bash infra/gpu/session_wait.sh ${1:-420}
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
cd /root/repo; mkdir -p /root/bench
bash infra/gpu/pack_models.sh  # the models first
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee /root/bench/card.txt
timeout ${BENCH_LIMIT:-180} python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens --out /root/bench/eval --device cuda --batch 256 2>&1 | tail -30
timeout ${BENCH_LIMIT:-180} python3 -m benchmarks.train --preset small paper --batch 64 --steps 10 ${TRAIN_BENCH_FLAGS---compile} --json /root/bench/train.json 2>&1 | tail -8
timeout ${BENCH_LIMIT:-180} python3 -m benchmarks.sample --model /root/run/model --devices cuda --cuda-batch 256 --repeats 1 --json /root/bench/sample.json 2>&1 | tail -12
timeout ${BENCH_LIMIT:-180} python3 -m benchmarks.texture --model /root/texrun --devices cuda --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture.json 2>&1 | tail -6
# the drape's clean timing: one process alone on the GPU (warp + newton were installed by session_drape.sh)
[ -d /root/site/warp ] && timeout 120 python3 -m benchmarks.drape --per-category 2 --categories t-shirt --device cuda --skip-baseline \
  --report /root/bench/drape_single.json 2>&1 | tail -8
cp /root/logs/*.log /root/bench/
tar -C /root/bench -cf $OUT/bench.tar .
ls -la $OUT
