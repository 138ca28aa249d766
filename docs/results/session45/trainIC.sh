#!/usr/bin/env bash
# Session 45: the built-in model (`SOUP0`, session 44) given an instruction path into its action
# head (`hamlet train --instruction-conditioning`: the mean token embedding of the instruction,
# through a projection that starts at zero, added to the DiT's timestep embedding) and trained
# for 3000 steps on session 42's data (session42/trainFS.sh: settled Pick-and-Place sets of both
# Twice and Thrice, the Cover-and-Stack and Swap Cubes sets; record_fs.sh), state always given.
# The question: no model here has told Twice from Thrice (instruction_swap.py); in the backbone's
# causal sequence the instruction reaches the moment tokens ~1 % apart between the two
# (diagnostics/instruction_features.py). Does a direct path make the head read it?
#   MODE=proj (default): only the projection trains, every other tensor frozen, lr 3e-4
#                        (the policy stays SOUP0 but for what the instruction adds);
#   MODE=full:           memory and head train too, lr 3e-5 (session 44's FS0 settings).
# Usage: [THREADS=N] [MODE=proj|full] [LR=X] [OUT=DIR] trainIC.sh [extra args]
#   → OUT (default runs/s45/IC-MODE)
set -euo pipefail
cd "$(dirname "$0")/../../.."
MODE=${MODE:-proj}
INIT=runs/s45/builtin-f32
if [ ! -f $INIT/model.safetensors ]; then
  target/release/hamlet model convert src/model/builtin --out $INIT --dtype f32 > /dev/null
fi
case $MODE in
  proj)
    # every hamlet-stage tensor but the new projection (the backbone is frozen by the stage)
    FREEZE=memory_transformer.,action_head.vlln.,action_head.vl_self_attention.,action_head.model.,action_head.state_encoder.,action_head.action_encoder.,action_head.action_decoder.,action_head.future_tokens.,action_head.position_embedding.
    set -- --freeze "$FREEZE" "$@"
    LR=${LR:-3e-4} ;;
  full) LR=${LR:-3e-5} ;;
  *) echo "MODE is proj or full, not $MODE" >&2; exit 2 ;;
esac
INIT=$INIT OUT=${OUT:-runs/s45/IC-$MODE} STATE_DROPOUT=0 LR=$LR \
  exec bash docs/results/session42/trainFS.sh --instruction-conditioning "$@"
