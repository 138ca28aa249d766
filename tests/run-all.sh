#!/usr/bin/env bash
# The whole test suite: Rust unit and integration tests, then the Python client and simulator
# tests against a live `hamlet serve` that the pytest harness starts and stops.
#
# Usage: bash tests/run-all.sh        (from the repository root; installs what it needs)
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== python: install clients/python (and its test extras) into .venv"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "./clients/python[test]"
# Rust tests that cross-check against NumPy or run the recorder use this interpreter.
export PATH="$PWD/.venv/bin:$PATH"
# ... and must not skip for want of it.
export HAMLET_REQUIRE_PYTHON=1

echo "== cargo build (debug; dependencies at opt-level 3)"
cargo build --locked --bins

echo "== cargo test"
cargo test --locked

echo "== pytest (live server tests must run, not skip)"
HAMLET_LIVE=1 HAMLET_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/hamlet" python -m pytest clients/python/tests -q

echo "== docs/results/reproduce.sh smoke run (tiny settings, the debug binary: every stage, every evaluation, the table)"
SMOKE=$(mktemp -d)
if ! env HAMLET_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/hamlet" EPISODES=2 APPROACH=0 NOISY=1 MISS=1 PLACE_JITTER=0.05 HISTORY=6 \
    SCENE_STEPS=3 BASE_STEPS=3 STAGE_STEPS=3 TCL_STEPS=3 TRIALS=1 WORK="$SMOKE" OUT="$SMOKE/out/history-tasks" \
    bash docs/results/reproduce.sh > "$SMOKE/log" 2>&1; then
  tail -40 "$SMOKE/log"
  echo "reproduce.sh smoke run failed (log above)"
  exit 1
fi
for run in "GR00T N1.5 (single frame)" "Multi-frame (T=4)" "HAMLET w/o TCL (T=6)" "HAMLET (T=6)"; do
  grep -qF "| $run |" "$SMOKE/out/history-tasks.md" || { echo "history-tasks.md lacks the row $run"; exit 1; }
done
rm -rf "$SMOKE"
echo "reproduce.sh smoke run: ok"
