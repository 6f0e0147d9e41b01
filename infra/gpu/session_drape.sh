#!/usr/bin/env bash
# GPU session, the drape call: carries .carry/drape after stash.sh kept .carry/warpA (pack_warp.sh made
# both). Joins and checks the warp tree, unpacks it with warp-clang (when it came) into /root/site, installs
# newton, triangle, trimesh and orjson, then runs the drape benchmark on CUDA with several processes sharing the
# GPU beside the training jobs, rows kept as they finish (a time limit loses none; calling it again on the
# same machine drapes only the garments still missing). SINGLE=1 first times one process alone (t-shirts).
#   [SINGLE=1] bash infra/gpu/session_drape.sh PER_CATEGORY WORKERS SECONDS
set -uo pipefail
PER=${1:-20}; WORKERS=${2:-4}; LIMIT=${3:-420}
mkdir -p /root/site /root/stash /root/logs
if [ ! -d /root/site/warp ]; then  # first drape call on this machine: join, check and unpack the carried warp
  cp -r .carry/drape/. /root/stash/ && cd /root/stash
  cat warp-tree.tar.xz.part* > warp-tree.tar.xz
  sha256sum -c --ignore-missing SHA256SUMS || exit 1
  xz -dc warp-tree.tar.xz | tar -C /root/site -xf - || exit 1
  [ -f warp-clang.so.xz ] && xz -dc warp-clang.so.xz > /root/site/warp/bin/warp-clang.so  # CPU kernels only
  python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site newton-*.whl triangle-*.whl trimesh-*.whl orjson-*.whl
  cd - >/dev/null
fi
rm -rf /root/repo_drape && mkdir /root/repo_drape && cp -r dresscode benchmarks /root/repo_drape/
cd /root/repo_drape
export PYTHONPATH=/root/site:/root/repo_drape PYTHONUNBUFFERED=1
python3 -c "import warp as wp; wp.init(); print('warp', wp.__version__, wp.get_cuda_device_count(), 'CUDA devices')"
if [ "${SINGLE:-0}" = 1 ]; then  # one process alone on the idle card first: the per-t-shirt timing
  timeout 120 python3 -m benchmarks.drape --per-category 3 --categories t-shirt --device cuda --skip-baseline \
    --report "$OUT/drape_single.json" 2>&1 | tail -5
fi
mkdir -p /root/bench  # rows outside $OUT too, so a second call resumes where a time limit stopped this one
timeout "$LIMIT" python3 -m benchmarks.drape --per-category "$PER" --device cuda --workers "$WORKERS" --skip-baseline \
  --rows /root/bench/drape_rows.jsonl --resume --report "$OUT/drape_report.json"
echo "drape exit $?"; cp /root/bench/drape_rows.jsonl "$OUT/"
# whatever the training jobs have written so far comes back too, in case the machine is lost before the last call
[ -d /root/repo ] && { (cd /root/repo && bash infra/gpu/pack_models.sh 2>&1 | tail -2) || true; }
shopt -s nullglob; for f in /root/logs/*.log; do echo "== $f"; tail -3 "$f"; done
