#!/bin/bash
# Side by side, one script: a hamlet-stage run without --feature-cache, the same run filling an
# empty feature cache, and the same run reading it. Prints each run's summary line (its cache
# fill time is the "frames cached in … s") and the wall times.
#
#   bash docs/results/feature_cache_bench.sh INIT_CHECKPOINT DATASET[,DATASET…] [STEPS]
#
# STEPS (default 100) should be enough for the batches to touch most chunks of the data.
set -euo pipefail
init=$1; data=$2; steps=${3:-100}
bin=${HAMLET_BIN:-./target/release/hamlet}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
run() {
  local name=$1; shift
  local s; s=$(date +%s%N)
  $bin train hamlet --init "$init" --data "$data" --out "$work/$name" --steps "$steps" \
    --batch 16 --seed 1 --cache-dtype f16 --checkpoint-every 0 --no-progress "$@" > "$work/$name.log" 2>&1
  local ms=$(( ($(date +%s%N) - s) / 1000000 ))
  printf '%-5s %4d.%03d s wall; %s\n' "$name" $((ms / 1000)) $((ms % 1000)) \
    "$(grep -o '[0-9]* frames cached in [0-9.]* s ([0-9]* read from the feature cache' "$work/$name.log")"
}
run none
run fill --feature-cache "$work/features"
run read --feature-cache "$work/features"
cmp "$work/none/model.safetensors" "$work/read/model.safetensors" && echo "none and read wrote identical model.safetensors"
