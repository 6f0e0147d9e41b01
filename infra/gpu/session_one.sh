#!/usr/bin/env bash
# GPU session in two calls, for when device time is short: this call carries .carry/one (the training
# wheels, the token shards, the fp16 MiniLM with its weights gzipped, the texture caption states;
# 57.5 MB + the tree) and starts SewingGPT (two chunks) and the texture model side by side, detached;
# the next call is session_finish.sh. No drape wheels travel: the drape GPU figures need the long session.
#   bash infra/gpu/session_one.sh SEWINGGPT_MINUTES_PER_CHUNK TEXTURE_MINUTES
set -euo pipefail
CHUNK=${1:-4}; TEX=${2:-6}
source infra/gpu/unpack_one.sh
setsid nohup bash infra/gpu/train_sewinggpt.sh /root/carry/tokens "$CHUNK" > /root/logs/sewinggpt.log 2>&1 < /dev/null &
setsid nohup bash infra/gpu/train_texture.sh "$TEX" > /root/logs/texture.log 2>&1 < /dev/null &
sleep 45
nvidia-smi --query-gpu=name,memory.used,utilization.gpu --format=csv
for f in /root/logs/*.log; do echo "== $f"; tail -4 "$f" | cut -c1-300; done
