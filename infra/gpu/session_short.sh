#!/usr/bin/env bash
# GPU session of one call, for when there is time for only one.
#   TEXTURE_MINUTES 0: training MFU (below) on whatever card came. The H100 figures for sampling and for the
#         texture set were measured on 2026-12-21 (docs/benchmarks/gpu-2026-12-21); `H100_FIGURES=1` runs them
#         again first on an H100 (session_speed.sh sample without its MFU, then texture-bench).
#   TEXTURE_MINUTES > 0: that many minutes of U-Net training from the shipped texture weights, packed; at most 6
#         in a 600 s call (loading, the 512 set and the judged evaluation take about 3.5 min: 8 ran past it).
# Training MFU (compiled only, dropout 0, a process each, saved after each, in this order; the call's limit may
# cut the last): the paper preset at batch 128 with a float32 and a bfloat16 residual stream (the profile of its
# costliest kernels too; PAPER_LIMIT s, default 240: compiling on the H200's machine took longer than 200 s for the
# pair), the 12 x 1024 variant at batch 128 both ways, then the paper's 4-head variant with the bfloat16 stream.
# Inductor's max-autotune and coordinate-descent tuning do not finish compiling the paper's 24 layers inside a call
# (2026-12-21: 4 and 7 minutes of max-autotune, 150 s of coordinate descent), so they are not in the list.
# Carries .carry/models, .carry/gpu1, .carry/texcache and .carry/prompts (see session_speed.sh).
#   BENCH_LIMIT=45 MFU_LIMIT=200 CALL_LIMIT=575 bash infra/gpu/session_short.sh TEXTURE_MINUTES
set -uo pipefail
TEX=${1:-4}
END=$((SECONDS + ${CALL_LIMIT:-580}))  # the call's own limit: each MFU run stops in time to be saved
mkdir -p /root/bench
mfu() {  # NAME BENCHMARK_ARGS...: at most MFU_LIMIT s (or what the call has left); saved in speed_mfu.tar
  local name=$1 left=$((END - SECONDS - 10)); shift
  [ "$left" -lt 60 ] && { echo "$name: skipped, ${left} s left"; return; }
  [ "$left" -gt "${MFU_LIMIT:-200}" ] && left=${MFU_LIMIT:-200}
  PYTHONPATH=$PWD timeout "$left" python3 -m benchmarks.train "$@" --steps 6 --warmup 3 --compile-only --dropout 0 \
    --json "/root/bench/$name.json" 2>&1 | grep -v '^W' | tail -4 | cut -c1-900
  tar -C /root/bench -cf "$OUT/speed_mfu.tar" .
}
training_mfu() {  # measured on both cards on 2026-12-21 (docs/benchmarks/gpu-2026-12-21-b)
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee /root/bench/card.txt
  MFU_LIMIT=${PAPER_LIMIT:-240} mfu train_paper_residual --preset paper --batch 128 --residual float32 bfloat16 \
    --profile 12
  mfu train_wide_residual --preset --variant 12x1024x16x4096 --batch 128 --residual float32 bfloat16
  mfu train_paper_4heads_bf16 --preset --variant 24x512x4x2048 --batch 128 --residual bfloat16
}
if [ "$TEX" != 0 ]; then
  TEXTURE_PRESET=small-f4 TEXTURE_STAGES=unet TEXTURE_FLAGS="--shares 0,0,1,0 --spectrum-weight 4" \
    bash infra/gpu/session_speed.sh texture "$TEX"
else
  if [ "${H100_FIGURES:-0}" = 1 ] && nvidia-smi --query-gpu=name --format=csv,noheader | grep -q H100; then
    SAMPLE_MFU=0 bash infra/gpu/session_speed.sh sample
    bash infra/gpu/session_speed.sh texture-bench
  fi
  training_mfu
fi
ls -la "$OUT"
