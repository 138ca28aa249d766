"""docs/results/diagnostics/grasp_path.py against a live server and the real simulator: the
header names the cup the task asks for, the printed offsets are the gripper's from it, and one
state line is printed per ``every`` steps until the grasp or the step limit."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import pytest

import hamlet_sim
from hamlet_sim.world import READY_POSE

pytestmark = pytest.mark.live


def test_grasp_path_follows_one_episode(server: str, diagnostic) -> None:
    from hamlet_client import PolicyClient

    grasp_path = diagnostic("grasp_path")
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    with PolicyClient(server) as client:
        lines = grasp_path.run(client, env, 9004, every=7)
    probe = hamlet_sim.make("CoverAndStack")
    probe.reset(seed=9004)
    u = probe.unwrapped
    cup = u.world.objects[u.progress["nearest"]].xy
    head = re.match(r"seed 9004: cup to take at \(([\d.]+), ([\d.]+)\); (?:grasped .* at t (\d+)|no grasp in (\d+) steps)", lines[0])
    assert head, lines[0]
    assert (float(head[1]), float(head[2])) == pytest.approx((cup[0], cup[1]), abs=6e-4)
    steps = int(head[3] or head[4])
    assert 0 < steps <= u.step_limit
    assert len(lines) - 1 == math.ceil(steps / 7)  # t 0, 7, 14, ... below the last step
    first = re.search(r"t   0: grip .*- cup to take \(([-+\d.]+), ([-+\d.]+)\)", lines[1])
    assert first, lines[1]
    assert (float(first[1]), float(first[2])) == pytest.approx((READY_POSE[0] - cup[0], READY_POSE[1] - cup[1]), abs=6e-4)
