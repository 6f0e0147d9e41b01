#!/usr/bin/env bash
# Here, on CPU, before spending device time: run a GPU session script as it will run there, through shims
# that send `python3` to the project's .venv with every `--device(s) cuda` turned into cpu, skip the wheel
# installs (the venv has the packages) and stand in for nvidia-smi. It catches a wrong path, argument or
# missing file in the scripts in minutes instead of in a lost call. Writes under /root like the real run
# (/root/site, /root/run, /root/texrun, /root/logs, ...) and $OUT (default /tmp/rehearse-out); it removes them
# first, so run it only on a development machine.
# Each argument is one call's command line, run in turn as back-to-back calls would be:
#   bash infra/gpu/rehearse.sh 'bash infra/gpu/session_one.sh 0.3 0.2' 'BENCH_LIMIT=20 bash infra/gpu/session_finish.sh 120'
# (minutes may be fractions here)
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD; SHIM=$(mktemp -d); export OUT=${OUT:-/tmp/rehearse-out}
# a detached trainer of an earlier rehearsal would go on writing into the fresh folders (and share the memory)
pkill -f -- "--out /root/(run|texrun)( |$)" || true
rm -rf /root/site /root/carry /root/logs /root/stash /root/bench /root/run /root/texrun /root/repo "$OUT"
mkdir -p "$OUT"
cat > "$SHIM/python3" <<SH
#!/usr/bin/env bash
# rehearsal shim: pip installs are skipped (the venv has the packages); cuda becomes cpu
if [ "\${1:-}" = "-m" ] && [ "\${2:-}" = "pip" ]; then echo "[rehearse] skipped: pip \${*:3}" | cut -c1-120; exit 0; fi
args=(); prev=""
for a in "\$@"; do
  if [ "\$a" = cuda ] && { [ "\$prev" = --device ] || [ "\$prev" = --devices ]; }; then a=cpu; fi
  args+=("\$a"); prev=\$a
done
# the venv's packages first: /root/site holds only what the real session unpacked for Python 3.12
export PYTHONPATH=\${PYTHONPATH/\/root\/site:/}
exec "$ROOT/.venv/bin/python" "\${args[@]}"
SH
printf '#!/usr/bin/env bash\necho "rehearsal (no GPU)"\n' > "$SHIM/nvidia-smi"
chmod +x "$SHIM/python3" "$SHIM/nvidia-smi"
export PATH="$SHIM:$PATH"
for call in "$@"; do
  echo "[rehearse] call: $call"
  bash -c "$call" || echo "[rehearse] exit $?: $call"
done
echo "[rehearse] finished; \$OUT:"; ls -la "$OUT"
