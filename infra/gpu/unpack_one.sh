#!/usr/bin/env bash
# On the GPU machine, sourced by session_one.sh and session_single.sh: install the training wheels from
# the carried .carry/one, unpack its token shards, MiniLM (weights gzipped) and texture caption states
# into /root/carry, and snapshot the code into /root/repo (the shell ends up there).
C=.carry/one
mkdir -p /root/site /root/carry/minilm16 /root/carry/texcache /root/logs /root/stash /root/bench
python3 -m pip install -q --no-index --no-deps --no-compile --target /root/site $C/gpu1/*.whl
cp -r $C/tokens /root/carry/
cp $C/minilm16/* /root/carry/minilm16/ && gunzip -f /root/carry/minilm16/model.safetensors.gz
gunzip -c $C/texcache/captions.safetensors.gz > /root/carry/texcache/captions.safetensors
rm -rf /root/repo && mkdir /root/repo && cp -r dresscode benchmarks infra /root/repo/
[ ! -d models ] || cp -r models /root/repo/
cd /root/repo
