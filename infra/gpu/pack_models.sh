#!/usr/bin/env bash
# On the GPU machine: the trained models into $OUT (each file under 16 MB) — SewingGPT from /root/run,
# the texture model from /root/texrun when it was trained. Called before any benchmark, since what is
# under $OUT comes back even when a call runs out of time.
tar -C /root/run -cf "$OUT/sewinggpt.tar" model loss.png metrics.parquet summary.json
if [ -d /root/texrun ]; then
  tar -C /root/texrun -cf "$OUT/texture_unet.tar" unet.safetensors
  tar -C /root/texrun --exclude ./train_state --exclude ./unet.safetensors -cf "$OUT/texture_rest.tar" .
fi
