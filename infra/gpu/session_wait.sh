#!/usr/bin/env bash
# GPU session: wait (at most SECONDS) for the detached training jobs, printing their progress.
#   bash infra/gpu/session_wait.sh SECONDS
set -uo pipefail
END=$((SECONDS + ${1:-540}))
while [ $SECONDS -lt $END ]; do
  [ -f /root/logs/sewinggpt.done ] && [ -f /root/logs/texture.done ] && break
  sleep 20; date +%T; for f in /root/logs/*.log; do echo "== $f"; tail -2 "$f" | cut -c1-300; done
done
for job in sewinggpt texture; do echo "$job: $(cat /root/logs/$job.done 2>/dev/null || echo 'not done')"; done
