"""docs/results/diagnostics/cover_occlusion.py: its visibility test and the carry it measures.

The script's numbers (how far from the cube the carried cup is when the cube drops out of
sight) mean something only if "the cube shows" is true when it is in plain view and false
when a cup sits on it, and if the carry it records ends at the cover.
"""

from __future__ import annotations

import gymnasium as gym
import pytest

import hamlet_sim  # noqa: F401  (registers the environments)


@pytest.fixture(scope="module")
def occlusion(diagnostic):
    return diagnostic("cover_occlusion")


def test_the_cube_shows_in_plain_view_and_not_under_a_cup(occlusion) -> None:
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    env.reset(seed=3)
    world = env.unwrapped.world
    cube = next(i for i, o in enumerate(world.objects) if o.kind == "cube")
    cup = next(i for i, o in enumerate(world.objects) if o.kind == "cup")
    table, _ = occlusion.cube_shows(world, cube)
    assert table
    before = world.objects[cube].xy.copy()
    world.objects[cup].xy = world.objects[cube].xy.copy()  # a cup drawn right over the cube
    world.objects[cup].covers = cube
    assert occlusion.cube_shows(world, cube)[0] is False
    assert (world.objects[cube].xy == before).all()  # the probe puts the cube back


def test_a_carry_ends_at_the_cover_with_the_cube_hidden(occlusion) -> None:
    steps = occlusion.carry(40000)
    assert steps is not None and len(steps) > 10
    dist, table, wrist = zip(*steps)
    assert dist[-1] < 0.03  # the expert releases over the cube
    assert not table[-1] and not wrist[-1]  # where it is hidden by the cup it carries
    assert table[0] or wrist[0]  # and seen when the carry begins
