#!/usr/bin/env bash
# Write an fp16 copy of the packaged MiniLM weights (45 MB, under one call's 64 MiB) to .carry/minilm16.
# A checkpoint trained with it records the fp16 fingerprint of the weights, which the packaged fp32
# weights share, so `dresscode pattern` rebuilds the encoder from the package on CPU (checkpoint.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
.venv/bin/python - <<'PY'
import shutil
from pathlib import Path
from safetensors.torch import load_file, save_file
from dresscode.text.minilm import minilm_weights_path
src, dst = minilm_weights_path(), Path(".carry/minilm16")
shutil.rmtree(dst, ignore_errors=True); dst.mkdir(parents=True)
for name in ("config.json", "tokenizer.json", "tokenizer_config.json", "special_tokens_map.json",
             "sentence_bert_config.json", "modules.json"):
    if (src / name).is_file():
        shutil.copy(src / name, dst / name)
tensors = {k: (v.half() if v.is_floating_point() else v).contiguous() for k, v in load_file(src / "model.safetensors").items()}
save_file(tensors, dst / "model.safetensors", metadata={"format": "pt"})
print(dst, sum(f.stat().st_size for f in dst.iterdir()) / 1e6, "MB")
PY
