#!/usr/bin/env bash
# GPU session of one call, for when there is time for only one: what it runs depends on the card that came.
#   H100: the figures only an H100 gives (the speed aims are stated for one): SewingGPT sampling (session_speed.sh
#         sample, no MFU), the shipped texture model's 512 x 512 set, then training MFU (below).
#   other: TEXTURE_MINUTES of U-Net training from the shipped texture weights (session_speed.sh texture), packed;
#         with TEXTURE_MINUTES 0 the training MFU (below) instead, then the paper preset with max-autotune too.
# Training MFU (compiled, dropout 0, a process each, saved after each, in this order; the call's limit may cut the
# last): the paper preset at batch 128 with torch's attention kernel order and with cuDNN's kernels first (faster
# on Hopper), its 4-head variant (head size 128) with cuDNN first, the 12 x 1024 variant that passed 40% on an H200.
# Carries .carry/models, .carry/gpu1, .carry/texcache and .carry/prompts (see session_speed.sh).
#   BENCH_LIMIT=45 MFU_LIMIT=200 CALL_LIMIT=580 bash infra/gpu/session_short.sh TEXTURE_MINUTES
set -uo pipefail
TEX=${1:-4}
END=$((SECONDS + ${CALL_LIMIT:-580}))  # the call's own limit: each MFU run stops in time to be saved
mkdir -p /root/bench
mfu() {  # NAME BENCHMARK_ARGS...: at most MFU_LIMIT s (or what the call has left); saved in speed_mfu.tar
  local name=$1 left=$((END - SECONDS - 10)); shift
  [ "$left" -lt 60 ] && { echo "$name: skipped, ${left} s left"; return; }
  [ "$left" -gt "${MFU_LIMIT:-200}" ] && left=${MFU_LIMIT:-200}
  PYTHONPATH=$PWD timeout "$left" python3 -m benchmarks.train "$@" --steps 6 --warmup 3 --compile --dropout 0 \
    --json "/root/bench/$name.json" 2>&1 | grep -v '^W' | tail -4 | cut -c1-700
  tar -C /root/bench -cf "$OUT/speed_mfu.tar" .
}
training_mfu() {
  mfu train_paper_attention --preset paper --batch 128 --attention auto cudnn
  mfu train_paper_4heads --preset --variant 24x512x4x2048 --batch 128 --attention cudnn
  mfu train_wide --preset --variant 12x1024x16x4096 --batch 64
}
if nvidia-smi --query-gpu=name --format=csv,noheader | grep -q H100; then
  SAMPLE_MFU=0 bash infra/gpu/session_speed.sh sample
  bash infra/gpu/session_speed.sh texture-bench
  training_mfu
elif [ "$TEX" = 0 ]; then
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee /root/bench/card.txt
  training_mfu
  mfu train_paper_autotune --preset paper --batch 128 --attention cudnn --compile-mode max-autotune-no-cudagraphs
else
  TEXTURE_PRESET=small-f4 TEXTURE_STAGES=unet TEXTURE_FLAGS="--shares 0,0,1,0 --spectrum-weight 4" \
    bash infra/gpu/session_speed.sh texture "$TEX"
fi
ls -la "$OUT"
