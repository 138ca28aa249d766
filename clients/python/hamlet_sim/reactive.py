"""A feedback expert that can label any state, for DAgger-style data collection.

The scripted expert (:mod:`hamlet_sim.expert`) plans a whole episode at its first call and
follows the plan; its moves end only when the gripper lands on a target exactly, so it cannot
say what to do in a state that a policy reached by its own, inexact, moves. This expert decides
from the current world state at every call (plus one bit of memory, below), so it labels the
states a policy visits: a gripper beside the cube at table height is told to move onto it, a
close on nothing to open again, a transfer the policy skipped to be done.

Its motions follow the scripted expert's: poses on the controller grid, straight-line moves
at a per-episode fraction (``SPEED_RANGE``) of the max speed, vertical descents and retreats
from the hover height (``HOVER_Z``), opening while it moves. It makes no transit waypoint and
no waits. Near its target (within ``correct_radius`` in x/y, below the hover height) it moves
straight onto the grasp or place pose, which is the correction a policy needs; farther off,
below the hover height, it goes up first. With the default radius (0.04) a policy that
descends a few centimetres beside its target is taught to climb back up, and one whose aim
stays that far off learns a loop of descents and climbs (seen in session 8); a larger radius
teaches the diagonal move onto the target instead.

Memory: after a release it retreats straight up to the hover height before anything else —
otherwise, in Pick-and-Place, it would close on the cube it has just put down (which is the
next transfer's cube). It must therefore be called at every step of an episode.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from .envs import CLEAR_Z
from .expert import HOVER_Z, SPEED_RANGE, move_action
from .world import CUP_NEST, GRASP_BAND, GRASP_TOL, GRASP_Z, GRID, GRIP_WIDTH, READY_POSE, snap

#: default: below the hover height and this close (x/y) to a grasp or place pose, move straight
#: onto it
CORRECT_RADIUS = 0.04
#: close when the fingers are this close (x/y) to the object's center, in its grasp band
CLOSE_RADIUS = 0.5 * GRASP_TOL
#: open (release) when this close to the place pose, in x/y and in z
RELEASE_RADIUS = 0.01

#: the hover height as the controller grid reaches it (snap(0.32) is a little above 0.32)
HOVER_TOP = float(snap([HOVER_Z])[0]) + 1e-9

OPEN, CLOSE = -1.0, 1.0


def _first(*actions: np.ndarray | None) -> np.ndarray:
    """The first action that is not None (a move returns None once it is there)."""
    for a in actions:
        if a is not None:
            return a
    raise AssertionError("the last option is always an action")


class ReactiveExpert:
    """``expert(obs) -> action`` for one env, from the env's state at each call.

    Args:
        env: a hamlet_sim env (wrapped or not).
        seed: seeds the per-episode speeds.
        correct_radius: below the hover height and this close (x/y) to a grasp or place pose,
            move straight onto it; farther, go up to the hover height first.
    """

    def __init__(self, env: gym.Env, seed: int | None = None, correct_radius: float = CORRECT_RADIUS) -> None:
        if not correct_radius > 0:
            raise ValueError(f"correct_radius must be positive, got {correct_radius}")
        self.correct_radius = float(correct_radius)
        self.env: Any = env.unwrapped
        self.rng = np.random.default_rng(None if seed is None else [int(seed), 0xEAC7])
        self._episode: int | None = None
        self._speed = (1.0, 1.0)
        self._was_held: int | None = None
        self._retreat = False

    def __call__(self, obs: Any = None) -> np.ndarray:
        """The next action, float32 ``(4,)``; ``obs`` is accepted for the policy signature."""
        env, w = self.env, self.env.world
        if self._episode != env.episode_id:
            self._episode = env.episode_id
            self._speed = (float(self.rng.uniform(*SPEED_RANGE)), float(self.rng.uniform(*SPEED_RANGE)))
            self._was_held, self._retreat = None, False
        if self._was_held is not None and w.held is None:
            self._retreat = True  # something was let go since the last call
        self._was_held = w.held
        if self._retreat:
            a = self._move(np.array([w.grip[0], w.grip[1], max(HOVER_Z, w.grip[2])]), OPEN)
            if a is not None:
                return a
            self._retreat = False
        goal = self._goal()
        if goal[0] == "pick":
            return self._pick(goal[1])
        if goal[0] == "place":
            return self._place(goal[1], goal[2], goal[3])
        if goal[0] == "ready":
            return _first(self._move(np.array(READY_POSE), OPEN), self._still(OPEN))
        # "lift": done; clear the stack or the cubes
        lift = np.array([w.grip[0], w.grip[1], max(HOVER_Z, CLEAR_Z, w.grip[2])])
        return _first(self._move(lift, OPEN), self._still(OPEN))

    # ---------------------------------------------------------------- what to do next
    def _goal(self) -> tuple[Any, ...]:
        env, w = self.env, self.env.world
        name = env.task_name
        if name in ("PickPlaceTwice", "PickPlaceThrice"):
            side = env.progress["side"]
            if w.held == 0:
                done = env.progress["pnp_count"] >= env.n_transfers
                # a cube picked up after the last transfer goes back where it was
                to = side if done else ("right" if side == "left" else "left")
                return ("place", 0, w.site(to).xy, 0.0)
            if env.progress["pnp_count"] < env.n_transfers:
                return ("pick", 0)
            return ("ready",)
        if name == "CoverAndStack":
            near, other = env.progress["nearest"], env.progress["other"]
            if not env.covered():
                if w.held == near:
                    return ("place", near, w.objects[0].xy, 0.0)
                if w.held is not None:
                    return ("place", w.held, w.grip[:2], 0.0)  # the wrong cup: put it down here
                return ("pick", near)
            if not env.stacked():
                if w.held == other:
                    return ("place", other, w.objects[near].xy, CUP_NEST)
                return ("pick", other)
            return ("lift",)
        if name == "SwapCubes":
            blue_start, green_start = env.progress["blue_start"], env.progress["green_start"]
            green_moved = w.in_site(1, blue_start)
            if w.held == 0:
                return ("place", 0, w.site(green_start if green_moved else "aux").xy, 0.0)
            if w.held == 1:
                return ("place", 1, w.site(blue_start).xy, 0.0)
            if green_moved:
                return ("lift",) if w.in_site(0, green_start) else ("pick", 0)
            return ("pick", 1) if w.in_site(0, "aux") else ("pick", 0)
        raise ValueError(f"no reactive expert for task {name!r}")

    # ---------------------------------------------------------------- primitives
    def _pick(self, i: int) -> np.ndarray:
        w = self.env.world
        o = w.objects[i]
        base = w.base(i)
        pose = snap([o.xy[0], o.xy[1], base + GRASP_Z[o.kind]])
        d = math.hypot(*(w.grip[:2] - o.xy))
        in_band = base <= w.grip[2] <= base + GRASP_BAND[o.kind]
        if d <= CLOSE_RADIUS and in_band:
            # Closing grasps when the opening passes the width; once it is past (a close on
            # nothing, or started out of reach), open fully and close again.
            grip = CLOSE if w.opening > GRIP_WIDTH[o.kind] else OPEN
            return _first(self._move(pose, grip), self._still(grip))
        return self._approach(pose, OPEN)

    def _place(self, i: int, xy: np.ndarray, base: float) -> np.ndarray:
        w = self.env.world
        pose = snap([xy[0], xy[1], base + GRASP_Z[w.objects[i].kind]])
        d = math.hypot(*(w.grip[:2] - pose[:2]))
        if d <= RELEASE_RADIUS and abs(w.grip[2] - pose[2]) <= RELEASE_RADIUS:
            return self._still(OPEN)
        return self._approach(pose, CLOSE)

    def _approach(self, pose: np.ndarray, grip: float) -> np.ndarray:
        """Towards a grasp or place pose the way the scripted expert goes: straight onto it when
        close below the hover height, else up to the hover height, across, and down."""
        w = self.env.world
        d = math.hypot(*(w.grip[:2] - pose[:2]))
        if d <= self.correct_radius and w.grip[2] <= HOVER_TOP:
            return _first(self._move(pose, grip), self._still(grip))
        if w.grip[2] < HOVER_TOP - 2 * GRID and d > self.correct_radius:
            return _first(self._move(np.array([w.grip[0], w.grip[1], HOVER_Z]), grip), self._still(grip))
        hover = np.array([pose[0], pose[1], HOVER_Z])
        return _first(self._move(hover, grip), self._move(pose, grip), self._still(grip))

    def _move(self, target: np.ndarray, grip: float) -> np.ndarray | None:
        return move_action(self.env.world.grip, snap(target), *self._speed, grip)

    @staticmethod
    def _still(grip: float) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, grip], dtype=np.float32)
