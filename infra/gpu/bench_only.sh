#!/usr/bin/env bash
# GPU call with no training: the speed benchmarks that need only the architectures (random weights),
# for a short call: SewingGPT sampling (KV cache vs none, batch 1 and batched), training throughput and
# MFU (small and paper presets, bf16), and the texture model's seconds per 512 x 512 material set.
# Carries .carry/gpu1 (diffusers) and .carry/texcache; reports go straight to $OUT.
#   bash infra/gpu/bench_only.sh [SECONDS_EACH]
set -uo pipefail
LIMIT=${1:-50}
mkdir -p /root/site
python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site .carry/gpu1/*.whl
gunzip -c .carry/texcache/captions.safetensors.gz > /root/captions.safetensors
export PYTHONPATH=/root/site:$PWD PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/card.txt"
timeout "$LIMIT" python3 -m benchmarks.train --preset small paper --batch 64 --steps 10 --json "$OUT/train.json" 2>&1 | tail -6
timeout "$LIMIT" python3 -m benchmarks.sample --devices cuda --cuda-batch 256 --repeats 1 --json "$OUT/sample.json" 2>&1 | tail -8
timeout "$LIMIT" python3 -m benchmarks.texture --devices cuda --count 2 --text-cache /root/captions.safetensors \
  --json "$OUT/texture.json" 2>&1 | tail -6
ls -la "$OUT"
