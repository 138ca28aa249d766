"""docs/results/diagnostics/precision_budget.py: chunked execution of the feedback expert.

Its numbers are only meaningful if executing the expert's planned chunks open loop, with no
error added, loses nothing against the expert itself, if planning a chunk leaves the real
episode untouched, and if the added error really reaches the env.
"""

from __future__ import annotations

import numpy as np
import pytest

import hamlet_sim
from hamlet_sim.reactive import ReactiveExpert


@pytest.fixture(scope="module")
def budget(diagnostic):
    return diagnostic("precision_budget")


@pytest.mark.parametrize("task", hamlet_sim.TASKS)
def test_chunks_without_error_succeed_like_the_expert(budget, task: str) -> None:
    for seed in range(3):
        success, partial, chunks = budget.run_episode(task, 50000 + seed, 16, 0.0, False, 0.0)
        assert success and partial, f"{task} seed {50000 + seed}: the error-free chunked expert failed"
        assert chunks >= 2


def test_planning_a_chunk_leaves_the_episode_untouched(budget) -> None:
    env = hamlet_sim.make("PickPlaceTwice")
    env.reset(seed=3)
    expert = ReactiveExpert(env, seed=3)
    before = env.unwrapped.get_sim_state()
    chunk = budget.expert_chunk(env, expert, 16)
    after = env.unwrapped.get_sim_state()
    assert len(chunk) == 16
    assert any(np.abs(a[:3]).max() > 0 for a in chunk), "the chunk should move the gripper"
    assert repr(before) == repr(after)


@pytest.mark.parametrize("per_episode", [False, True])
def test_a_large_bias_breaks_the_task(budget, per_episode: bool) -> None:
    results = [budget.run_episode("PickPlaceTwice", 50000 + s, 16, 0.5, per_episode, 0.0) for s in range(3)]
    assert not any(success for success, _, _ in results)
