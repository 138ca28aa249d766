"""``python -m hamlet_client.dagger`` against a live server and the real simulator."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import hamlet_sim
from hamlet_sim.reactive import ReactiveExpert

pytestmark = pytest.mark.live

DIST_DIR = Path(__file__).resolve().parents[1]


def dagger(server: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hamlet_client.dagger", "--server", server, "--task", "PickPlaceTwice",
         "--seed", "40", "--out", str(out), "--quiet", *extra],
        cwd=DIST_DIR, capture_output=True, text=True, timeout=1800,
    )


def episode(out: Path, i: int) -> dict:
    return pq.read_table(out / f"data/chunk-000/episode_{i:06d}.parquet").to_pydict()


def test_with_beta_1_the_episode_is_the_experts_own(server: str, tmp_path: Path) -> None:
    # The expert executes every chunk, so the recording is exactly a rollout of the expert alone
    # (the policy is still called every chunk, as its memory must be).
    out = tmp_path / "all-expert"
    proc = dagger(server, out, "--episodes", "1", "--beta", "1")
    assert proc.returncode == 0, proc.stderr
    assert "the policy executed 0 of the steps" in proc.stdout
    env = hamlet_sim.make("PickPlaceTwice")
    obs, _ = env.reset(seed=40)
    expert = ReactiveExpert(env, seed=40)
    actions, states = [], []
    while True:
        a = expert(obs)
        actions.append(a)
        states.append(obs["state"])
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    ep = episode(out, 0)
    np.testing.assert_array_equal(np.array(ep["action"], np.float32), np.array(actions))
    np.testing.assert_array_equal(np.array(ep["observation.state"], np.float32), np.array(states))


def test_with_beta_0_the_policy_drives_and_every_frame_is_labelled(server: str, tmp_path: Path) -> None:
    out = tmp_path / "all-policy"
    proc = dagger(server, out, "--episodes", "2", "--beta", "0", "--execute", "8")
    assert proc.returncode == 0, proc.stderr
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 2
    frames = sum(len(episode(out, i)["action"]) for i in range(2))
    assert frames == info["total_frames"] > 0
    assert f"the policy executed {frames} of the steps" in proc.stdout
    labels = np.concatenate([np.array(episode(out, i)["action"], np.float32) for i in range(2)])
    assert np.all(np.abs(labels) <= 1.0) and set(np.unique(labels[:, 3])) <= {-1.0, 1.0}


def test_bad_arguments_are_named(server: str, tmp_path: Path) -> None:
    proc = dagger(server, tmp_path / "x", "--episodes", "1", "--beta", "1.5")
    assert proc.returncode == 2 and "--beta must be in [0, 1]" in proc.stderr
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    proc = dagger(server, tmp_path / "full", "--episodes", "1")
    assert proc.returncode == 2 and "is not empty" in proc.stderr
