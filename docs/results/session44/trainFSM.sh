#!/usr/bin/env bash
# Session 44: `FSM` = session 42's `FS` (the built-in model + 3000 steps on its data with every
# Pick-and-Place set settled onto the exact ready pose) with its state dropout (0.3) done as
# GR00T N1.6 does it: `--state-mask-token`, a learned token in place of the hidden state's
# token, instead of a zeroed normalized state. Why (session 43): the built-in model steers x, y
# by the images and hardly by the state it is given; a zeroed state reads as "the gripper at
# the data's mean position" in 30 % of samples, a state one learns not to trust.
# Data: session42/record_fs.sh. Usage: [THREADS=N] trainFSM.sh [extra args]  → runs/s44/FSM
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=runs/s44/FSM STATE_DROPOUT=0.3 exec bash docs/results/session42/trainFS.sh --state-mask-token "$@"
