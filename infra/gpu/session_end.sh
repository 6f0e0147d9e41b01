#!/usr/bin/env bash
# GPU session, last call after session_speed.sh sample + train (and the drape calls): waits for the texture run, packs it into
# $OUT, then times on the idle card what needed it alone: the new texture model's 512 x 512 set and one drape
# process (t-shirts; when session_drape.sh installed warp).
#   bash infra/gpu/session_end.sh WAIT_SECONDS
set -uo pipefail
bash infra/gpu/session_wait.sh "${1:-420}"
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
cd /root/repo
tar -C /root/texrun -cf "$OUT/texture_unet.tar" unet.safetensors
tar -C /root/texrun --exclude ./train_state --exclude ./unet.safetensors -cf "$OUT/texture_rest.tar" .
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/end.tar" .; }
grep -h "metrics:" /root/logs/texture.log | tail -1 | cut -c1-400
timeout 90 python3 -m benchmarks.texture --model /root/texrun --devices cuda \
  --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture_new.json 2>&1 | tail -4; save
[ -d /root/site/warp ] && { cd /root/repo_drape && timeout 150 python3 -m benchmarks.drape --per-category 3 \
  --categories t-shirt --device cuda --skip-baseline --report /root/bench/drape_single.json 2>&1 | tail -6; cd /root/repo; }
save; ls -la "$OUT"
