#!/usr/bin/env bash
# Session 39: the previous built-in model (sessions 28–37, session 28's `L` step 8000) written out
# of git to runs/s39/old-builtin, for side-by-side diagnostics with the current one.
set -euo pipefail
cd "$(dirname "$0")/../../.."
mkdir -p runs/s39/old-builtin
for f in config.json model.safetensors stats.json tokenizer.json; do
  git show 18fefd4~1:src/model/builtin/$f > runs/s39/old-builtin/$f
done
