"""docs/results/diagnostics/carry_pause.py: whether a carry stops short of the cube where the stand-off demonstrations wait.

It only tells a policy that stops from one that does not if the scripted expert with a
stand-off is found still at the stand-off in every carry, the plain expert (whose carry never
stops: the lift and the descent are vertical moves, not stillness) nowhere, and an episode that
never grasps a cup is counted apart.
"""

from __future__ import annotations

import gymnasium as gym
import pytest


@pytest.fixture(scope="module")
def carry_pause(diagnostic):
    return diagnostic("carry_pause")


def test_the_stand_off_expert_is_still_at_the_stand_off_and_the_plain_one_never(carry_pause) -> None:
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    with_standoff = [carry_pause.episode(None, env, seed, standoff=0.15) for seed in range(9000, 9008)]
    plain = [carry_pause.episode(None, env, seed) for seed in range(9000, 9008)]
    for r in with_standoff:
        assert r["carry_steps"] is not None and r["spells"] == [pytest.approx(0.15, abs=0.002)], r
        # the trace shows the stop: steps that do not move, at the stand-off, among ones that do
        at_rest = [d for d, moved in r["trace"] if moved == 0.0]
        assert at_rest and all(abs(d - 0.15) < 0.002 for d in at_rest)
        assert max(moved for _, moved in r["trace"]) > 0.02
    for r in plain:
        assert r["carry_steps"] is not None and r["spells"] == [], r
    assert "within 0.05 of the stand-off 0.15 in 8" in carry_pause.summary(with_standoff, 0.15)[0]
    assert "held still in the carry" in carry_pause.summary(plain, 0.15)[0]
    assert "in 0; within 0.05 of the stand-off 0.15 in 0" in carry_pause.summary(plain, 0.15)[0]


def test_an_episode_without_a_grasp_is_not_a_carry(carry_pause) -> None:
    rows = [{"seed": 1, "spells": [], "carry_steps": None}, {"seed": 2, "spells": [0.16], "carry_steps": 30}]
    line = carry_pause.summary(rows, 0.15)[0]
    assert line.startswith("2 episodes: a cup carried in 1;") and line.endswith("in 1")
