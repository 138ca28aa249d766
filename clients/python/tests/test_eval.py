"""Tests of ``python -m hamlet_client.eval`` against the fake server and a fake ``hamlet_sim``."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from conftest import FakeServer
from hamlet_client import PolicyClient
from hamlet_client import eval as hamlet_eval


class FakeTaskEnv(gym.Env):
    """A stand-in with the ``hamlet_sim`` interface: even seeds succeed after 20 steps, odd seeds
    reach partial success after 10 steps and truncate at the 40-step limit."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, name: str) -> None:
        self.name = name
        self.instruction = f"do the {name} task"
        self.observation_space = gym.spaces.Dict(
            {
                "table": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
                "wrist": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
                "state": gym.spaces.Box(-np.inf, np.inf, (4,), np.float32),
            }
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.actions: list[np.ndarray] = []
        self.t = 0
        self.seed_ = 0

    def _obs(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(self.seed_ * 1000 + self.t)
        return {
            "table": rng.integers(0, 256, (64, 64, 3), dtype=np.uint8),
            "wrist": rng.integers(0, 256, (64, 64, 3), dtype=np.uint8),
            "state": rng.standard_normal(4).astype(np.float32),
        }

    def _info(self) -> dict[str, bool]:
        if self.seed_ % 2 == 0:
            return {"success": self.t >= 20, "partial_success": self.t >= 10}
        return {"success": False, "partial_success": 10 <= self.t < 12}  # achieved, then lost

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.seed_, self.t, self.actions = int(seed or 0), 0, []
        return self._obs(), self._info()

    def step(self, action: np.ndarray):
        assert action.shape == (4,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0)
        self.actions.append(action)
        self.t += 1
        info = self._info()
        return self._obs(), 0.0, info["success"], self.t >= 40 and not info["success"], info


@pytest.fixture
def fake_sim(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    mod = types.ModuleType("hamlet_sim")
    mod.TASKS = {n: f"hamlet_sim/{n}-v0" for n in ["PickPlaceTwice", "CoverAndStack", "SwapCubes", "PickPlaceThrice"]}
    mod.envs = []

    def make(name: str) -> FakeTaskEnv:
        env = FakeTaskEnv(name)
        mod.envs.append(env)
        return env

    mod.make = make
    monkeypatch.setitem(sys.modules, "hamlet_sim", mod)
    return mod


def test_run_episode_executes_chunks(fake_server: FakeServer, fake_sim: types.ModuleType) -> None:
    with PolicyClient(fake_server.target) as client:
        env = fake_sim.make("SwapCubes")
        lat: list[float] = []
        rec = hamlet_eval.run_episode(client, env, "SwapCubes", 4, latencies_ms=lat)
    assert rec.success and rec.partial_success and rec.steps == 20 and rec.calls == 2
    assert rec.episode_id == "eval-SwapCubes-4" and len(lat) == 2
    # the whole first chunk, then the first 4 actions of the second one
    from conftest import FakePolicyService

    np.testing.assert_array_equal(np.stack(env.actions[:16]), FakePolicyService.expected_actions(rec.episode_id, 0))
    np.testing.assert_array_equal(np.stack(env.actions[16:]), FakePolicyService.expected_actions(rec.episode_id, 1)[:4])
    assert rec.episode_id in fake_server.service.ended  # the episode was ended


def test_run_episode_truncates(fake_server: FakeServer, fake_sim: types.ModuleType) -> None:
    with PolicyClient(fake_server.target) as client:
        rec = hamlet_eval.run_episode(client, fake_sim.make("SwapCubes"), "SwapCubes", 3, execute=8)
    assert not rec.success and rec.partial_success  # partial success counts if ever reached
    assert rec.steps == 40 and rec.calls == 5


def test_run_episode_live_id_gets_suffix(fake_server: FakeServer, fake_sim: types.ModuleType, capsys) -> None:
    with PolicyClient(fake_server.target) as client:
        client.start_episode("leftover", episode_id="eval-SwapCubes-0")
        rec = hamlet_eval.run_episode(client, fake_sim.make("SwapCubes"), "SwapCubes", 0)
    assert rec.episode_id.startswith("eval-SwapCubes-0-") and rec.success
    assert "is live" in capsys.readouterr().err


def test_cli_one_task(fake_server: FakeServer, fake_sim: types.ModuleType, tmp_path: Path, capsys) -> None:
    out = tmp_path / "r.json"
    rc = hamlet_eval.main(["--server", fake_server.target, "--task", "CoverAndStack", "--trials", "4",
                           "--seed", "10", "--json", str(out), "--no-progress"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["task"] == "CoverAndStack" and data["trials"] == 4
    assert data["success_rate"] == 0.5 and data["partial_success_rate"] == 1.0
    assert set(data["latency_ms"]) >= {"p50", "p99"} and data["latency_ms"]["calls"] == 2 * 2 + 3 * 2
    assert [e["seed"] for e in data["episodes"]] == [10, 11, 12, 13]
    assert [e["success"] for e in data["episodes"]] == [True, False, True, False]
    assert set(data["episodes"][0]) >= {"seed", "success", "partial_success", "steps"}
    table = capsys.readouterr().out
    assert "Cover-and-Stack" in table and "Cover Cube" in table and "Success" in table and "Avg." in table
    assert "100.0" in table and "50.0" in table and "p50" in table and "p99" in table
    assert not fake_server.service.episodes  # every episode ended


def test_cli_all_tasks(fake_server: FakeServer, fake_sim: types.ModuleType, tmp_path: Path, capsys) -> None:
    out = tmp_path / "all.json"
    rc = hamlet_eval.main(["--server", fake_server.target, "--task", "all", "--trials", "2", "--seed", "0",
                           "--json", str(out), "--workers", "2", "--no-progress"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert [t["task"] for t in data["tasks"]] == list(fake_sim.TASKS)
    for t in data["tasks"]:
        assert t["trials"] == 2 and t["success_rate"] == 0.5
        assert [e["seed"] for e in t["episodes"]] == [0, 1]
    assert data["average"] == {"success_rate": 0.5, "partial_success_rate": 1.0}
    table = capsys.readouterr().out
    for title in ["Pick-and-Place Twice", "PnP Once", "Swap Cubes", "Stage Cube", "Pick-and-Place Thrice"]:
        assert title in table


def test_cli_errors(fake_server: FakeServer, fake_sim: types.ModuleType, capsys) -> None:
    assert hamlet_eval.main(["--server", fake_server.target, "--task", "Nope", "--trials", "1"]) == 2
    assert "unknown task" in capsys.readouterr().err
    from conftest import _free_port

    assert hamlet_eval.main(["--server", f"127.0.0.1:{_free_port()}", "--task", "SwapCubes", "--trials", "1",
                             "--timeout", "0.5"]) == 2
    assert "cannot reach" in capsys.readouterr().err


def test_format_table_alignment() -> None:
    r = hamlet_eval.TaskResult("PickPlaceTwice", 0, [hamlet_eval.EpisodeRecord(0, True, True, 10, 1, "e")], [5.0], [4.0])
    text = hamlet_eval.format_table([r])
    lines = text.splitlines()
    assert "Pick-and-Place Twice" in lines[1] and "PnP Once  Success" in lines[2]
    assert "100.0" in lines[4] and lines[4].endswith("| 100.0")
    assert lines[1].index("|") == lines[2].index("|") == lines[4].index("|")
