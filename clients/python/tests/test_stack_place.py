"""docs/results/diagnostics/stack_place.py: where the second cup goes, against the covering cup and the cube.

Its slope only means something if it tells the two targets apart: the scripted expert whose
covers go down off-centre (and whose stacks follow them) must measure 1, stacks that go over
the cube whatever the cover did must measure 0, a cup put down far from the stack must not
count, and centred covers must give no slope at all.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hamlet_sim.world import COVER_TOL


@pytest.fixture(scope="module")
def stack_place(diagnostic):
    return diagnostic("stack_place")


def test_the_jittered_expert_follows_its_covering_cup(stack_place) -> None:
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    rows = [stack_place.episode(None, env, seed, cover_jitter=0.02) for seed in range(9000, 9006)]
    for r in rows:
        assert r["stacked"], r
        assert 0.0 < np.hypot(*r["cover_offset"]) <= COVER_TOL
        np.testing.assert_allclose(r["stack_from_cup"], 0.0, atol=1e-9)
        np.testing.assert_allclose(r["stack_from_cube"], r["cover_offset"], atol=1e-9)
    s, se, points = stack_place.slope(rows)
    assert s == pytest.approx(1.0) and se == pytest.approx(0.0, abs=1e-9) and points == 12
    assert "stacked 6" in stack_place.summary(rows)[0]


def test_stacks_over_the_cube_measure_zero_and_centred_covers_none(stack_place) -> None:
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(40):
        cover = rng.uniform(-0.02, 0.02, 2)
        stack = rng.normal(0.0, 0.002, 2)  # over the cube, whatever the cover did
        rows.append({"cover_offset": cover.tolist(), "stack_from_cube": stack.tolist(),
                     "stack_from_cup": (stack - cover).tolist(), "stacked": True})
    s, se, points = stack_place.slope(rows)
    assert abs(s) < 3 * se and se < 0.2 and points == 80
    # a cup put down far from the stack (not aimed at it) is left out of the fit
    far = {"cover_offset": [0.02, 0.02], "stack_from_cube": [0.52, 0.02], "stack_from_cup": [0.5, 0.0], "stacked": False}
    assert stack_place.slope(rows + [far]) == (s, se, points)
    centred = [dict(r, cover_offset=[0.0, 0.0]) for r in rows]
    assert stack_place.slope(centred) is None
    assert stack_place.slope([{"cover_offset": None, "stack_from_cup": None, "stack_from_cube": None}]) is None


def test_summarize_reads_back_the_printed_episodes(stack_place) -> None:
    rows = [
        {"seed": 9000, "cover_offset": None, "stack_from_cup": None, "stack_from_cube": None, "stacked": False},
        {"seed": 9001, "cover_offset": [0.0123, -0.004], "stack_from_cup": [-0.02, 0.031],
         "stack_from_cube": [-0.0077, 0.027], "stacked": True},
        {"seed": 9002, "cover_offset": [0.01, 0.0], "stack_from_cup": None, "stack_from_cube": None, "stacked": False},
    ]
    back = stack_place.parse([stack_place.format_row(r) + "\n" for r in rows] + ["3 episodes: covered 2 ...\n"])
    assert [r["seed"] for r in back] == [9000, 9001, 9002]
    for r, b in zip(rows, back):
        assert b["stacked"] == r["stacked"]
        for key in ("cover_offset", "stack_from_cup", "stack_from_cube"):
            if r[key] is None:
                assert b[key] is None
            else:
                np.testing.assert_allclose(b[key], r[key], atol=5e-4)
