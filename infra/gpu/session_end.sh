#!/usr/bin/env bash
# GPU session, last call after session_speed.sh sample + train (and the drape calls): waits for the texture run, packs it into
# $OUT, then times on the idle card what needed it alone: the new texture model's 512 x 512 set and one drape
# process (t-shirts; when session_drape.sh installed warp).
#   bash infra/gpu/session_end.sh WAIT_SECONDS
set -uo pipefail
bash infra/gpu/session_wait.sh "${1:-420}"
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
cd /root/repo
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/end.tar" .; }
bash infra/gpu/texture_out.sh; save
[ -d /root/site/warp ] && { cd /root/repo_drape && timeout 150 python3 -m benchmarks.drape --per-category 3 \
  --categories t-shirt --device cuda --skip-baseline --report /root/bench/drape_single.json 2>&1 | tail -6; cd /root/repo; }
save; ls -la "$OUT"
