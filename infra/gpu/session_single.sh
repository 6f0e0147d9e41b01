#!/usr/bin/env bash
# GPU session in ONE call, for the last minutes of device time: carry .carry/one; SewingGPT small trains
# in the foreground for SEWINGGPT_MINUTES (one cosine schedule) while the texture model trains beside
# it; then the models are packed into $OUT first, and the GPU sample benchmark, the held-out
# evaluation, the texture benchmark and the training-throughput benchmark run for what time is left
# (each at most BENCH_LIMIT s). bench.tar in $OUT is rewritten after every step, so a call cut short
# by its time limit still brings back every report finished before.
#   BENCH_LIMIT=50 bash infra/gpu/session_single.sh SEWINGGPT_MINUTES TEXTURE_MINUTES
set -uo pipefail
MIN=${1:-4}; TEX=${2:-4}; LIMIT=${BENCH_LIMIT:-60}
source infra/gpu/unpack_one.sh
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/bench.tar" .; }
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee /root/bench/card.txt
if [ "$TEX" != 0 ]; then  # TEXTURE_MINUTES 0: SewingGPT alone
  setsid nohup bash infra/gpu/train_texture.sh "$TEX" > /root/logs/texture.log 2>&1 < /dev/null &
else echo "exit skipped" > /root/logs/texture.done; fi
bash infra/gpu/train_sewinggpt.sh /root/carry/tokens "$MIN" 1 > /root/logs/sewinggpt.log 2>&1
tail -4 /root/logs/sewinggpt.log
bash infra/gpu/session_wait.sh 120 | tail -3
bash infra/gpu/pack_models.sh; save  # the models first
timeout "$LIMIT" python3 -m benchmarks.sample --model /root/run/model --devices cuda --cuda-batch 256 \
  --repeats 1 --json /root/bench/sample.json 2>&1 | tail -12; save
timeout "$LIMIT" python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens \
  --out /root/bench/eval --device cuda --batch 256 2>&1 | tail -30; save
[ -d /root/texrun ] && timeout "$LIMIT" python3 -m benchmarks.texture --model /root/texrun --devices cuda \
  --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture.json 2>&1 | tail -6; save
timeout "$LIMIT" python3 -m benchmarks.train --preset small paper --batch 64 --steps 10 \
  --json /root/bench/train.json 2>&1 | tail -8; save
ls -la "$OUT"
