#!/usr/bin/env bash
# Session 44: session 43's `FS0` (FS with --state-dropout 0: the state always given and always
# true), written to runs/s44/FS0. Run after trainFSM.sh, which fills the shared feature cache
# (runs/fc), so this run is mostly cached steps. Usage: [THREADS=N] trainFS0.sh [extra args]
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=runs/s44/FS0 STATE_DROPOUT=0 exec bash docs/results/session42/trainFS.sh "$@"
