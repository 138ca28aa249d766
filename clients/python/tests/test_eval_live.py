"""Smoke test of ``python -m hamlet_client.eval`` against a live server and the real simulator."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.live

DIST_DIR = Path(__file__).resolve().parents[1]


def test_eval_one_trial(server: str, tmp_path: Path) -> None:
    hamlet_sim = pytest.importorskip("hamlet_sim", reason="the simulator (hamlet_sim) is not importable yet")
    if not hasattr(hamlet_sim, "TASKS") or "PickPlaceTwice" not in hamlet_sim.TASKS:
        pytest.skip("hamlet_sim does not define TASKS['PickPlaceTwice'] yet")
    out = tmp_path / "eval.json"
    proc = subprocess.run(
        [sys.executable, "-m", "hamlet_client.eval", "--server", server, "--task", "PickPlaceTwice",
         "--trials", "1", "--seed", "0", "--json", str(out), "--no-progress"],
        cwd=DIST_DIR, capture_output=True, text=True, timeout=1800,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Pick-and-Place Twice" in proc.stdout and "p50" in proc.stdout
    data = json.loads(out.read_text())
    assert data["task"] == "PickPlaceTwice" and data["trials"] == 1
    assert 0.0 <= data["success_rate"] <= data["partial_success_rate"] <= 1.0
    assert data["latency_ms"]["p50"] > 0 and data["latency_ms"]["p99"] >= data["latency_ms"]["p50"]
    (ep,) = data["episodes"]
    assert ep["seed"] == 0 and ep["steps"] > 0 and ep["calls"] >= 1
