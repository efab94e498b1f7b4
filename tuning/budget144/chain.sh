#!/bin/bash
# The campaign, one controller after another, from a clone of the repository at the commit
# the campaign runs on: bash tuning/budget144/chain.sh OUTDIR NAME... (a tuning whose
# OUTDIR/NAME.json exists is skipped; one with OUTDIR/NAME.runs.jsonl is resumed).
set -u
out=$1; shift
mkdir -p "$out"
for c in "$@"; do
  [ -f "$out/$c.json" ] && continue
  extra=""
  [ -f "$out/$c.runs.jsonl" ] && extra="--resume"
  echo "$(date) start $c $extra"
  python -m terramj tune "$c" --budget 144 --seeds 100-111 --also fast=100-102 \
    --also soil_mismatch_patchy=100-102 --also reference=100-101 --backend processes \
    --out "$out/$c.json" $extra > "$out/$c.log" 2>&1
  echo "$(date) done $c rc=$?"
done
