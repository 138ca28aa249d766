#!/usr/bin/env bash
# Reproduces the history-task experiment (the paper's Table 1, here on the tabletop simulator):
# record demonstrations, pretrain the backbone on the scene (scene), train base / multiframe /
# HAMLET without TCL / TCL + HAMLET, serve each
# policy and evaluate it over gRPC, then write docs/results/history-tasks.{md,json}.
#
# Usage (from the repository root):  bash docs/results/reproduce.sh
# Knobs (environment): EPISODES=50 TRIALS=50 SEED=0 SCENE_STEPS=12000 BASE_STEPS=9000 STAGE_STEPS=3000
#   TCL_STEPS=300 MULTIFRAME_STEPS=$STAGE_STEPS BATCH=16 LR=1e-3 THREADS=1 JOBS=2
#   APPROACH=150 (extra demonstrations per task of which only the first APPROACH_FRAMES=32
#     frames are kept: the approach from the ready pose, where only the images tell where to go;
#     0 = none)
#   NOISY=0 NOISE=0.5 (extra demonstrations per task recorded with --action-noise NOISE: the
#     expert's corrections of perturbed moves; 0 = none)
#   MISS=0 MISS_RATE=0.5 (extra demonstrations per task with --action-noise NOISE and
#     --miss-rate MISS_RATE: grasps missed on purpose and recovered from; 0 = none)
#   PLACE_JITTER=0 (--place-jitter of the NOISY and MISS sets: cubes put down up to this far
#     off the pads' centres, so later grasps are not at a centre; 0 = on the centre)
#   HISTORY=4 (T of the two HAMLET stages; the multi-frame baseline keeps the base's T = 4.
#     Pick-and-Place Twice needs T >= 6 here, see docs/results/README.md, session 6)
#   NOISE_SCALE=0 (`hamlet serve --noise-scale` of the evaluations: 0 = one deterministic
#     chunk per observation, the built-in model's setting)
#   ACTIONS_PER_CALL=16 (`hamlet serve --actions-per-call` of the evaluations, every policy
#     alike: 16 = whole chunks, as session 6's table was served; the built-in model's setting
#     is in src/model/builtin/config.json)
#   SCENE_STEPS: vision pretraining (`hamlet train scene`: the backbone learns to make the
#     simulator's scene vector linearly readable; 0 = none, the backbone stays at random init)
#   FREEZE=backbone. (name prefixes frozen in base and multiframe: the pretrained backbone stays
#     as the scene stage left it, GR00T N1.5's fine-tuning split; FREEZE= trains everything,
#     which from random init collapses the image features, see docs/results/README.md)
#   STATE_DROPOUT=0.3 (--state-dropout of the flow-matching stages: base, hamlet, multiframe)
#   WORK=runs/history-tasks
#   OUT=docs/results/history-tasks (where the .md/.json go; point it elsewhere for a smoke run)
#   HAMLET_BIN (a built hamlet binary to use instead of building target/release/hamlet)
# JOBS=2 runs independent stages (and evaluations) two at a time, each on THREADS threads:
# after base, the two HAMLET runs (w/o TCL, then TCL + HAMLET) beside the multi-frame baseline.
# An interrupted run continues where it stopped (every stage resumes from its checkpoint).
set -euo pipefail
cd "$(dirname "$0")/../.."

EPISODES=${EPISODES:-50}
TRIALS=${TRIALS:-50}
SEED=${SEED:-0}
SCENE_STEPS=${SCENE_STEPS:-12000}
BASE_STEPS=${BASE_STEPS:-9000}
STAGE_STEPS=${STAGE_STEPS:-3000}
TCL_STEPS=${TCL_STEPS:-300}
MULTIFRAME_STEPS=${MULTIFRAME_STEPS:-$STAGE_STEPS}
JOBS=${JOBS:-2}
BATCH=${BATCH:-16}
LR=${LR:-1e-3}
THREADS=${THREADS:-1}
APPROACH=${APPROACH:-150}
APPROACH_FRAMES=${APPROACH_FRAMES:-32}
NOISY=${NOISY:-0}
NOISE=${NOISE:-0.5}
MISS=${MISS:-0}
MISS_RATE=${MISS_RATE:-0.5}
PLACE_JITTER=${PLACE_JITTER:-0}
HISTORY=${HISTORY:-4}
NOISE_SCALE=${NOISE_SCALE:-0}
ACTIONS_PER_CALL=${ACTIONS_PER_CALL:-16}
FREEZE=${FREEZE-backbone.}
STATE_DROPOUT=${STATE_DROPOUT:-0.3}
WORK=${WORK:-runs/history-tasks}
OUT=${OUT:-docs/results/history-tasks}
TASKS=(PickPlaceTwice CoverAndStack SwapCubes PickPlaceThrice)
PY=${PYTHON:-.venv/bin/python}

if [ ! -x "$PY" ]; then
  python3 -m venv .venv
fi
# Always (re)install: the simulator and clients are the checkout's, not an older copy's.
"$PY" -m pip install --quiet ./clients/python
if [ -n "${HAMLET_BIN:-}" ]; then
  HAMLET=$HAMLET_BIN  # an already built binary (the test suite's smoke run uses its debug build)
else
  cargo build --release --locked --bin hamlet
  HAMLET=target/release/hamlet
fi
mkdir -p "$WORK"
TIMES="$WORK/times.tsv"
: > "$TIMES"

timed() {  # timed NAME command...: runs it and appends "NAME<TAB>seconds" to $TIMES
  local name=$1; shift
  local start=$SECONDS
  "$@"
  printf '%s\t%s\n' "$name" "$((SECONDS - start))" >> "$TIMES"
}

DATA=""
# record_sets KIND EPISODES SEED [record flags…]: one dataset per task under $WORK/data/KIND-TASK
# (KIND "" = the main demonstrations, $WORK/data/TASK), recorded unless already there, added to
# $DATA; nothing when EPISODES is 0.
record_sets() {
  local kind=$1 episodes=$2 seed=$3; shift 3
  [ "$episodes" -gt 0 ] || return 0
  local task dir
  for task in "${TASKS[@]}"; do
    dir="$WORK/data/${kind:+$kind-}$task"
    if [ ! -f "$dir/meta/info.json" ]; then
      timed "record $task${kind:+ $kind}" "$PY" -m hamlet_sim.record --task "$task" --episodes "$episodes" \
        --seed "$seed" --out "$dir" "$@"
    fi
    DATA="${DATA:+$DATA,}$dir"
  done
}
record_sets "" "$EPISODES" "$((SEED + 1000))"
record_sets approach "$APPROACH" "$((SEED + 20000))" --first-frames "$APPROACH_FRAMES"
record_sets noisy "$NOISY" "$((SEED + 4000))" --action-noise "$NOISE" --place-jitter "$PLACE_JITTER"
record_sets miss "$MISS" "$((SEED + 7000))" --action-noise "$NOISE" --miss-rate "$MISS_RATE" --place-jitter "$PLACE_JITTER"
FREEZE_ARGS=()
if [ -n "$FREEZE" ]; then FREEZE_ARGS=(--freeze "$FREEZE"); fi
DROPOUT_ARGS=(--state-dropout "$STATE_DROPOUT")

train() {  # train STAGE OUT STEPS [--init DIR]
  local stage=$1 out=$2 steps=$3; shift 3
  if [ -f "$out/trainer_state.json" ]; then
    timed "train $stage -> $(basename "$out")" "$HAMLET" train "$stage" --data "$DATA" --out "$out" --resume --threads "$THREADS" --no-progress
  else
    timed "train $stage -> $(basename "$out")" "$HAMLET" train "$stage" --data "$DATA" --out "$out" --steps "$steps" \
      --batch "$BATCH" --lr "$LR" --seed "$SEED" --threads "$THREADS" --no-progress "$@"
  fi
}

# pair A B: runs the two commands side by side when JOBS >= 2, else one after the other.
pair() {
  if [ "$JOBS" -ge 2 ]; then
    "$1" & local a=$!
    "$2" & local b=$!
    wait "$a" && wait "$b"
  else
    "$1" && "$2"
  fi
}

BASE_INIT=()
if [ "$SCENE_STEPS" -gt 0 ]; then
  train scene "$WORK/scene" "$SCENE_STEPS"
  BASE_INIT=(--init "$WORK/scene")
fi
train base "$WORK/base" "$BASE_STEPS" "${BASE_INIT[@]}" "${FREEZE_ARGS[@]}" "${DROPOUT_ARGS[@]}"
no_tcl() { train hamlet "$WORK/hamlet-no-tcl" "$STAGE_STEPS" --init "$WORK/base" --history "$HISTORY" "${DROPOUT_ARGS[@]}"; }
with_tcl() {
  train tcl "$WORK/tcl" "$TCL_STEPS" --init "$WORK/base"
  train hamlet "$WORK/hamlet" "$STAGE_STEPS" --init "$WORK/tcl" --history "$HISTORY" "${DROPOUT_ARGS[@]}"
}
hamlet_runs() { no_tcl && with_tcl; }
multiframe() { train multiframe "$WORK/multiframe" "$MULTIFRAME_STEPS" --init "$WORK/base" "${FREEZE_ARGS[@]}" "${DROPOUT_ARGS[@]}"; }
pair hamlet_runs multiframe  # the multi-frame stage alone is about as long as both HAMLET runs

evaluate() {  # evaluate NAME CHECKPOINT PORT: serve it on PORT (metrics PORT+1000), run every task, stop it
  local name=$1 ckpt=$2 port=$3
  RAYON_NUM_THREADS="$THREADS" "$HAMLET" serve --checkpoint "$ckpt" --noise-scale "$NOISE_SCALE" --actions-per-call "$ACTIONS_PER_CALL" --listen "127.0.0.1:$port" --metrics-listen "127.0.0.1:$((port + 1000))" \
    > "$WORK/serve-$name.log" 2>&1 &
  local pid=$!
  timed "eval $name" "$PY" -m hamlet_client.eval --server "127.0.0.1:$port" --task all --trials "$TRIALS" \
    --seed "$((SEED + 5000))" --json "$WORK/eval-$name.json" --no-progress
  kill -TERM "$pid"; wait "$pid" || true
}

eval_base() { evaluate base "$WORK/base" 50211; }
eval_multiframe() { evaluate multiframe "$WORK/multiframe" 50241; }
eval_no_tcl() { evaluate hamlet-no-tcl "$WORK/hamlet-no-tcl" 50231; }
eval_hamlet() { evaluate hamlet "$WORK/hamlet" 50221; }
pair eval_base eval_hamlet
pair eval_no_tcl eval_multiframe

"$PY" docs/results/make_table.py --work "$WORK" --out "$OUT" \
  --runs "base=GR00T N1.5 (single frame)" "multiframe=Multi-frame (T=4)" \
  "hamlet-no-tcl=HAMLET w/o TCL (T=$HISTORY)" "hamlet=HAMLET (T=$HISTORY)"
