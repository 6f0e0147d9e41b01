#!/usr/bin/env bash
# On the GPU machine (detached): the small texture model from procedural data, MINUTES of training.
#   bash infra/gpu/train_texture.sh MINUTES      (TEXTURE_FLAGS: more trainer arguments, e.g. a smaller --pool-size;
#   TEXTURE_PRESET: the architecture, default small; small-c16 / small-f4 train from scratch)
set -uo pipefail
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1
# TEXTURE_FROM=models/texture-small continues the shipped weights (a warm start: its train_state, optimizer and
# EMA, is not shipped) through TEXTURE_STAGES (default decoders,unet). Without it the run starts from scratch;
# TEXTURE_JUDGE (a judge.safetensors) is then copied in and the judge stage left out, so the run is judged by
# that judge (it reads maps only, whatever the architecture).
WARM=()
rm -rf /root/texrun && mkdir -p /root/texrun
if [ -n "${TEXTURE_FROM:-}" ]; then
  cp -r "$TEXTURE_FROM"/. /root/texrun/
  WARM=(--resume --stages "${TEXTURE_STAGES:-decoders,unet}")
elif [ -n "${TEXTURE_JUDGE:-}" ]; then
  cp "$TEXTURE_JUDGE" /root/texrun/judge.safetensors
  WARM=(--stages "${TEXTURE_STAGES:-vae,decoders,unet}")  # no judge stage: it would replace the copied one
fi
python3 -m dresscode.texture.train --preset "${TEXTURE_PRESET:-small}" --out /root/texrun --minutes "${1:-6}" --device cuda \
  --workers 8 --text-cache /root/carry/texcache/captions.safetensors "${WARM[@]}" ${TEXTURE_FLAGS:-}
echo "exit $?" > /root/logs/texture.done
