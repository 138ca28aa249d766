"""Scripted experts: privileged, randomized, always successful demonstrators.

An expert reads the env's true state (layout, which cup is nearest, what is held) — it is
privileged — and plans the whole episode at its first call as a list of primitive operations:

* ``move`` to a pose in a straight line, at a randomized fraction (0.55–1.0) of the max speed;
  the last step is cut to land exactly on the target (poses are on the controller grid, so the
  expert reaches them bit for bit);
* ``close`` until the intended object is grasped, ``open`` until the fingers are fully open;
* ``wait`` a random 0–2 steps after a grasp or a release.

With ``place_jitter`` > 0 a cube is put down anywhere within that distance (per axis) of the
pad's center instead of on it, and later transfers pick it up from where it was put. The env
always starts a cube on its pad's center, so without jitter every demonstrated grasp is at a
pad's center and a policy can learn to aim at the pad instead of the cube; it then misses a cube
it put down off-center itself.

With ``cover_jitter`` > 0 the covering cup is put down anywhere within that distance (per axis)
of the cube instead of centred on it (it still covers: the largest offset is inside
``COVER_TOL``), and the other cup is stacked on the covering cup where it is. Without it every
demonstrated stack lands exactly over the cube, so the data cannot tell "stack on the covering
cup" from "stack on where the cube was", and a policy whose cover is off-centre is shown only
the second (session 51). The stack itself is never jittered: it is centred on the cup below.

With ``standoff`` D > 0 (Cover-and-Stack) each cup's carry stops D short of the hover pose above
its place, along the approach, and waits there a few steps (``standoff_wait`` to 2 more) before the
last straight move and the descent. At the stand-off the place (the cube, or the covering cup)
is still in view beside the carried cup in both cameras, so the last move is one the images show
as an offset between the two; without it the carry only ends where the place has been hidden for
its last 6–10 cm, and a policy has to aim it from where it read the place, absolutely, earlier
(session 53). The stand-off's speeds and waits have a stream of their own, so the rest of a
seed's episode is unchanged.

Every pick and place goes through the *hover pose* above the object or the pad (``HOVER_Z``),
descending and retreating vertically; transits between hover poses go through a random lateral
waypoint (the approach offset) with a random height bump. Hover poses are therefore fixed points
that the expert visits in several phases of an episode — exactly where the tasks need history.

Plans (the ``transfer`` of an object = hover above it, descend, close, retreat, transit, descend,
open, retreat):

* Pick-and-Place N times: ready → transfer the cube to the other pad, N times → ready.
* Cover-and-Stack: transfer the nearest cup onto the cube, then the other cup onto that cup.
* Swap Cubes: blue → auxiliary pad, green → blue's pad, blue → green's pad.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from .world import CUP_NEST, GRASP_Z, MAX_XY_SPEED, MAX_Z_SPEED, READY_POSE, snap

#: height of the hover poses above pads and objects, and of transits
HOVER_Z = 0.32
SPEED_RANGE = (0.55, 1.0)
WAYPOINT_OFFSET = 0.06  # max lateral offset of the transit waypoint (table units)
WAYPOINT_BUMP = 0.08  # max extra height of the transit waypoint
MAX_WAYPOINT_OFFSET = 0.2  # largest lateral waypoint offset accepted
MAX_WAIT = 2
#: largest place jitter accepted: a jittered cube must still rest on the pad
#: (world.SITE_HALF = 0.085 is the pad's half width)
MAX_PLACE_JITTER = 0.06
#: largest cover jitter accepted: a jittered cover must still cover, √2 · 0.02 (plus the grid)
#: < world.COVER_TOL = 0.03
MAX_COVER_JITTER = 0.02
#: largest stand-off accepted (table units): beyond it the place leaves the wrist camera's view
#: at the hover height (its half width there is 0.07 + 0.3 · HOVER_Z ≈ 0.17)
MAX_STANDOFF = 0.2
#: the fewest steps the expert waits at a stand-off by default; it waits up to STANDOFF_WAIT_SPREAD more
STANDOFF_WAIT = 2
STANDOFF_WAIT_SPREAD = 2
#: the longest shortest wait accepted (a chunk's worth: 16 actions)
MAX_STANDOFF_WAIT = 16


class ScriptedExpert:
    """``expert(obs) -> action`` for one env; re-plans whenever the env is reset.

    Args:
        env: a hamlet_sim env (wrapped or not).
        seed: seeds the expert's own randomization (speeds, waypoints, waits, place jitter).
        place_jitter: max offset (per axis, table units) of a cube's place from the pad's
            center; 0 (the default) places on the center.
        cover_jitter: max offset (per axis, table units) of the covering cup from the cube's
            center; 0 (the default) centres it. Drawn from a stream of its own, so the rest of
            a seed's episode (speeds, waypoints, waits) does not change with it.
        waypoint_offset: max lateral offset of the transit waypoint (default
            :data:`WAYPOINT_OFFSET`); 0 makes every transit straight (in x/y; the height bump
            stays). The random draws are the same either way, so the rest of a seed's episode
            (speeds, waits, bumps) does not change with it.
        standoff: Cover-and-Stack: stop each cup's carry this far (table units, at most
            :data:`MAX_STANDOFF`) short of its place and wait there before the last move; 0 (the
            default) carries straight on. Drawn from a stream of its own, like ``cover_jitter``.
        standoff_wait: the fewest steps of that wait (default :data:`STANDOFF_WAIT`, at most
            :data:`MAX_STANDOFF_WAIT`); each wait is drawn up to :data:`STANDOFF_WAIT_SPREAD` longer.
    """

    def __init__(self, env: gym.Env, seed: int | None = None, place_jitter: float = 0.0,
                 waypoint_offset: float = WAYPOINT_OFFSET, cover_jitter: float = 0.0,
                 standoff: float = 0.0, standoff_wait: int = STANDOFF_WAIT) -> None:
        if not 0 <= standoff_wait <= MAX_STANDOFF_WAIT:
            raise ValueError(f"standoff_wait must be in [0, {MAX_STANDOFF_WAIT}] (steps), got {standoff_wait}")
        if not 0.0 <= standoff <= MAX_STANDOFF:
            raise ValueError(f"standoff must be in [0, {MAX_STANDOFF}] (table units; the place must stay in the "
                             f"wrist camera's view), got {standoff}")
        if not 0.0 <= place_jitter <= MAX_PLACE_JITTER:
            raise ValueError(f"place_jitter must be in [0, {MAX_PLACE_JITTER}] (a cube must rest on the pad), got {place_jitter}")
        if not 0.0 <= cover_jitter <= MAX_COVER_JITTER:
            raise ValueError(f"cover_jitter must be in [0, {MAX_COVER_JITTER}] (the cup must still cover the cube), got {cover_jitter}")
        if not 0.0 <= waypoint_offset <= MAX_WAYPOINT_OFFSET:
            raise ValueError(f"waypoint_offset must be in [0, {MAX_WAYPOINT_OFFSET}] (table units), got {waypoint_offset}")
        self.place_jitter = float(place_jitter)
        self.waypoint_offset = float(waypoint_offset)
        self.cover_jitter = float(cover_jitter)
        self.standoff = float(standoff)
        self.standoff_wait = int(standoff_wait)
        # the unwrapped TabletopEnv (typed loosely: the expert only reads its public state)
        self.env: Any = env.unwrapped
        # a stream of its own: the env's np_random is seeded from the same integer
        self.rng = np.random.default_rng(None if seed is None else [int(seed), 0x5EED])
        self.cover_rng = np.random.default_rng(None if seed is None else [int(seed), 0xC0FE])
        self.standoff_rng = np.random.default_rng(None if seed is None else [int(seed), 0x57DF])
        self._episode: int | None = None
        self._ops: list[list[Any]] = []
        self._k = 0
        self._at: tuple[float, float] | None = None  # planned hover xy (None: at the ready pose)

    # ---------------------------------------------------------------- public
    def __call__(self, obs: Any = None) -> np.ndarray:
        """The next action, float32 ``(4,)``. ``obs`` is accepted for the policy signature; the
        expert reads the env's state instead."""
        if self._episode != self.env.episode_id:
            self._plan()
        w = self.env.world
        while self._k < len(self._ops):
            op = self._ops[self._k]
            kind = op[0]
            if kind == "move":
                a = self._move(op[1], op[2], op[3])
                if a is None and self._grasp_descent(self._k) and w.opening < 1.0:
                    # At the grasp pose with the fingers not fully open: only after a failed close
                    # (a nominal plan always arrives open). A close grasps when the opening passes
                    # the object's width, so open fully before closing again.
                    return np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32)
                if a is not None:
                    return a
            elif kind == "close":
                if w.held != op[1]:
                    return np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)
            elif kind == "open":
                if w.held is not None or w.opening < 1.0:
                    return np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32)
            elif kind == "wait":
                if op[1] > 0:
                    op[1] -= 1
                    return np.array([0.0, 0.0, 0.0, self._grip_cmd()], dtype=np.float32)
            self._k += 1
        return np.array([0.0, 0.0, 0.0, self._grip_cmd()], dtype=np.float32)

    @property
    def done(self) -> bool:
        """Whether the plan is exhausted."""
        return self._episode == self.env.episode_id and self._k >= len(self._ops)

    @property
    def phase(self) -> int:
        """Index of the operation being executed (for tests and debugging)."""
        return self._k

    def grasp_descent(self) -> tuple[np.ndarray, float, float] | None:
        """``(grasp pose, xy speed, z speed)`` while the current operation is the descent to a
        grasp (a move followed by a close), else None. Call after the action of the step; the
        recorder uses it to stage deliberate misses (``--miss-rate``)."""
        if self._episode != self.env.episode_id or not self._grasp_descent(self._k):
            return None
        _, pose, sxy, sz = self._ops[self._k]
        return pose.copy(), sxy, sz

    def place_approach(self) -> np.ndarray | None:
        """The place pose while the current operation is the move to the hover pose above a place
        (followed by the descent and the open), else None. Call after the action of the step;
        the recorder uses it to stage places that start their descent short (``--place-miss-rate``)."""
        k = self._k
        if self._episode != self.env.episode_id or k + 2 >= len(self._ops):
            return None
        if self._ops[k][0] == "move" and self._ops[k + 1][0] == "move" and self._ops[k + 2][0] == "open":
            return self._ops[k + 1][1].copy()
        return None

    def move_speed(self) -> tuple[float, float]:
        """The x/y and z speed fractions of the current move ((1, 1) when not moving)."""
        op = self._ops[self._k] if self._episode == self.env.episode_id and self._k < len(self._ops) else None
        return (op[2], op[3]) if op is not None and op[0] == "move" else (1.0, 1.0)

    def skip_to_release(self) -> None:
        """Go on after a place that something else finished (the recorder's place-miss recovery):
        the next operation is the open that follows the descent."""
        while self._k < len(self._ops) and self._ops[self._k][0] != "open":
            self._k += 1

    # ---------------------------------------------------------------- primitives
    def _grasp_descent(self, k: int) -> bool:
        return k + 1 < len(self._ops) and self._ops[k][0] == "move" and self._ops[k + 1][0] == "close"

    def _grip_cmd(self) -> float:
        return 1.0 if self.env.world.held is not None else -1.0

    def _move(self, target: np.ndarray, sxy: float, sz: float) -> np.ndarray | None:
        return move_action(self.env.world.grip, target, sxy, sz, self._grip_cmd())

    def _speed(self) -> tuple[float, float]:
        return float(self.rng.uniform(*SPEED_RANGE)), float(self.rng.uniform(*SPEED_RANGE))

    def _go(self, x: float, y: float, z: float) -> None:
        self._ops.append(["move", snap([x, y, z]), *self._speed()])

    def _transit(self, a: tuple[float, float], b: tuple[float, float], standoff: bool = False) -> None:
        """Hover over ``a`` → random waypoint → (with ``standoff``: the stand-off short of ``b``
        and a wait there) → hover over ``b``."""
        va, vb = np.asarray(a), np.asarray(b)
        d = vb - va
        n = float(np.hypot(*d))
        last = va  # where the last leg to b starts
        standoff = standoff and self.standoff > 0.0
        if n > 0.1:
            perp = np.array([-d[1], d[0]]) / n
            # one draw whatever the range (uniform(-0, 0) draws too), so the rest of the episode
            # does not depend on it
            w = self.waypoint_offset
            m = (va + vb) / 2 + perp * self.rng.uniform(-w, w)
            waypoint = ["move", snap([m[0], m[1], HOVER_Z + self.rng.uniform(0.0, WAYPOINT_BUMP)]), *self._speed()]
            # a waypoint nearer the place than the stand-off would leave no leg to stop short on:
            # then the carry goes straight (its draws made all the same)
            if not standoff or float(np.hypot(*(vb - m))) > self.standoff:
                self._ops.append(waypoint)
                last = m
        if standoff:
            self._stand_off(last, vb)
        self._go(b[0], b[1], HOVER_Z)

    def _stand_off(self, start: np.ndarray, place: np.ndarray) -> None:
        """Stop ``self.standoff`` short of ``place`` on the way from ``start`` and wait there (its
        own random stream: the plan's other draws do not move)."""
        d = place - start
        n = float(np.hypot(*d))
        if n <= self.standoff:
            return  # already closer than the stand-off: nothing to stop short of
        p = place - d / n * self.standoff
        rng = self.standoff_rng
        self._ops.append(["move", snap([p[0], p[1], HOVER_Z]), *(float(rng.uniform(*SPEED_RANGE)) for _ in range(2))])
        self._ops.append(["wait", self.standoff_wait + int(rng.integers(0, STANDOFF_WAIT_SPREAD + 1))])

    def _transfer(self, obj: int, kind: str, src: tuple[float, float], dst: tuple[float, float], dst_base: float,
                  standoff: bool = False) -> None:
        if self._at is None:
            self._go(src[0], src[1], HOVER_Z)  # straight from the ready pose
        elif tuple(self._at) != tuple(src):
            self._transit(self._at, src)
        self._go(src[0], src[1], GRASP_Z[kind])
        self._ops.append(["close", obj])
        self._ops.append(["wait", int(self.rng.integers(0, MAX_WAIT + 1))])
        self._go(src[0], src[1], HOVER_Z)
        self._transit(src, dst, standoff)
        self._go(dst[0], dst[1], dst_base + GRASP_Z[kind])
        self._ops.append(["open"])
        self._ops.append(["wait", int(self.rng.integers(0, MAX_WAIT + 1))])
        self._go(dst[0], dst[1], HOVER_Z)
        self._at = dst

    def _on_pad(self, pad: tuple[float, float]) -> tuple[float, float]:
        """Where a cube is put down on ``pad``: its center, or a jittered point near it."""
        if self.place_jitter == 0.0:
            return pad
        p = snap(np.asarray(pad) + self.rng.uniform(-self.place_jitter, self.place_jitter, 2))
        return float(p[0]), float(p[1])

    def _cover_point(self, cube: tuple[float, float]) -> tuple[float, float]:
        """Where the covering cup is put down: on the cube's center, or a jittered point near it."""
        if self.cover_jitter == 0.0:
            return cube
        p = snap(np.asarray(cube) + self.cover_rng.uniform(-self.cover_jitter, self.cover_jitter, 2))
        return float(p[0]), float(p[1])

    # ---------------------------------------------------------------- plans
    def _plan(self) -> None:
        env = self.env
        self._episode = env.episode_id
        self._ops = []
        self._k = 0
        self._at = None
        lay = env.layout
        name = env.task_name
        if name in ("PickPlaceTwice", "PickPlaceThrice"):
            sides = [lay["start"], "right" if lay["start"] == "left" else "left"]
            at = lay[lay["start"]]
            for k in range(env.n_transfers):
                to = self._on_pad(lay[sides[(k + 1) % 2]])
                self._transfer(0, "cube", at, to, 0.0)
                at = to
            self._go(*READY_POSE)
        elif name == "CoverAndStack":
            near, other = env.progress["nearest"], env.progress["other"]
            cover = self._cover_point(lay["cube"])
            self._transfer(near, "cup", lay["cups"][near - 1], cover, 0.0, standoff=True)
            self._transfer(other, "cup", lay["cups"][other - 1], cover, CUP_NEST, standoff=True)
        elif name == "SwapCubes":
            blue, green = lay["blue"], ("right" if lay["blue"] == "left" else "left")
            blue_at = self._on_pad(lay["aux"])
            self._transfer(0, "cube", lay[blue], blue_at, 0.0)
            self._transfer(1, "cube", lay[green], self._on_pad(lay[blue]), 0.0)
            self._transfer(0, "cube", blue_at, self._on_pad(lay[green]), 0.0)
        else:
            raise ValueError(f"no expert for task {name!r}")


def move_action(grip: np.ndarray, target: np.ndarray, sxy: float, sz: float, grip_cmd: float) -> np.ndarray | None:
    """The action of one straight-line step from ``grip`` towards ``target`` at fractions ``sxy``
    / ``sz`` of the max speeds (cut to land exactly on the target), or None when already there."""
    d = target - grip
    if np.all(np.abs(d) < 1e-9):
        return None
    f = 1.0
    nxy = math.hypot(d[0], d[1])
    if nxy > sxy * MAX_XY_SPEED:
        f = min(f, sxy * MAX_XY_SPEED / nxy)
    if abs(d[2]) > sz * MAX_Z_SPEED:
        f = min(f, sz * MAX_Z_SPEED / abs(d[2]))
    s = d * f
    return np.array([s[0] / MAX_XY_SPEED, s[1] / MAX_XY_SPEED, s[2] / MAX_Z_SPEED, grip_cmd], dtype=np.float32)


def make_expert(env: gym.Env, seed: int | None = None, place_jitter: float = 0.0,
                waypoint_offset: float = WAYPOINT_OFFSET, cover_jitter: float = 0.0,
                standoff: float = 0.0, standoff_wait: int = STANDOFF_WAIT) -> ScriptedExpert:
    """A scripted expert for ``env``: a callable ``expert(obs) -> action`` (float32 ``(4,)``).

    The expert follows the env across resets (it re-plans at the first call of each episode);
    ``seed`` makes its randomization (speeds, approach waypoints, waits, place jitter)
    reproducible. ``place_jitter``, ``waypoint_offset``, ``cover_jitter``, ``standoff``,
    ``standoff_wait``: see :class:`ScriptedExpert`.
    """
    return ScriptedExpert(env, seed=seed, place_jitter=place_jitter, waypoint_offset=waypoint_offset,
                          cover_jitter=cover_jitter, standoff=standoff, standoff_wait=standoff_wait)
