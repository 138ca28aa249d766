#!/usr/bin/env bash
# usage: evalck.sh RUN STEP PORT SEED [TASKS]: RUN's step-STEP checkpoint in f16, served 4 actions
# per call with zero start noise (the built-in model's settings), through evaldir.sh
set -euo pipefail
HERE=$(dirname "$0")
cd "$HERE/../../.."
RUN=$1 STEP=$2
SRC=runs/s19/$RUN/step-$(printf %06d $STEP) DST=runs/s19/$RUN-f16/step-$STEP
[ -d $DST ] || target/release/hamlet model convert $SRC --out $DST --dtype f16 > /dev/null
SERVE_FLAGS="--actions-per-call 4 --noise-scale 0" exec "$HERE/evaldir.sh" $RUN-$STEP $DST "${@:3}"
