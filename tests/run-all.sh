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

echo "== cargo build (debug; dependencies at opt-level 3)"
cargo build --locked --bins

echo "== cargo test"
cargo test --locked

echo "== pytest (live server tests must run, not skip)"
HAMLET_LIVE=1 HAMLET_BIN="${CARGO_TARGET_DIR:-$PWD/target}/debug/hamlet" python -m pytest clients/python/tests -q
