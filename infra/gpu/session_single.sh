#!/usr/bin/env bash
# GPU session in ONE call, for the last minutes of device time: carry .carry/one; SewingGPT small trains
# in the foreground for SEWINGGPT_MINUTES (one cosine schedule) while the texture model trains beside
# it; then the models are packed into $OUT first, and the held-out evaluation and the GPU sample
# benchmark run for what time is left (each at most BENCH_LIMIT s).
#   BENCH_LIMIT=60 bash infra/gpu/session_single.sh SEWINGGPT_MINUTES TEXTURE_MINUTES
set -uo pipefail
MIN=${1:-4}; TEX=${2:-4}; C=.carry/one
mkdir -p /root/site /root/carry/minilm16 /root/carry/texcache /root/logs /root/bench
python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site $C/gpu1/*.whl
cp -r $C/tokens /root/carry/
cp $C/minilm16/* /root/carry/minilm16/ && gunzip -f /root/carry/minilm16/model.safetensors.gz
gunzip -c $C/texcache/captions.safetensors.gz > /root/carry/texcache/captions.safetensors
rm -rf /root/repo && mkdir /root/repo && cp -r dresscode benchmarks infra /root/repo/
cd /root/repo
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee /root/bench/card.txt
if [ "$TEX" != 0 ]; then  # TEXTURE_MINUTES 0: SewingGPT alone
  setsid nohup bash infra/gpu/train_texture.sh "$TEX" > /root/logs/texture.log 2>&1 < /dev/null &
else echo "exit skipped" > /root/logs/texture.done; fi
python3 -m dresscode.sewinggpt.train /root/carry/tokens --out /root/run --preset small --device cuda \
  --text-encoder minilm:/root/carry/minilm16 --batch-size 64 --workers 6 --minutes "$MIN" --total-minutes "$MIN" \
  > /root/logs/sewinggpt.log 2>&1
echo "exit $?" > /root/logs/sewinggpt.done
tail -4 /root/logs/sewinggpt.log
bash infra/gpu/session_wait.sh 120
tar -C /root/run -cf $OUT/sewinggpt.tar model loss.png metrics.parquet summary.json
if [ -d /root/texrun ]; then
  tar -C /root/texrun -cf $OUT/texture_unet.tar unet.safetensors
  tar -C /root/texrun --exclude ./train_state --exclude ./unet.safetensors -cf $OUT/texture_rest.tar .
fi
timeout ${BENCH_LIMIT:-60} python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens \
  --out /root/bench/eval --device cuda --batch 256 2>&1 | tail -30
timeout ${BENCH_LIMIT:-60} python3 -m benchmarks.sample --model /root/run/model --devices cuda --cuda-batch 256 \
  --repeats 1 --json /root/bench/sample.json 2>&1 | tail -12
cp /root/logs/*.log /root/bench/
tar -C /root/bench -cf $OUT/bench.tar .
ls -la $OUT
