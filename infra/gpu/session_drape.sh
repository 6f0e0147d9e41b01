#!/usr/bin/env bash
# GPU session, call 4: join and install warp + newton (+ triangle, trimesh), then the drape benchmark
# on CUDA with several processes sharing the GPU, rows kept as they finish (a time limit loses none).
#   bash infra/gpu/session_drape.sh PER_CATEGORY WORKERS SECONDS
set -uo pipefail
PER=${1:-20}; WORKERS=${2:-4}; LIMIT=${3:-420}
cp -r .carry/gpu4/. /root/stash/
cd /root/stash
cat warp_lang-*.whl.part* > warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl
grep warp_lang wheels.sha256 | sed 's/ /  /' | sha256sum -c - || exit 1
python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site warp_lang-1.19.0-*.whl newton-*.whl triangle-*.whl trimesh-*.whl
cd - >/dev/null
rm -rf /root/repo_drape && mkdir /root/repo_drape && cp -r dresscode benchmarks /root/repo_drape/
cd /root/repo_drape
export PYTHONPATH=/root/site:/root/repo_drape PYTHONUNBUFFERED=1
python3 -c "import warp as wp; wp.init(); print('warp', wp.__version__, wp.get_cuda_device_count(), 'CUDA devices')"
timeout "$LIMIT" python3 -m benchmarks.drape --per-category "$PER" --device cuda --workers "$WORKERS" --skip-baseline \
  --rows "$OUT/drape_rows.jsonl" --report "$OUT/drape_report.json"
echo "drape exit $?"
# whatever the training jobs have written so far comes back too, in case the machine is lost before call 5
(cd /root/repo && bash infra/gpu/pack_models.sh 2>&1 | tail -2) || true
for f in /root/logs/*.log; do echo "== $f"; tail -3 "$f"; done
