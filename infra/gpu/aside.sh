#!/usr/bin/env bash
# Here, around a GPU session: the working tree travels with every call, and with the shipped weights in it
# (34 MB) no training carry fits beside it in 64 MiB. `out` moves models/ to .carry/models (ignored: it travels
# only when carried, in a call of its own, to continue the shipped models); `back` restores it. Commit nothing
# while it is out (git sees the model files as deleted).
#   bash infra/gpu/aside.sh out|back
set -euo pipefail
cd "$(dirname "$0")/../.."
case "${1:-}" in
  out)  [ -d models ] && [ ! -e .carry/models ] || { echo "models/ missing or .carry/models exists" >&2; exit 1; }
        mkdir -p .carry && mv models .carry/models && echo "models/ is in .carry/models: run 'aside.sh back' after" ;;
  back) [ -d .carry/models ] && [ ! -e models ] || { echo "nothing to bring back" >&2; exit 1; }
        mv .carry/models models && git status --short models | head -5 ;;
  *)    echo "usage: aside.sh out|back" >&2; exit 2 ;;
esac
