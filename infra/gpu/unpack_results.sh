#!/usr/bin/env bash
# Here, after the session: the tars that came back from $OUT into the repository. SewingGPT's model files go
# to models/sewinggpt-small/ (the CPU model's held-out reports and card stay until rewritten), its loss curve to
# docs/images/sewinggpt/loss-gpu.png; the texture model's files to models/texture-small/ (no train_state);
# the benchmark reports to out/gpu/bench/. Every weight file is checked against the 16 MB limit.
#   bash infra/gpu/unpack_results.sh FILES_AT_DIR
set -euo pipefail
IN=${1:?usage: unpack_results.sh DIR_WITH_THE_TARS}
cd "$(dirname "$0")/../.."
mkdir -p out/gpu/sewinggpt out/gpu/texture out/gpu/bench
if [ -f "$IN/sewinggpt.tar" ]; then
  tar -C out/gpu/sewinggpt -xf "$IN/sewinggpt.tar"
  cp -r out/gpu/sewinggpt/model/. models/sewinggpt-small/   # what pack_models.sh packed, nothing chosen twice
  cp out/gpu/sewinggpt/loss.png docs/images/sewinggpt/loss-gpu.png
  echo "sewinggpt: $(du -h models/sewinggpt-small/model.safetensors | cut -f1)"
fi
for t in texture_unet texture_rest; do
  [ -f "$IN/$t.tar" ] && tar -C out/gpu/texture -xf "$IN/$t.tar"
done
if [ -f out/gpu/texture/unet.safetensors ]; then
  cp -r out/gpu/texture/. models/texture-small/              # pack_models.sh left train_state out
  echo "texture: $(ls models/texture-small | tr '\n' ' ')"
fi
[ -f "$IN/bench.tar" ] && tar -C out/gpu/bench -xf "$IN/bench.tar"
for f in "$IN"/drape_*; do [ -f "$f" ] && cp "$f" out/gpu/bench/; done
big=$(find models -name '*.safetensors' -size +16M)
[ -z "$big" ] || { echo "over 16 MB: $big" >&2; exit 1; }
ls out/gpu/bench
