#!/usr/bin/env bash
# Session 50: weight means of SOUP0 (session 44's built-in model, from git: session49/soup0.sh)
# with its 3000-step fine-tunes of session49/trainFT.sh, f16, written to runs/s50/NAME:
#   S1c  ½ SOUP0 + ½ FTc         (Cover-and-Stack sets twice per pass; S1t's recipe otherwise)
#   S1r  ½ SOUP0 + ½ FTt-s31     (S1t's recipe, training seed 31: the spread of one recipe)
#   S3   ½ SOUP0 + ¼ FTt + ¼ FTt-s31   (two draws of the fine-tune in the fine-tuned half)
#   S3c  ½ SOUP0 + ¼ FTt + ¼ FTc
#   S1q  ½ SOUP0 + ½ FTt-s37     (S1t's recipe, training seed 37)
#   S1w  ½ SOUP0 + ½ FTw-s31     (S1r's run with --lead-weight 4:8 instead of 4:3)
#   S1-sN  ½ SOUP0 + ½ FTt-sN    (S1t's recipe, training seed N: seeds 41 and 43)
#   S1o  ½ SOUP0 + ½ FTo-s31     (session 52: S1r's run plus the miss-open Cover-and-Stack sets)
# Then screen with session49/confirm.sh NAME runs/s50/NAME SEED... (f16, K = 4, zero noise).
# Usage: means.sh NAME...
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session49/soup0.sh
make_soup0
ck() { echo runs/s49/$1/step-003000; }
for N in "$@"; do
  W=0.5,0.5
  case $N in
    S1c) RUNS=("$(ck FTc)") ;;
    S1r) RUNS=("$(ck FTt-s31)") ;;
    S3) RUNS=("$(ck FTt)" "$(ck FTt-s31)") W=0.5,0.25,0.25 ;;
    S3c) RUNS=("$(ck FTt)" "$(ck FTc)") W=0.5,0.25,0.25 ;;
    S1q) RUNS=("$(ck FTt-s37)") ;;
    S1w) RUNS=("$(ck FTw-s31)") ;;
    S1o) RUNS=("$(ck FTo-s31)") ;;
    S1-s*) RUNS=("$(ck FTt-${N#S1-})") ;;
    *) echo "means.sh: unknown mean $N (expected S1c, S1r, S3, S3c, S1q, S1w, S1o or S1-s<SEED>)" >&2; exit 2 ;;
  esac
  [ -f runs/s50/$N/model.safetensors ] || \
    python docs/results/average_checkpoints.py "$SOUP0_F16" "${RUNS[@]}" runs/s50/$N --weights $W
done
