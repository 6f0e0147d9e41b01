#!/usr/bin/env bash
# GPU session of one call, for when there is time for only one: what it runs depends on the card that came.
#   H100: the figures only an H100 gives (the speed aims are stated for one): SewingGPT sampling (session_speed.sh
#         sample, no MFU), the shipped texture model's 512 x 512 set, then training MFU (compiled, dropout 0) of the
#         12 x 1024 variant that passed 40% on an H200 and of the paper preset at batch 128, a process each.
#   other: TEXTURE_MINUTES of U-Net training from the shipped texture weights (session_speed.sh texture), packed;
#         with TEXTURE_MINUTES 0 (too little time to train) the paper preset's training MFU, compiled with
#         max-autotune (its GEMMs' epilogues fused), instead.
# Carries .carry/models, .carry/gpu1, .carry/texcache and .carry/prompts (see session_speed.sh).
#   BENCH_LIMIT=60 MFU_LIMIT=200 bash infra/gpu/session_short.sh TEXTURE_MINUTES
set -uo pipefail
TEX=${1:-4}
mkdir -p /root/bench
mfu() {  # NAME BENCHMARK_ARGS...: training MFU, compiled, dropout 0, at most MFU_LIMIT s; saved in speed_mfu.tar
  local name=$1; shift
  PYTHONPATH=$PWD timeout "${MFU_LIMIT:-200}" python3 -m benchmarks.train "$@" --steps 6 --warmup 3 --compile --dropout 0 \
    --json "/root/bench/$name.json" 2>&1 | tail -3 | cut -c1-600
  tar -C /root/bench -cf "$OUT/speed_mfu.tar" .
}
if nvidia-smi --query-gpu=name --format=csv,noheader | grep -q H100; then
  SAMPLE_MFU=0 bash infra/gpu/session_speed.sh sample
  bash infra/gpu/session_speed.sh texture-bench
  mfu train_h100_wide --preset --variant 12x1024x16x4096 --batch 64
  mfu train_h100_paper --preset paper --batch 128
elif [ "$TEX" = 0 ]; then
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee /root/bench/card.txt
  mfu train_paper_autotune --preset paper --batch 128 --compile-mode max-autotune-no-cudagraphs
else
  TEXTURE_PRESET=small-f4 TEXTURE_STAGES=unet TEXTURE_FLAGS="--shares 0,0,1,0 --spectrum-weight 4" \
    bash infra/gpu/session_speed.sh texture "$TEX"
fi
