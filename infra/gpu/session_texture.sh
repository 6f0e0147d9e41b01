#!/usr/bin/env bash
# GPU session, call 2: the texture trainer's caption states (carried gzipped, 5.3 MB), then texture
# training, detached, beside SewingGPT; the carried wheel pieces (STASH_DIR...) are kept outside the
# checkout for draping.
#   bash infra/gpu/session_texture.sh MINUTES [STASH_DIR...]
set -euo pipefail
MIN=${1:-7}; shift || true
for d in "$@"; do cp -r "$d"/. /root/stash/; done
mkdir -p /root/carry/texcache
gunzip -c .carry/texcache/captions.safetensors.gz > /root/carry/texcache/captions.safetensors
cd /root/repo
setsid nohup bash infra/gpu/train_texture.sh "$MIN" > /root/logs/texture.log 2>&1 < /dev/null &
sleep 30
for f in /root/logs/*.log; do echo "== $f"; tail -6 "$f" | cut -c1-400; done
