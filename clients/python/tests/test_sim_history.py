"""History dependence of the hamlet_sim tasks, as a tested property.

For every task we find two states that the env really reaches while the scripted expert acts,
whose observations (table image, wrist image and state vector) are byte-identical, but where the
expert's next action differs — so no policy of the current observation alone can imitate the
expert; it needs the past.

How the states are obtained: the expert is run on the env and every step's observation, the
expert's action and a snapshot of the simulator (``env.get_sim_state()``) are recorded. No state
is edited or aligned by hand: the controller snaps the gripper to a 1/1024 grid and the expert
lands exactly on its hover and grasp poses, so the gripper revisits a pose bit for bit, and
objects are placed back exactly where they were. The snapshots are then restored to check that
the observation is a function of the simulator state alone (nothing hidden in the env).

* Pick-and-Place Twice / Three Times: one episode. The cube is on its start pad with the gripper
  hovering open above it both before the first pick (expert: descend) and after the last place
  (expert: go back to the ready pose) — the same for pad B after the 1st vs the 3rd transfer.
* Cover-and-Stack and Swap Cubes: the ambiguity is between episodes, as in the paper (which cup
  hides the cube; which cube has already been moved). Layout A is sampled from a seed; layout B
  is built from A (B's cube sits where A's far cup is, with its nearest cup on the same side /
  the cube colors exchanged) and checked to lie in the layout sampler's support
  (``validate_layout``); both are passed with ``reset(options={"layout": ...})``.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from hamlet_sim import CoverAndStackEnv, PickPlaceThriceEnv, PickPlaceTwiceEnv, SimState, SwapCubesEnv, make_expert
from hamlet_sim.envs import TabletopEnv
from hamlet_sim.expert import HOVER_Z
from hamlet_sim.world import snap


@dataclass
class Rec:
    key: bytes
    action: np.ndarray
    info: dict[str, Any]
    sim: SimState


def obs_key(obs: dict[str, np.ndarray]) -> bytes:
    return obs["table"].tobytes() + obs["wrist"].tobytes() + obs["state"].tobytes()


def rollout(env: TabletopEnv, *, seed: int | None = None, expert_seed: int = 0, layout: dict | None = None) -> list[Rec]:
    obs, info = env.reset(seed=seed, options={"layout": layout} if layout is not None else None)
    expert = make_expert(env, seed=expert_seed)
    recs = []
    done = False
    while not done:
        a = expert(obs)
        recs.append(Rec(obs_key(obs), a, dict(info), env.get_sim_state()))
        obs, _, terminated, truncated, info = env.step(a)
        done = terminated or truncated
    assert info["success"]
    return recs


def ambiguous_pairs(a: list[Rec], b: list[Rec]) -> list[tuple[Rec, Rec]]:
    """Pairs (ra, rb) with byte-identical observations and clearly different expert actions."""
    by_key: dict[bytes, list[Rec]] = defaultdict(list)
    for r in a:
        by_key[r.key].append(r)
    return [
        (ra, rb)
        for rb in b
        for ra in by_key.get(rb.key, [])
        if float(np.max(np.abs(ra.action - rb.action))) > 0.1
    ]


def check_restorable(env: TabletopEnv, *recs: Rec) -> None:
    for r in recs:
        assert obs_key(env.set_sim_state(r.sim)) == r.key


def hovering(r: Rec) -> bool:
    return r.sim.world.held is None and float(r.sim.world.grip[2]) == float(snap(HOVER_Z))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pick_place_twice_same_view_before_first_and_after_second_transfer(seed: int) -> None:
    env = PickPlaceTwiceEnv()
    recs = rollout(env, seed=seed, expert_seed=seed)
    pairs = [
        (a, b) for a, b in ambiguous_pairs(recs, recs) if a.info["pnp_count"] == 0 and b.info["pnp_count"] == 2
    ]
    assert pairs, "no observation repeats with a different expert action"
    hover = [(a, b) for a, b in pairs if hovering(a)]
    assert hover, "the hover pose over the cube should be ambiguous"
    a, b = hover[0]
    # before the first pick: straight down to the cube; after the second place: up, back to ready
    assert a.action[2] < 0 and abs(a.action[0]) < 1e-6 and abs(a.action[1]) < 1e-6
    assert b.action[2] > 0 and b.action[1] < 0
    assert a.sim.world.objects[0].xy.tobytes() == b.sim.world.objects[0].xy.tobytes()
    check_restorable(env, a, b)


@pytest.mark.parametrize("seed", [0, 1])
def test_pick_place_thrice_needs_to_count_transfers(seed: int) -> None:
    env = PickPlaceThriceEnv()
    recs = rollout(env, seed=seed, expert_seed=seed)
    pairs = [
        (a, b) for a, b in ambiguous_pairs(recs, recs) if a.info["pnp_count"] == 1 and b.info["pnp_count"] == 3
    ]
    hover = [(a, b) for a, b in pairs if hovering(a)]
    assert hover, "hovering over the cube after the 1st and the 3rd transfer should look the same"
    a, b = hover[0]
    assert a.action[2] < 0  # one more round trip to go: pick the cube again
    assert b.action[2] > 0  # done: return to the ready pose
    check_restorable(env, a, b)


def _mirror_cover_layout(env: CoverAndStackEnv, lay: dict) -> dict | None:
    cube = np.array(lay["cube"])
    cups = [np.array(c) for c in lay["cups"]]
    d = [math.dist(cube, c) for c in cups]
    near, far = cups[int(np.argmin(d))], cups[int(np.argmax(d))]
    off = near - cube
    for ang in np.linspace(0.0, 2 * math.pi, 24, endpoint=False):
        c, s = math.cos(ang), math.sin(ang)
        v = far + np.array([c * off[0] - s * off[1], s * off[0] + c * off[1]])
        cand = {"cube": far.tolist(), "cups": [cube.tolist(), v.tolist()]}
        try:
            return env.validate_layout(cand)
        except ValueError:
            continue
    return None


def test_cover_and_stack_which_cup_hides_the_cube() -> None:
    env = CoverAndStackEnv()
    for seed in range(100):
        env.reset(seed=seed)
        lay_a = env.layout
        lay_b = _mirror_cover_layout(env, lay_a)
        if lay_b is not None:
            break
    assert lay_b is not None
    recs_a = rollout(env, layout=lay_a, expert_seed=7)
    recs_b = rollout(env, layout=lay_b, expert_seed=7)
    pairs = [(a, b) for a, b in ambiguous_pairs(recs_a, recs_b) if a.info["partial_success"] and b.info["partial_success"]]
    assert pairs, "after covering, the two episodes should pass through identical views"
    a, b = next((a, b) for a, b in pairs if hovering(a))
    # A hovers over the far cup to pick it up (down); B hovers over the cup hiding its cube and
    # must leave for the other cup (sideways)
    assert a.action[2] < 0 and abs(a.action[0]) + abs(a.action[1]) < 1e-6
    assert abs(b.action[0]) + abs(b.action[1]) > 0.1
    # the cube is invisible in both: no blue pixel in either view
    for r in (a, b):
        obs = env.set_sim_state(r.sim)
        for view in ("table", "wrist"):
            img = obs[view].astype(int)
            assert not np.any((img[..., 2] > 150) & (img[..., 0] < 100)), view
    check_restorable(env, a, b)


def test_swap_cubes_which_cube_was_moved_last() -> None:
    env = SwapCubesEnv()
    env.reset(seed=5)
    lay_a = env.layout
    lay_b = env.validate_layout({**lay_a, "blue": "right" if lay_a["blue"] == "left" else "left"})
    recs_a = rollout(env, layout=lay_a, expert_seed=3)
    recs_b = rollout(env, layout=lay_b, expert_seed=3)
    pairs = ambiguous_pairs(recs_a, recs_b)
    assert pairs
    # Every scene of one episode recurs in the other (B runs through A's scenes in reverse). The
    # one the paper describes: blue staged on the auxiliary pad, green on the pad blue started
    # from in A, the other pad empty, the gripper hovering open over green.
    green_pad = np.array(lay_a[lay_a["blue"]])
    staged = [
        (a, b)
        for a, b in pairs
        if a.sim.world.in_site(0, "aux") and hovering(a) and np.array_equal(a.sim.world.grip[:2], green_pad)
    ]
    assert staged
    a, b = staged[0]
    assert a.sim.world.in_site(1, lay_a["blue"])  # in A, green was already moved onto blue's pad
    assert b.sim.world.in_site(1, lay_a["blue"])  # in B, green has not moved (it started there)
    assert abs(a.action[0]) + abs(a.action[1]) > 0.1  # A: go fetch blue from the auxiliary pad
    assert b.action[2] < 0 and abs(b.action[0]) + abs(b.action[1]) < 1e-6  # B: go down, pick green up
    check_restorable(env, a, b)
