#!/usr/bin/env bash
# On the GPU machine (run detached by session_start.sh): the small SewingGPT in CHUNKS (1 or 2, default 2)
# resumable chunks of MINUTES each under one cosine schedule; the model folder is written at the end of
# each chunk.
#   bash infra/gpu/train_sewinggpt.sh TOKENS_DIR MINUTES [CHUNKS]   (SEWINGGPT_FLAGS: more trainer arguments)
set -uo pipefail
TOK=$1; MIN=${2:-5}; CHUNKS=${3:-2}; RUN=/root/run
export PYTHONPATH=/root/site:/root/repo PYTHONUNBUFFERED=1 HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
TOTAL=$(python3 -c "print($CHUNKS * $MIN)")
ARGS=(--out "$RUN" --preset small --device cuda --text-encoder minilm:/root/carry/minilm16 --batch-size 64 --workers 6
      --minutes "$MIN" --total-minutes "$TOTAL" ${SEWINGGPT_FLAGS:-})
python3 -m dresscode.sewinggpt.train "$TOK" "${ARGS[@]}" && \
{ [ "$CHUNKS" -lt 2 ] || python3 -m dresscode.sewinggpt.train "$TOK" "${ARGS[@]}" --resume; }
echo "exit $?" > /root/logs/sewinggpt.done
