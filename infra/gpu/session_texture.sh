#!/usr/bin/env bash
# GPU session, call 2: the texture trainer's caption states, then texture training, detached.
#   bash infra/gpu/session_texture.sh MINUTES
set -euo pipefail
cp -r .carry/texcache /root/carry/
cd /root/repo
setsid nohup bash infra/gpu/train_texture.sh "${1:-7}" > /root/logs/texture.log 2>&1 < /dev/null &
sleep 30
for f in /root/logs/*.log; do echo "== $f"; tail -6 "$f" | cut -c1-400; done
