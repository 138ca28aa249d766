#!/usr/bin/env bash
# Session 43: `FS0` = session 42's `FS` (the built-in model + 3000 steps on its data with every
# Pick-and-Place set settled onto the exact ready pose) with --state-dropout 0 instead of 0.3.
# Why: the built-in model steers x, y by the images, not by the state it is given (offset.sh,
# grasp_offset.sh: a 0.1 offset in the sent x or y moves nothing); our state dropout sends a
# zero normalized state, which reads as "the gripper at the dataset's mean position", in 30 %
# of training samples, so the state is wrong there and not to be trusted. (GR00T N1.6, the
# authors' base, puts a learned mask token in place of the state features instead.) If the
# policy then steers by the state, `FS`'s stop 0.03–0.08 short of the pose should close up.
# Data: session42/record_fs.sh. Usage: [THREADS=N] trainFS0.sh [extra args]
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=runs/s43/FS0 STATE_DROPOUT=0 exec bash docs/results/session42/trainFS.sh "$@"
