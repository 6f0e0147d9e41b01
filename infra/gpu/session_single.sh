#!/usr/bin/env bash
# GPU session in ONE call, for the last minutes of device time: carry .carry/one; SewingGPT small trains
# in the foreground for SEWINGGPT_MINUTES (one cosine schedule) while the texture model trains beside
# it; then the models are packed into $OUT first, and the benchmarks and the held-out evaluation
# (run_benches.sh) run for what time is left, each at most BENCH_LIMIT s, their reports saved after each.
#   BENCH_LIMIT=50 bash infra/gpu/session_single.sh SEWINGGPT_MINUTES TEXTURE_MINUTES
set -uo pipefail
MIN=${1:-4}; TEX=${2:-4}; LIMIT=${BENCH_LIMIT:-60}
source infra/gpu/unpack_one.sh
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
if [ "$TEX" != 0 ]; then  # TEXTURE_MINUTES 0: SewingGPT alone
  setsid nohup bash infra/gpu/train_texture.sh "$TEX" > /root/logs/texture.log 2>&1 < /dev/null &
else echo "exit skipped" > /root/logs/texture.done; fi
bash infra/gpu/train_sewinggpt.sh /root/carry/tokens "$MIN" 1 > /root/logs/sewinggpt.log 2>&1
tail -4 /root/logs/sewinggpt.log
bash infra/gpu/session_wait.sh 120 | tail -3
bash infra/gpu/pack_models.sh  # the models first
source infra/gpu/run_benches.sh
