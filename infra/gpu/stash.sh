#!/usr/bin/env bash
# GPU session, calls 2-4: keep the carried wheel pieces outside the checkout; report the training jobs.
#   bash infra/gpu/stash.sh CARRIED_DIR...
set -uo pipefail
for d in "$@"; do cp -r "$d"/. /root/stash/; done
ls /root/stash | head -20
for f in /root/logs/*.log; do echo "== $f"; tail -4 "$f"; done
ls /root/logs
nvidia-smi --query-gpu=name,memory.used,utilization.gpu --format=csv,noheader
