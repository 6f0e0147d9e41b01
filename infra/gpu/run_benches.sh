#!/usr/bin/env bash
# On the GPU machine, sourced by session_single.sh and session_finish.sh after the models are packed:
# the GPU sample benchmark, the held-out evaluation (both prompt sets, then set A with verified sampling),
# the texture benchmark (when a texture model was trained), the training-throughput benchmark
# (TRAIN_BENCH_FLAGS, e.g. --compile) and, where session_drape.sh installed warp, one drape process alone;
# each at most LIMIT s. BENCHES picks some of them (default: all, in this order:
# "sample_cache texture train drape sample eval eval_b verified"; sample_cache is the cached sampler alone, batch 1
# and batched, so that the speed aims get a figure first; the held-out evaluations, slow on CUDA, come last).
# bench.tar in $OUT is rewritten after every step, so a call cut short still brings back each report finished before (and a later call can run the rest).
save() { cp /root/logs/*.log /root/bench/ 2>/dev/null; tar -C /root/bench -cf "$OUT/bench.tar" .; }
want() { [[ " ${BENCHES:-sample_cache texture train drape sample eval eval_b verified} " == *" $1 "* ]]; }
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee /root/bench/card.txt
# what else holds the card and the host when the timings start (a sampling row of 2026-12-19 ran 9x slow)
{ nvidia-smi --query-compute-apps=pid,process_name,used_memory --format=csv; ps -eo pid,etime,pcpu,args --sort=-pcpu \
  | head -12; } > /root/bench/busy.txt 2>&1
want sample_cache && { timeout "$LIMIT" python3 -m benchmarks.sample --model /root/run/model --devices cuda \
  --cuda-batch 256 --repeats 1 --variants cache --json /root/bench/sample_cache.json 2>&1 | tail -3; save; }
want texture && [ -d /root/texrun ] && { timeout "$LIMIT" python3 -m benchmarks.texture --model /root/texrun --devices cuda \
  --text-cache /root/carry/texcache/captions.safetensors --json /root/bench/texture.json 2>&1 | tail -6; save; }
want train && { timeout "$LIMIT" python3 -m benchmarks.train --preset small paper --batch 64 --steps 10 ${TRAIN_BENCH_FLAGS:-} \
  --json /root/bench/train.json 2>&1 | tail -8; save; }
want drape && [ -d /root/site/warp ] && { timeout 120 python3 -m benchmarks.drape --per-category 2 --categories t-shirt \
  --device cuda --skip-baseline --report /root/bench/drape_single.json 2>&1 | tail -8; save; }
want sample && { timeout "$LIMIT" python3 -m benchmarks.sample --model /root/run/model --devices cuda --cuda-batch 256 \
  --repeats 1 --json /root/bench/sample.json 2>&1 | tail -12; save; }
want eval && { timeout "$LIMIT" python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens \
  --out /root/bench/eval --device cuda --batch 256 2>&1 | tail -30; save; }
want eval_b && { timeout "$LIMIT" python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens \
  --prompts dresscode/evaluate/heldout_prompts_b.json --out /root/bench/eval_b --device cuda --batch 176 2>&1 | tail -4; save; }
want verified && { timeout "$LIMIT" python3 -m dresscode.evaluate.sewinggpt_eval /root/run/model --tokens /root/carry/tokens \
  --out /root/bench/eval_verified --device cuda --batch 128 --candidates 4 2>&1 | tail -4; save; }
save; ls -la "$OUT"
