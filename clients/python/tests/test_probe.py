"""The first-move probe: an oracle that answers with the expert's own first moves must score a
correlation of exactly 1 and zero error; a policy that ignores its input must be reported as
undefined (a constant has no correlation), not as a number."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("hamlet_sim")
from hamlet_client.probe import first_chunk_alignment  # noqa: E402
from hamlet_sim.expert import make_expert  # noqa: E402

DIST_DIR = Path(__file__).resolve().parents[1]
SEEDS = list(range(8000, 8006))


def _oracle(env, obs, episode_id):
    # The expert's first 16 moves, planned on a copy of the world so the probe's own rollout of
    # the expert starts from the same state.
    twin = copy.deepcopy(env)
    seed = int(episode_id.split("-")[2])
    demo = make_expert(twin, seed=seed)
    moves = []
    for _ in range(16):
        a = demo(obs)
        moves.append(a)
        obs, *_ = twin.step(a)
    return np.asarray(moves)


def test_an_oracle_scores_a_correlation_of_one() -> None:
    report = first_chunk_alignment(_oracle, "PickPlaceTwice", SEEDS)
    dx = report["dimensions"]["dx"]
    assert dx["expert_std"] > 0.05, "the seeds should put the cube on both sides"
    assert dx["correlation"] == pytest.approx(1.0, abs=1e-9)
    assert dx["mean_abs_error"] == pytest.approx(0.0, abs=1e-9)


def test_a_blind_policy_has_no_correlation() -> None:
    report = first_chunk_alignment(lambda env, obs, eid: np.zeros((16, 4)), "PickPlaceTwice", SEEDS)
    dx = report["dimensions"]["dx"]
    assert dx["correlation"] is None
    assert dx["mean_abs_error"] > 0.05


@pytest.mark.live
def test_probe_cli_against_a_live_server(server: str, tmp_path: Path) -> None:
    out = tmp_path / "probe.json"
    proc = subprocess.run(
        [sys.executable, "-m", "hamlet_client.probe", "--server", server, "--task", "SwapCubes",
         "--seeds", "3", "--json", str(out)],
        cwd=DIST_DIR, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "SwapCubes: first chunk" in proc.stdout
    report = json.loads(out.read_text())[0]
    assert report["seeds"] == [8000, 8001, 8002] and set(report["dimensions"]) == {"dx", "dy", "dz", "gripper"}
