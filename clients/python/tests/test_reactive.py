"""The feedback expert (:mod:`hamlet_sim.reactive`): it finishes every task from the start and
from states a policy's own moves leave it in, and its labels in such states are corrections."""

from __future__ import annotations

import numpy as np
import pytest

import hamlet_sim
from hamlet_sim.expert import HOVER_Z
from hamlet_sim.reactive import ReactiveExpert
from hamlet_sim.world import GRASP_TOL, GRASP_Z, GRIP_WIDTH, snap


def run(env, expert, seed: int, junk_until: int = 0, steps: int | None = None):
    """Roll the expert out; before step ``junk_until``, 30 % of the 16-step chunks execute
    random actions instead (as a bad policy would), which the expert must then recover from."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    junk, d = False, np.zeros(4)
    for t in range(steps or env.unwrapped.step_limit):
        a = expert(obs)
        if t % 16 == 0:
            junk, d = t < junk_until and rng.random() < 0.3, rng.uniform(-1, 1, 4)
        if junk:
            a = np.clip(d + rng.normal(0, 0.3, 4), -1, 1).astype(np.float32)
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return info


@pytest.mark.parametrize("correct_radius", [0.04, 0.12])
@pytest.mark.parametrize("task", list(hamlet_sim.TASKS))
def test_finishes_every_task_within_the_step_limit(task: str, correct_radius: float) -> None:
    env = hamlet_sim.make(task)
    for seed in range(5):
        info = run(env, ReactiveExpert(env, seed=seed, correct_radius=correct_radius), 300 + seed)
        assert info["success"], f"{task} seed {300 + seed}: {info}"


@pytest.mark.parametrize("correct_radius", [0.04, 0.12])
@pytest.mark.parametrize("task", list(hamlet_sim.TASKS))
def test_recovers_from_random_actions(task: str, correct_radius: float) -> None:
    # Random chunks knock the cube off, close on nothing, release in the wrong place; the
    # expert reads the state afresh and finishes anyway (given time: the junk costs steps).
    env = hamlet_sim.make(task, step_limit=3000)
    for seed in range(6):
        expert = ReactiveExpert(env, seed=seed, correct_radius=correct_radius)
        info = run(env, expert, 400 + seed, junk_until=200, steps=3000)
        assert info["success"], f"{task} seed {400 + seed}: {info}"


def pnp_env(seed: int = 7):
    env = hamlet_sim.make("PickPlaceTwice")
    env.reset(seed=seed)
    return env, env.unwrapped.world


def test_beside_the_cube_at_table_height_it_moves_onto_it() -> None:
    env, w = pnp_env()
    cube = w.objects[0].xy.copy()
    w.grip = snap([cube[0] - 0.03, cube[1] + 0.02, GRASP_Z["cube"]])
    a = ReactiveExpert(env, seed=0)()
    assert a[0] > 0 and a[1] < 0, f"{a}: not towards the cube"
    assert a[3] < 0, "it must not close out of reach"


def test_close_on_nothing_opens_then_closes_again() -> None:
    env, w = pnp_env()
    cube = w.objects[0].xy.copy()
    w.grip = snap([cube[0], cube[1], GRASP_Z["cube"]])
    expert = ReactiveExpert(env, seed=0)
    w.opening = GRIP_WIDTH["cube"] - 0.2  # closed past the cube's width without grasping it
    assert expert()[3] < 0
    w.opening = 1.0
    assert expert()[3] > 0
    assert np.hypot(*(w.grip[:2] - cube)) < GRASP_TOL


def test_after_a_release_it_retreats_before_picking_again() -> None:
    # In Pick-and-Place the next transfer's cube is the one just put down: without its one bit
    # of memory the expert would close on it again at once.
    env, w = pnp_env()
    expert = ReactiveExpert(env, seed=0)
    obs = None
    for _ in range(400):
        held_before = w.held
        a = expert(obs)
        obs, *_ = env.step(a)
        if held_before is not None and w.held is None:
            break
    assert env.unwrapped.progress["pnp_count"] == 1
    for _ in range(3):
        a = expert(obs)
        assert a[2] > 0 and a[3] < 0, f"{a}: not retreating open"
        obs, *_ = env.step(a)
    while w.grip[2] < HOVER_Z:
        obs, *_ = env.step(expert(obs))
    a = expert(obs)
    assert a[2] < 0, "from the hover pose it goes down for the next transfer"


def test_a_larger_correct_radius_moves_diagonally_onto_the_place_instead_of_climbing() -> None:
    # Holding the cube 8 cm short of the pad, below the hover height: by default the expert
    # climbs to the hover height first; with correct_radius 0.12 it heads down and across.
    env, w = pnp_env()
    u = env.unwrapped
    cube = w.objects[0].xy.copy()
    w.grip = snap([cube[0], cube[1], GRASP_Z["cube"]])
    w.opening = GRIP_WIDTH["cube"]
    w.held = 0
    side = u.progress["side"]
    pad = w.site("right" if side == "left" else "left").xy
    toward = (pad - cube) / np.hypot(*(pad - cube))
    start = pad - 0.08 * toward
    w.grip = snap([start[0], start[1], 0.2])
    w.objects[0].xy = w.grip[:2].copy()
    climb = ReactiveExpert(env, seed=0)()
    assert climb[2] > 0 and abs(climb[0]) < 1e-6 and abs(climb[1]) < 1e-6, f"{climb}: not straight up"
    direct = ReactiveExpert(env, seed=0, correct_radius=0.12)()
    assert direct[2] < 0, f"{direct}: not down"
    assert float(np.dot(direct[:2], toward)) > 0, f"{direct}: not towards the pad"
    assert direct[3] > 0, "it keeps holding the cube"
    with pytest.raises(ValueError, match="correct_radius"):
        ReactiveExpert(env, correct_radius=0.0)
