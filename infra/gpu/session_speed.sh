#!/usr/bin/env bash
# GPU session for the speed aims and a longer texture run (no SewingGPT training). Each part is one call of at
# most 10 minutes that stands alone (it copies the code and the carried models itself), so a machine that goes
# back between calls loses nothing; the card is idle while they time.
#
#   sample:  carries .carry/models (the shipped weights, moved there by aside.sh) and .carry/prompts (the sampling
#            benchmark's prompt states, `python -m benchmarks.sample --write-text-cache .carry/prompts/prompts.safetensors`).
#            SewingGPT sampling with CUDA graphs against the eager cached sampler at batch 1, the graphs at 64
#            and 256, the eager sampler at 64; then training throughput and MFU of the paper preset, compiled,
#            with its costliest kernels (SAMPLE_MFU=0 leaves it out).
#   texture: carries .carry/models (or finds the weights in /root/models from an earlier call), .carry/gpu1
#            (diffusers) and .carry/texcache. The shipped texture model's
#            512 x 512 set; the texture model warm-started from it for TEXTURE_MINUTES in the foreground,
#            judged at guidance 2, 4 (its config) and 7.5; packed into $OUT (texture_unet.tar, texture_rest.tar);
#            the new model's 512 x 512 set.
#   texture-bench: carries as texture; the shipped texture model's 512 x 512 set alone.
#   texture-start: carries as texture; the same run detached, for longer than one call: waits at most
#            TEXTURE_WAIT s (default 520) printing its progress; `session_end.sh SECONDS` in the next call waits
#            for the rest, packs it and times its 512 x 512 set.
#   train:   carries .carry/gpu1 and .carry/texcache, after `sample` on the same machine: the training
#            benchmark at batch 128 and the small preset too, then the texture run detached (session_end.sh
#            waits for it and packs it).
# Each benchmark at most BENCH_LIMIT s; reports in $OUT/speed_PART.tar, rewritten after each.
#   BENCH_LIMIT=100 bash infra/gpu/session_speed.sh sample
#   BENCH_LIMIT=60 bash infra/gpu/session_speed.sh texture TEXTURE_MINUTES
#   TEXTURE_WAIT=520 bash infra/gpu/session_speed.sh texture-start TEXTURE_MINUTES
#   BENCH_LIMIT=150 bash infra/gpu/session_speed.sh train TEXTURE_MINUTES
# TEXTURE_STAGES (default decoders,unet), TEXTURE_FLAGS and TEXTURE_PRESET pass on to train_texture.sh; an empty
# TEXTURE_FROM= trains from scratch (another preset), judged by the shipped model's judge.
set -uo pipefail
PART=${1:?sample, texture, texture-bench, texture-start or train}; TEX=${2:-9}; LIMIT=${BENCH_LIMIT:-150}
# texture runs in the foreground: loading, the 512 set and the judged evaluation take about 3.5 minutes beside the
# training, so more than 6 minutes of it does not fit a 600 s call (8 ran past it on 2026-12-21; texture-start,
# detached, runs longer)
if [ "$PART" = texture ] && awk "BEGIN{exit !($TEX > 6)}"; then
  echo "texture: $TEX minutes and the judged evaluation do not fit a 600 s call; training 6"; TEX=6
fi
mkdir -p /root/site /root/carry/texcache /root/logs /root/stash /root/bench /root/models
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/speed_$PART.tar" .; }
busy() { { nvidia-smi --query-compute-apps=pid,process_name,used_memory --format=csv
           ps -eo pid,etime,pcpu,args --sort=-pcpu | head -8; } > "/root/bench/busy_$PART.txt" 2>&1; }
prepare() {  # the code (fresh each call) and the carried models, outside the checkout
  [ -d .carry/models ] && cp -r .carry/models/. /root/models/
  rm -rf /root/repo && mkdir /root/repo && cp -r dresscode benchmarks infra /root/repo/
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee /root/bench/card.txt
}
texture_prep() {  # diffusers for the texture model, its caption states
  python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site .carry/gpu1/*.whl
  gunzip -c .carry/texcache/captions.safetensors.gz > /root/carry/texcache/captions.safetensors
  cd /root/repo
}
mfu_bench() {
  timeout $((LIMIT + 60)) python3 -m benchmarks.train --preset paper --batch 64 --steps 8 --compile --profile 12 \
    --json /root/bench/train_paper.json 2>&1 | tail -3 | cut -c1-900; save
}
texture_bench() {  # the shipped (or carried) texture model's 512 x 512 set
  timeout 120 python3 -m benchmarks.texture --model /root/models/texture-small --devices cuda --precision float32 bfloat16 \
    --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture_shipped.json 2>&1 | tail -4; save
}
texture_run() {  # from the carried (shipped) weights, or from scratch with an empty TEXTURE_FROM, judged at
  # guidance $1 too; the rest of the arguments prefix the trainer's command (setsid nohup: detached)
  local guidance=$1; shift
  TEXTURE_FROM=${TEXTURE_FROM-/root/models/texture-small} TEXTURE_JUDGE=/root/models/texture-small/judge.safetensors \
    TEXTURE_FLAGS="--eval-guidance $guidance ${TEXTURE_FLAGS:-}" "$@" bash infra/gpu/train_texture.sh "$TEX"
}
texture_start() {  # texture_run detached (session_wait.sh / session_end.sh wait for it); $1: the guidance scales
  rm -f /root/logs/texture.done
  texture_run "$1" setsid nohup > /root/logs/texture.log 2>&1 < /dev/null &
  echo done > /root/logs/sewinggpt.done  # nothing to train there this time (session_wait.sh waits for both)
}
if [ "$PART" = sample ]; then
  prepare; cp .carry/prompts/prompts.safetensors /root/carry/ && cd /root/repo; busy
  M=/root/models/sewinggpt-small; TC=(--text-cache /root/carry/prompts.safetensors)
  # batch 1 first (the graphs against the eager cached sampler), then the graphs batched, then eager at 64
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 1 --repeats 2 \
    --variants graphs,graphs-no-redraws,cache,no-redraws --json /root/bench/sample_b1.json 2>&1 | grep -v '^Loading' \
    | tail -4 | cut -c1-700; save
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 64 256 --repeats 1 \
    --variants graphs,graphs-no-redraws --json /root/bench/sample_batched.json 2>&1 | grep -v '^Loading' | tail -4 \
    | cut -c1-700; save
  timeout "$LIMIT" python3 -m benchmarks.sample --model $M "${TC[@]}" --devices cuda --cuda-batch 64 --repeats 1 \
    --variants cache --json /root/bench/sample_eager64.json 2>&1 | grep -v '^Loading' | tail -2 \
    | cut -c1-700; save
  [ "${SAMPLE_MFU:-1}" = 1 ] && mfu_bench
elif [ "$PART" = texture-start ]; then  # detached: session_end.sh waits for it in the next call
  prepare; texture_prep; texture_bench; texture_start 2,7.5
  bash infra/gpu/session_wait.sh "${TEXTURE_WAIT:-520}" | tail -12 | cut -c1-300; save
elif [ "$PART" = texture-bench ]; then  # the shipped texture model's 512 x 512 set alone
  prepare; texture_prep; texture_bench
elif [ "$PART" = texture ]; then  # in the foreground, packed in the same call
  prepare; texture_prep; texture_bench
  texture_run 2,7.5 > /root/logs/texture.log 2>&1
  grep -E "starting|resuming|warning|error" /root/logs/texture.log | cut -c1-300  # and each stage's last step:
  for st in vae decoders unet; do grep "^\[$st\] step" /root/logs/texture.log | tail -1 | cut -c1-240; done
  bash infra/gpu/texture_out.sh; save
else
  texture_prep; busy
  [ -f /root/bench/train_paper.json ] || mfu_bench
  timeout 100 python3 -m benchmarks.train --preset paper small --batch 128 --steps 8 --json /root/bench/train_b128.json \
    2>&1 | tail -2 | cut -c1-400; save
  texture_bench; texture_start 2,7.5,10; sleep 25; tail -3 /root/logs/texture.log | cut -c1-300; save
fi
ls -la "$OUT"
