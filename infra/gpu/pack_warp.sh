#!/usr/bin/env bash
# Here, on CPU: warp + newton for the GPU machine in TWO carries instead of the wheel's three 50 MB pieces.
# warp's wheel is deflated (149 MB); its package tree without examples and tests, xz -9e, is 78.6 MB, and
# its CPU compiler library (warp-clang.so, 19 MB xz; warp loads it only when present, CUDA kernels do not
# need it) is compressed apart, so that both carries fit a call. Input: a pack-wheels folder holding the warp wheel pieces
# and the newton, triangle, trimesh and orjson wheels. Output: .carry/warpA (the first 56 MiB of the tree) and
# .carry/drape (the rest, warp-clang, the wheels, SHA256SUMS). On the GPU machine session_drape.sh joins them.
#   bash infra/gpu/pack_warp.sh PACK_WHEELS_DIR   (11 min on one core here)
set -euo pipefail
SRC=${1:?usage: pack_warp.sh PACK_WHEELS_DIR}; WORK=$(mktemp -d)
cat "$SRC"/part*/warp_lang-*.whl.part* > "$WORK/warp.whl"
grep warp_lang "$SRC"/part1/wheels.sha256 | awk -v f="$WORK/warp.whl" '{print $1"  "f}' | sha256sum -c --quiet -
mkdir "$WORK/tree" && (cd "$WORK/tree" && unzip -q ../warp.whl && rm -rf warp/examples warp/tests && mv warp/bin/warp-clang.so ..)
tar -C "$WORK/tree" -cf - . | xz -9e -T1 > "$WORK/warp-tree.tar.xz"
xz -9e -T1 -c "$WORK/warp-clang.so" > "$WORK/warp-clang.so.xz"
rm -rf .carry/warpA .carry/drape && mkdir -p .carry/warpA .carry/drape
(cd "$WORK" && split -b 56M -d -a 1 warp-tree.tar.xz warp-tree.tar.xz.part && sha256sum warp-tree.tar.xz warp-clang.so.xz > SHA256SUMS)
mv "$WORK/warp-tree.tar.xz.part0" .carry/warpA/
mv "$WORK"/warp-tree.tar.xz.part[1-9] "$WORK/warp-clang.so.xz" "$WORK/SHA256SUMS" .carry/drape/
cp "$SRC"/part1/newton-*.whl "$SRC"/part1/triangle-*.whl "$SRC"/part1/trimesh-*.whl "$SRC"/part1/orjson-*.whl .carry/drape/
(cd .carry/drape && sha256sum *.whl >> SHA256SUMS)
rm -rf "$WORK"; du -sh .carry/warpA .carry/drape
