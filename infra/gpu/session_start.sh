#!/usr/bin/env bash
# GPU session, call 1: install the small wheels, copy the carried data out of the checkout (later calls
# replace it), snapshot the code, and start SewingGPT small detached (two resumable chunks under one
# cosine schedule). Call 2 (session_texture.sh) starts the texture model beside it: both calls' carries
# stay under 64 MiB with the working tree (this one: 56.6 MB + the tree).
#   bash infra/gpu/session_start.sh SEWINGGPT_MINUTES_PER_CHUNK
set -euo pipefail
CHUNK=${1:-5}
mkdir -p /root/site /root/carry /root/logs /root/stash
python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site .carry/gpu1/*.whl
cp -r .carry/tokens .carry/minilm16 /root/carry/
rm -rf /root/repo && mkdir /root/repo && cp -r dresscode benchmarks infra /root/repo/
cd /root/repo
setsid nohup bash infra/gpu/train_sewinggpt.sh /root/carry/tokens "$CHUNK" > /root/logs/sewinggpt.log 2>&1 < /dev/null &
sleep 40
nvidia-smi --query-gpu=name,memory.used,utilization.gpu --format=csv
for f in /root/logs/*.log; do echo "== $f"; tail -5 "$f" | cut -c1-300; done
