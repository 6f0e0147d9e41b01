#!/usr/bin/env bash
# On the GPU machine (detached): the small texture model from procedural data, MINUTES of training.
#   bash infra/gpu/train_texture.sh MINUTES      (TEXTURE_FLAGS: more trainer arguments, e.g. a smaller --pool-size)
set -uo pipefail
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1
python3 -m dresscode.texture.train --preset small --out /root/texrun --minutes "${1:-6}" --device cuda \
  --workers 8 --text-cache /root/carry/texcache/captions.safetensors ${TEXTURE_FLAGS:-}
echo "exit $?" > /root/logs/texture.done
