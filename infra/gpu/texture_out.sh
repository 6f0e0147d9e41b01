#!/usr/bin/env bash
# On the GPU machine, after a texture run in /root/texrun: pack it into $OUT (texture_unet.tar, texture_rest.tar;
# its train_state stays behind), print its headline metrics, then time its 512 x 512 set on the card
# (/root/bench/texture_new.json; TEXTURE_STEPS_ALSO=N times it at N DDIM steps too). Called by session_speed.sh
# texture and session_end.sh.
#   bash infra/gpu/texture_out.sh
set -uo pipefail
tar -C /root/texrun -cf "$OUT/texture_unet.tar" unet.safetensors
tar -C /root/texrun --exclude ./train_state --exclude ./unet.safetensors -cf "$OUT/texture_rest.tar" .
grep -h "metrics:" /root/logs/texture.log | tail -1 | cut -c1-400
cd /root/repo && timeout 120 python3 -m benchmarks.texture --model /root/texrun --devices cuda --precision float32 bfloat16 \
  --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture_new.json 2>&1 | tail -4
[ -n "${TEXTURE_STEPS_ALSO:-}" ] && timeout 60 python3 -m benchmarks.texture --model /root/texrun --devices cuda \
  --steps "$TEXTURE_STEPS_ALSO" --text-cache /root/carry/texcache/captions.safetensors \
  --json "/root/bench/texture_new_s$TEXTURE_STEPS_ALSO.json" 2>&1 | tail -2
true
