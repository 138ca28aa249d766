"""The four history-dependent tasks as gymnasium environments.

Every task shares the world of :mod:`hamlet_sim.world`, the observation
``{"table": (64, 64, 3) uint8, "wrist": (64, 64, 3) uint8, "state": (4,) float32}`` with
``state = [x, y, z, gripper]`` and the action ``Box(-1, 1, (4,))`` ``[dx, dy, dz, gripper]``
(motion deltas as fractions of the per-step max speed; gripper ``> 0`` closes, otherwise opens).

A task adds a layout sampler (randomized per ``reset(seed=...)``; an explicit layout can be
given with ``reset(options={"layout": {...}})`` and must lie in the sampler's support, see
:meth:`TabletopEnv.validate_layout`), progress bookkeeping on releases, and the success and
partial-success criteria of the paper. Both criteria latch: once reached they stay ``True`` for
the rest of the episode. The episode terminates on success and truncates at ``step_limit``
(2.5 × the measured mean expert episode length, per task).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .world import GRID, IMAGE_SIZE, READY_POSE, Obj, Site, World, snap

FPS = 10
#: gripper height at or above which a finished Cover-and-Stack / Swap Cubes counts as released
CLEAR_Z = 0.25
#: distance to the ready pose (xy, z) within which the gripper "has returned"
READY_TOL_XY = 0.03
READY_TOL_Z = 0.05

Layout = dict[str, Any]

# Expert episode lengths, measured with `python -m hamlet_sim.measure` (runs the scripted expert
# with expert seed = env seed = s for s in 0..99 and prints mean / max / min / std of the
# number of steps to success). The step limit is ceil(2.5 × mean).
EXPERT_MEAN_STEPS = {
    "PickPlaceTwice": 151.45,  # min 131, max 171, std 9.0 -> limit 379
    "PickPlaceThrice": 208.29,  # min 182, max 229, std 9.0 -> limit 521
    "CoverAndStack": 120.75,  # min 96, max 151, std 10.8 -> limit 302
    "SwapCubes": 211.41,  # min 191, max 230, std 8.6 -> limit 529
}
STEP_LIMITS = {k: math.ceil(2.5 * v) for k, v in EXPERT_MEAN_STEPS.items()}


@dataclass
class SimState:
    """Everything :meth:`TabletopEnv.set_sim_state` needs to restore an episode exactly."""

    world: World
    progress: dict[str, Any]
    layout: Layout
    t: int
    success: bool
    partial: bool


#: object and site slots of :meth:`TabletopEnv.scene_state`
SCENE_OBJECTS = 3
SCENE_SITES = 3
#: names of the scene vector's dimensions (``observation.environment_state``)
SCENE_NAMES: tuple[str, ...] = tuple(
    [f"object{i}.{c}" for i in range(SCENE_OBJECTS) for c in ("x", "y", "z")]
    + [f"site{i}.{c}" for i in range(SCENE_SITES) for c in ("x", "y")]
)


def _point(v: Any) -> tuple[float, float]:
    p = snap(np.asarray(v, dtype=np.float64).reshape(2))
    return float(p[0]), float(p[1])


def _in_box(p: tuple[float, float], box: tuple[float, float, float, float]) -> bool:
    return box[0] <= p[0] <= box[1] and box[2] <= p[1] <= box[3]


def _uniform(rng: np.random.Generator, box: tuple[float, float, float, float]) -> tuple[float, float]:
    """A uniform point of ``box`` on the controller grid (grid points inside the box only)."""
    lo = np.ceil(np.array([box[0], box[2]]) / GRID) * GRID
    hi = np.floor(np.array([box[1], box[3]]) / GRID) * GRID
    p = np.clip(snap(rng.uniform(lo, hi)), lo, hi)
    return float(p[0]), float(p[1])


def frame(obs: dict[str, np.ndarray], scale: int = 4) -> np.ndarray:
    """Both camera views side by side (table left, wrist right), upscaled by ``scale`` (nearest)."""
    table = np.kron(obs["table"], np.ones((scale, scale, 1), dtype=np.uint8))
    wrist = np.kron(obs["wrist"], np.ones((scale, scale, 1), dtype=np.uint8))
    sep = np.full((table.shape[0], max(2, scale), 3), 255, dtype=np.uint8)
    return np.concatenate([table, sep, wrist], axis=1)


class TabletopEnv(gym.Env):
    """Base class of the tasks. Subclasses set the class variables and the layout/progress hooks."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}
    task_name: ClassVar[str] = ""
    instruction: str = ""

    def __init__(self, render_mode: str | None = None, step_limit: int | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        img = spaces.Box(0, 255, (IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(
            {
                "table": img,
                "wrist": img,
                "state": spaces.Box(0.0, 1.0, (4,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        #: steps after which the episode truncates
        self.step_limit: int = int(step_limit) if step_limit is not None else STEP_LIMITS[self.task_name]
        self.world = World()
        self.progress: dict[str, Any] = {}
        self.layout: Layout = {}
        #: steps taken in this episode
        self.t = 0
        #: increments at every reset (lets a stateful expert notice a new episode)
        self.episode_id = 0
        self._success = False
        self._partial = False
        self._obs: dict[str, np.ndarray] | None = None

    # ---------------------------------------------------------------- task hooks
    def sample_layout(self, rng: np.random.Generator) -> Layout:
        """Draw a random layout."""
        raise NotImplementedError

    def validate_layout(self, layout: Layout) -> Layout:
        """Check that ``layout`` lies in the sampler's support; return it normalized (on the grid).

        Raises ``ValueError`` naming the offending field otherwise.
        """
        raise NotImplementedError

    def _build(self, layout: Layout) -> None:
        raise NotImplementedError

    def _on_release(self, i: int) -> None:
        pass

    def _check(self) -> tuple[bool, bool]:
        """(success, partial success) of the current world."""
        raise NotImplementedError

    def _extra_info(self) -> dict[str, Any]:
        return {}

    # ---------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: a random layout from ``seed``, or ``options["layout"]``."""
        super().reset(seed=seed)
        layout = (options or {}).get("layout")
        if layout is None:
            layout = self.sample_layout(self.np_random)
        self.layout = self.validate_layout(copy.deepcopy(layout))
        self.world = World()
        self.world.grip = np.array(READY_POSE, dtype=np.float64)
        self.progress = {}
        self._build(self.layout)
        self.t = 0
        self.episode_id += 1
        self._success = False
        self._partial = False
        self._update_flags()
        obs = self._observe()
        return obs, self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply one action. Reward is 1.0 on the step that completes the task, else 0.0."""
        a = np.asarray(action, dtype=np.float32).reshape(4)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        events = self.world.step(a)
        if events["released"] is not None:
            self._on_release(int(events["released"]))
        self.t += 1
        was = self._success
        self._update_flags()
        terminated = self._success
        truncated = (not terminated) and self.t >= self.step_limit
        reward = 1.0 if (self._success and not was) else 0.0
        return self._observe(), reward, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """``rgb_array``: both views side by side, upscaled ×4."""
        if self.render_mode != "rgb_array":
            return None
        if self._obs is None:
            self._obs = self._observe()
        return frame(self._obs)

    # ---------------------------------------------------------------- snapshots
    def get_sim_state(self) -> SimState:
        """A deep copy of the complete simulator state (world, task progress, step counter)."""
        return SimState(
            world=self.world.copy(),
            progress=copy.deepcopy(self.progress),
            layout=copy.deepcopy(self.layout),
            t=self.t,
            success=self._success,
            partial=self._partial,
        )

    def set_sim_state(self, state: SimState) -> dict[str, np.ndarray]:
        """Restore a state taken with :meth:`get_sim_state`; returns its observation."""
        self.world = state.world.copy()
        self.progress = copy.deepcopy(state.progress)
        self.layout = copy.deepcopy(state.layout)
        self.t = state.t
        self._success = state.success
        self._partial = state.partial
        return self._observe()

    def scene_state(self) -> np.ndarray:
        """The privileged scene vector (:data:`SCENE_NAMES`): what the cameras should let a
        policy infer, recorded as ``observation.environment_state`` for vision pretraining.

        Objects in :meth:`_scene_order` (x, y, height of the bottom), then sites (x, y); slots
        a task does not use are 0. Never an input of the policy.
        """
        out = np.zeros(len(SCENE_NAMES), dtype=np.float32)
        for slot, i in enumerate(self._scene_order()[:SCENE_OBJECTS]):
            o = self.world.objects[i]
            out[3 * slot : 3 * slot + 3] = (o.xy[0], o.xy[1], self.world.base(i))
        base = 3 * SCENE_OBJECTS
        for slot, site in enumerate(self.world.sites[:SCENE_SITES]):
            out[base + 2 * slot : base + 2 * slot + 2] = site.xy
        return out

    def _scene_order(self) -> list[int]:
        """Object indices in scene-vector order; a task with look-alike objects orders them by
        a property the images show."""
        return list(range(len(self.world.objects)))

    # ---------------------------------------------------------------- helpers
    def _update_flags(self) -> None:
        success, partial = self._check()
        self._success = self._success or success
        self._partial = self._partial or partial or self._success

    def _observe(self) -> dict[str, np.ndarray]:
        self._obs = {
            "table": self.world.render_table(),
            "wrist": self.world.render_wrist(),
            "state": self.world.observe_state(),
        }
        return self._obs

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {
            "instruction": self.instruction,
            "task": self.task_name,
            "success": bool(self._success),
            "partial_success": bool(self._partial),
        }
        info.update(self._extra_info())
        return info

    def _gripper_clear(self) -> bool:
        return self.world.held is None and float(self.world.grip[2]) >= CLEAR_Z

    def _at_ready(self) -> bool:
        g = self.world.grip
        return (
            self.world.held is None
            and math.hypot(g[0] - READY_POSE[0], g[1] - READY_POSE[1]) <= READY_TOL_XY
            and abs(g[2] - READY_POSE[2]) <= READY_TOL_Z
        )


# ==================================================================== Pick-and-Place N times
class _PickPlaceEnv(TabletopEnv):
    """The cube starts on the pad of one side; move it to the other side's pad ``n_transfers``
    times (alternating), then return the gripper to the ready pose.

    History dependence: every pass leaves the scene as a previous pass left it. After an even
    number of transfers the cube is back on its starting spot, so e.g. the gripper hovering
    open over the cube there looks the same before the first pick (go down) and after the last
    place (go back to ready); only the number of transfers done tells them apart.
    """

    n_transfers: ClassVar[int] = 2
    LEFT_BOX: ClassVar[tuple[float, float, float, float]] = (0.15, 0.25, 0.42, 0.68)
    RIGHT_BOX: ClassVar[tuple[float, float, float, float]] = (0.75, 0.85, 0.42, 0.68)

    def sample_layout(self, rng: np.random.Generator) -> Layout:
        return {
            "left": _uniform(rng, self.LEFT_BOX),
            "right": _uniform(rng, self.RIGHT_BOX),
            "start": "left" if rng.random() < 0.5 else "right",
        }

    def validate_layout(self, layout: Layout) -> Layout:
        out = {"left": _point(layout["left"]), "right": _point(layout["right"]), "start": layout["start"]}
        if not _in_box(out["left"], self.LEFT_BOX):
            raise ValueError(f"layout.left {out['left']} outside {self.LEFT_BOX}")
        if not _in_box(out["right"], self.RIGHT_BOX):
            raise ValueError(f"layout.right {out['right']} outside {self.RIGHT_BOX}")
        if out["start"] not in ("left", "right"):
            raise ValueError(f"layout.start must be 'left' or 'right', got {out['start']!r}")
        return out

    def _build(self, layout: Layout) -> None:
        w = self.world
        w.sites = [Site("left", np.array(layout["left"])), Site("right", np.array(layout["right"]))]
        w.objects = [Obj("cube", "blue", np.array(layout[layout["start"]]))]
        self.progress = {"side": layout["start"], "pnp_count": 0}

    def _on_release(self, i: int) -> None:
        for side in ("left", "right"):
            if side != self.progress["side"] and self.world.in_site(0, side):
                self.progress["side"] = side
                self.progress["pnp_count"] += 1

    def _check(self) -> tuple[bool, bool]:
        n = self.progress["pnp_count"]
        return (n == self.n_transfers and self._at_ready(), n >= 1)

    def _extra_info(self) -> dict[str, Any]:
        return {"pnp_count": int(self.progress["pnp_count"])}


class PickPlaceTwiceEnv(_PickPlaceEnv):
    """Pick-and-Place Twice (partial success: PnP Once)."""

    task_name = "PickPlaceTwice"
    instruction = "pick up the cube and place it on the other side, twice, then return"
    n_transfers = 2


class PickPlaceThriceEnv(_PickPlaceEnv):
    """Pick-and-Place Three Times, the longer-horizon probe (partial success: PnP Once).

    ``info["pnp_count"]`` counts completed transfers (the paper's "executed PnPs").
    """

    task_name = "PickPlaceThrice"
    instruction = "pick up the cube and place it on the other side, three times, then return"
    n_transfers = 3


# ==================================================================== Cover-and-Stack
class CoverAndStackEnv(TabletopEnv):
    """A cube and two identical cups. Cover the cube with the cup nearest to it, then stack the
    other cup on the covering cup (success once released with the gripper lifted clear).

    History dependence: once covered the cube is invisible and the cups look alike, so which cup
    hides the cube — the one to stack on, not the one to pick up — is only known from the past.
    """

    task_name = "CoverAndStack"
    instruction = "cover the cube with the nearest cup, then stack the other cup on top"
    CUBE_BOX: ClassVar[tuple[float, float, float, float]] = (0.22, 0.78, 0.38, 0.84)
    CUP_BOX: ClassVar[tuple[float, float, float, float]] = (0.12, 0.88, 0.32, 0.90)
    MIN_DIST: ClassVar[float] = 0.24  # between any two objects
    MIN_MARGIN: ClassVar[float] = 0.06  # far-cup distance minus near-cup distance

    def sample_layout(self, rng: np.random.Generator) -> Layout:
        while True:
            layout = {"cube": _uniform(rng, self.CUBE_BOX), "cups": [_uniform(rng, self.CUP_BOX) for _ in range(2)]}
            try:
                return self.validate_layout(layout)
            except ValueError:
                continue

    def validate_layout(self, layout: Layout) -> Layout:
        cube = _point(layout["cube"])
        cups = [_point(c) for c in layout["cups"]]
        if len(cups) != 2:
            raise ValueError(f"layout.cups must hold 2 positions, got {len(cups)}")
        if not _in_box(cube, self.CUBE_BOX):
            raise ValueError(f"layout.cube {cube} outside {self.CUBE_BOX}")
        for k, c in enumerate(cups):
            if not _in_box(c, self.CUP_BOX):
                raise ValueError(f"layout.cups[{k}] {c} outside {self.CUP_BOX}")
        pts = [cube, *cups]
        for a in range(3):
            for b in range(a + 1, 3):
                if math.dist(pts[a], pts[b]) < self.MIN_DIST:
                    raise ValueError(f"layout objects {a} and {b} closer than {self.MIN_DIST}")
        d = [math.dist(cube, c) for c in cups]
        if abs(d[0] - d[1]) < self.MIN_MARGIN:
            raise ValueError(f"layout.cups: nearest cup ambiguous (distances {d[0]:.3f}, {d[1]:.3f})")
        return {"cube": cube, "cups": cups}

    def _build(self, layout: Layout) -> None:
        w = self.world
        w.sites = []
        w.objects = [Obj("cube", "blue", np.array(layout["cube"]))] + [
            Obj("cup", "red", np.array(c)) for c in layout["cups"]
        ]
        d = [math.dist(layout["cube"], c) for c in layout["cups"]]
        near = 1 + int(np.argmin(d))
        self.progress = {"nearest": near, "other": 3 - near}

    def _scene_order(self) -> list[int]:
        # the cups look alike: the one nearest the cube (the one to cover it) comes first
        return [0, self.progress["nearest"], self.progress["other"]]

    def covered(self) -> bool:
        """The nearest cup is down over the cube."""
        near = self.progress["nearest"]
        return self.world.held != near and self.world.objects[near].covers == 0

    def stacked(self) -> bool:
        """Covered, and the other cup is down on the covering cup."""
        w, other = self.world, self.progress["other"]
        return self.covered() and w.held != other and w.objects[other].support == self.progress["nearest"]

    def _check(self) -> tuple[bool, bool]:
        return (self.stacked() and self._gripper_clear(), self.covered())


# ==================================================================== Swap Cubes
class SwapCubesEnv(TabletopEnv):
    """A blue and a green cube on the left and right pads, an empty auxiliary pad. Swap the cubes
    through the auxiliary pad: blue to the auxiliary pad, green to blue's pad, blue to green's pad
    (success once released with the gripper lifted clear). Partial success (Stage Cube): a cube
    was placed on the auxiliary pad.

    History dependence: "blue on the auxiliary pad, green on one pad, the other pad empty" is both
    the scene right after staging blue (when green started on the other pad: move green next) and
    the scene after moving green (when blue started there: bring blue next); only the start tells.
    In fact an episode with the colors exchanged runs through this episode's scenes in reverse.
    """

    task_name = "SwapCubes"
    instruction = "swap the two cubes using the auxiliary site"
    LEFT_BOX: ClassVar[tuple[float, float, float, float]] = (0.14, 0.26, 0.36, 0.54)
    RIGHT_BOX: ClassVar[tuple[float, float, float, float]] = (0.74, 0.86, 0.36, 0.54)
    AUX_BOX: ClassVar[tuple[float, float, float, float]] = (0.40, 0.60, 0.74, 0.86)

    def sample_layout(self, rng: np.random.Generator) -> Layout:
        return {
            "left": _uniform(rng, self.LEFT_BOX),
            "right": _uniform(rng, self.RIGHT_BOX),
            "aux": _uniform(rng, self.AUX_BOX),
            "blue": "left" if rng.random() < 0.5 else "right",
        }

    def validate_layout(self, layout: Layout) -> Layout:
        out = {k: _point(layout[k]) for k in ("left", "right", "aux")}
        for k, box in (("left", self.LEFT_BOX), ("right", self.RIGHT_BOX), ("aux", self.AUX_BOX)):
            if not _in_box(out[k], box):
                raise ValueError(f"layout.{k} {out[k]} outside {box}")
        if layout["blue"] not in ("left", "right"):
            raise ValueError(f"layout.blue must be 'left' or 'right', got {layout['blue']!r}")
        out["blue"] = layout["blue"]
        return out

    def _build(self, layout: Layout) -> None:
        w = self.world
        w.sites = [
            Site("left", np.array(layout["left"])),
            Site("right", np.array(layout["right"])),
            Site("aux", np.array(layout["aux"]), aux=True),
        ]
        blue = layout["blue"]
        green = "right" if blue == "left" else "left"
        w.objects = [Obj("cube", "blue", np.array(layout[blue])), Obj("cube", "green", np.array(layout[green]))]
        self.progress = {"blue_start": blue, "green_start": green}

    def _check(self) -> tuple[bool, bool]:
        w = self.world
        staged = w.in_site(0, "aux") or w.in_site(1, "aux")
        swapped = w.in_site(0, self.progress["green_start"]) and w.in_site(1, self.progress["blue_start"])
        return (swapped and self._gripper_clear(), staged)


ENV_CLASSES: dict[str, type[TabletopEnv]] = {
    cls.task_name: cls for cls in (PickPlaceTwiceEnv, CoverAndStackEnv, SwapCubesEnv, PickPlaceThriceEnv)
}
