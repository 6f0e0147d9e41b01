#!/usr/bin/env bash
# GPU session for the speed aims, then a longer texture run (no SewingGPT training), in two calls of at most
# 10 minutes; the card is idle while they time. Then stash.sh .carry/warpA, session_drape.sh, session_end.sh.
#
#   sample: carries .carry/models (the shipped weights, moved there by aside.sh) and .carry/prompts (the sampling
#           benchmark's prompt states, `python -m benchmarks.sample --write-text-cache .carry/prompts/prompts.safetensors`).
#           SewingGPT sampling with CUDA graphs against the eager cached sampler at batch 1, the graphs at 64
#           and 256, the eager sampler at 64.
#   train:  carries .carry/gpu1 (diffusers) and .carry/texcache. Training throughput and MFU (the paper preset eager
#           and compiled with its costliest kernels; batch 128; the small preset), the shipped texture model's
#           512 x 512 set; then starts the texture U-Net (warm start from the shipped weights) detached for
#           TEXTURE_MINUTES, judged at the end at several guidance scales.
# Each benchmark at most BENCH_LIMIT s; reports in $OUT/speed_PART.tar, rewritten after each.
#   BENCH_LIMIT=150 bash infra/gpu/session_speed.sh sample
#   BENCH_LIMIT=150 bash infra/gpu/session_speed.sh train TEXTURE_MINUTES
#   bash infra/gpu/session_speed.sh texture TEXTURE_MINUTES      (the same without the training benchmark)
# TEXTURE_STAGES (default decoders,unet) and TEXTURE_FLAGS pass on to train_texture.sh.
set -uo pipefail
PART=${1:?sample or train}; TEX=${2:-9}; LIMIT=${BENCH_LIMIT:-150}
mkdir -p /root/site /root/carry/texcache /root/logs /root/stash /root/bench /root/models
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/speed_$PART.tar" .; }
busy() { { nvidia-smi --query-compute-apps=pid,process_name,used_memory --format=csv
           ps -eo pid,etime,pcpu,args --sort=-pcpu | head -8; } > "/root/bench/busy_$PART.txt" 2>&1; }
texture_prep() {  # diffusers for the texture model, its caption states; into the code copied by the sample part
  python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site .carry/gpu1/*.whl
  gunzip -c .carry/texcache/captions.safetensors.gz > /root/carry/texcache/captions.safetensors
  cd /root/repo
}
texture_bench() {
  timeout 90 python3 -m benchmarks.texture --model /root/models/texture-small --devices cuda \
    --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture_shipped.json 2>&1 | tail -4; save
}
texture_start() {  # warm start from the shipped weights, detached; TEXTURE_STAGES / TEXTURE_FLAGS pass on
  TEXTURE_FROM=/root/models/texture-small TEXTURE_FLAGS="--eval-guidance $1 ${TEXTURE_FLAGS:-}" \
    setsid nohup bash infra/gpu/train_texture.sh "$TEX" > /root/logs/texture.log 2>&1 < /dev/null &
  echo done > /root/logs/sewinggpt.done  # nothing to train there this time (session_wait.sh waits for both)
  sleep 25; tail -3 /root/logs/texture.log | cut -c1-300; save
}
if [ "$PART" = sample ]; then
  cp -r .carry/models/. /root/models/ && cp .carry/prompts/prompts.safetensors /root/carry/
  rm -rf /root/repo && mkdir /root/repo && cp -r dresscode benchmarks infra /root/repo/ && cd /root/repo
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee /root/bench/card.txt; busy
  M=/root/models/sewinggpt-small; TC=(--text-cache /root/carry/prompts.safetensors)
  # batch 1 first (the graphs against the eager cached sampler), then the graphs batched, then eager at 64
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 1 --repeats 2 \
    --variants graphs,graphs-no-redraws,cache,no-redraws --json /root/bench/sample_b1.json 2>&1 | grep -v '^Loading' \
    | tail -4 | cut -c1-700; save
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 64 256 --repeats 1 \
    --variants graphs,graphs-no-redraws --json /root/bench/sample_batched.json 2>&1 | grep -v '^Loading' | tail -4 \
    | cut -c1-700; save
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 64 --repeats 1 \
    --variants cache --json /root/bench/sample_eager64.json 2>&1 | grep -v '^Loading' | tail -2 \
    | cut -c1-700; save
elif [ "$PART" = texture ]; then  # the train part without the training benchmark, when device time is short
  texture_prep; texture_bench; texture_start 2,7.5
else
  texture_prep; busy
  timeout $((LIMIT + 60)) python3 -m benchmarks.train --preset paper --batch 64 --steps 8 --compile --profile 12 \
    --json /root/bench/train_paper.json 2>&1 | tail -3 | cut -c1-900; save
  timeout 100 python3 -m benchmarks.train --preset paper small --batch 128 --steps 8 --json /root/bench/train_b128.json \
    2>&1 | tail -2 | cut -c1-400; save
  texture_bench; texture_start 2,7.5,10
fi
ls -la "$OUT"
