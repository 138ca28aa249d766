"""The tabletop world: a gripper, cubes, cups and marked sites, its dynamics and its two cameras.

Units and frames. The table is the unit square seen from above: ``x`` grows to the right
(image columns), ``y`` grows towards the viewer (image rows). ``z`` is the height of the finger
tips above the table, in ``[0, 1]``. The gripper opening is in ``[0, 1]`` (1 = fully open).

Dynamics (one call of :meth:`World.step` per env step):

* The gripper moves by ``action[:3] * (MAX_XY_SPEED, MAX_XY_SPEED, MAX_Z_SPEED)``, clipped to the
  workspace, and its position is then snapped to a grid of ``GRID`` (1/1024) units — the
  controller's resolution. Snapping makes poses exactly repeatable: a trajectory that comes back
  to a pose lands on the same floats, so revisited states render to the same bytes.
* ``action[3] > 0`` closes the fingers by ``GRIP_RATE`` per step, otherwise they open by as much.
* Closing while an object's center is within ``GRASP_TOL`` of the fingers, the fingers are in
  the object's grasp band (heights above its base) and nothing rests on or covers it, grasps it
  at the moment the opening passes the object's width: the opening then stays at that width and
  the object is centered between the fingers and follows them.
* Opening past the width (+ a margin) releases the object. It drops straight down at the
  fingers' position: a cup over a free cup (within ``STACK_TOL``) is stacked on it; a cup over a
  cube (within ``COVER_TOL``, small enough that the cup hides every pixel of the cube) covers
  it; a cube over a cube or a cup rests on it; anything else lands on the table.

Nothing here knows about tasks; :mod:`hamlet_sim.envs` adds layouts, progress and success.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .raster import Canvas, Color, shade

GRID = 1.0 / 1024.0
MAX_XY_SPEED = 0.04  # table units per step at |action| = 1
MAX_Z_SPEED = 0.06  # height units per step at |action| = 1
GRIP_RATE = 0.25  # opening change per step
RELEASE_MARGIN = 0.05  # opening beyond an object's width that lets it go
GRASP_TOL = 0.025  # max xy distance fingers ↔ object center for a grasp
STACK_TOL = 0.04  # max xy distance for a cup to stack on a cup
# max xy distance for a cup to cover a cube; COVER_TOL + CUBE_HALF·√2 < CUP_RADIUS, so a covering
# cup hides every pixel of the cube
COVER_TOL = 0.03
Z_MAX = 1.0

READY_POSE = (0.5, 0.12, 0.6)  # x, y, z of the ready pose (gripper open)

CUBE_HALF = 0.04
CUBE_HEIGHT = 0.08
CUP_RADIUS = 0.09
CUP_HEIGHT = 0.14
CUP_NEST = 0.04  # a cup stacked on a cup sits this much higher (cups nest)
SITE_HALF = 0.085

#: per kind: grip width (opening units), grasp band (heights above the base that can grasp).
GRIP_WIDTH = {"cube": 0.45, "cup": 0.8}
GRASP_BAND = {"cube": 0.06, "cup": 0.12}
#: finger height above an object's base when the expert grasps it / places it.
GRASP_Z = {"cube": 0.02, "cup": 0.06}

COLORS: dict[str, Color] = {
    "blue": (40, 80, 225),
    "green": (35, 165, 60),
    "red": (205, 55, 45),
}
FLOOR: Color = (60, 62, 70)
TABLE: Color = (206, 190, 160)
SITE_BORDER: Color = (115, 115, 112)
SITE_FILL: Color = (178, 178, 172)
AUX_BORDER: Color = (175, 140, 25)
AUX_FILL: Color = (238, 212, 105)
READY_MARK: Color = (125, 100, 80)
FINGER: Color = (30, 30, 34)

IMAGE_SIZE = 64


def snap(v: ArrayLike) -> np.ndarray:
    """Round to the controller grid."""
    return np.round(np.asarray(v, dtype=np.float64) / GRID) * GRID


def depth_scale(height: float) -> float:
    """Apparent size factor of something at ``height`` seen from above (closer = bigger)."""
    return 1.0 + 1.2 * max(0.0, height)


@dataclass
class Obj:
    """A movable object. ``support``: index of the object it rests on (None = table);
    ``covers``: for a cup, index of the cube it covers."""

    kind: str
    color: str
    xy: np.ndarray
    support: int | None = None
    covers: int | None = None


@dataclass
class Site:
    """A marked square pad on the table."""

    name: str
    xy: np.ndarray
    aux: bool = False


@dataclass
class World:
    """Complete simulator state (copy with :meth:`copy` to snapshot)."""

    grip: np.ndarray = field(default_factory=lambda: np.array(READY_POSE, dtype=np.float64))
    opening: float = 1.0
    held: int | None = None
    objects: list[Obj] = field(default_factory=list)
    sites: list[Site] = field(default_factory=list)
    _bg_key: Any = field(default=None, repr=False, compare=False)
    _bg: Any = field(default=None, repr=False, compare=False)

    def copy(self) -> "World":
        """A deep copy."""
        return copy.deepcopy(self)

    # ------------------------------------------------------------------ geometry
    def base(self, i: int) -> float:
        """Height of object ``i``'s bottom (a held object: just below the fingers)."""
        if i == self.held:
            return max(0.0, float(self.grip[2]) - GRASP_Z[self.objects[i].kind])
        o = self.objects[i]
        if o.support is None:
            return 0.0
        s = self.objects[o.support]
        step = CUP_NEST if (o.kind == "cup" and s.kind == "cup") else (CUBE_HEIGHT if s.kind == "cube" else CUP_HEIGHT)
        return self.base(o.support) + step

    def is_free(self, i: int) -> bool:
        """Nothing rests on object ``i``, no cup covers it, and it is not held."""
        if i == self.held:
            return False
        for j, o in enumerate(self.objects):
            if j != i and (o.support == i or o.covers == i) and j != self.held:
                return False
        return True

    def covered(self, i: int) -> bool:
        """Whether a cup covers object ``i``."""
        return any(o.covers == i for j, o in enumerate(self.objects) if j != self.held)

    def site(self, name: str) -> Site:
        """The site called ``name``."""
        for s in self.sites:
            if s.name == name:
                return s
        raise KeyError(name)

    def in_site(self, i: int, name: str) -> bool:
        """Object ``i`` rests on the table with its center on site ``name``."""
        o = self.objects[i]
        if i == self.held or o.support is not None:
            return False
        d = np.abs(o.xy - self.site(name).xy)
        return bool(d[0] <= SITE_HALF and d[1] <= SITE_HALF)

    # ------------------------------------------------------------------ dynamics
    def step(self, action: np.ndarray) -> dict[str, int | None]:
        """Advance one step; returns ``{"grasped": i | None, "released": i | None}``."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        delta = a[:3] * np.array([MAX_XY_SPEED, MAX_XY_SPEED, MAX_Z_SPEED])
        pos = np.clip(self.grip + delta, [0.0, 0.0, 0.0], [1.0, 1.0, Z_MAX])
        self.grip = snap(pos)
        events: dict[str, int | None] = {"grasped": None, "released": None}
        old = self.opening
        if a[3] > 0:
            new = max(0.0, old - GRIP_RATE)
        else:
            new = min(1.0, old + GRIP_RATE)
        if self.held is not None:
            o = self.objects[self.held]
            w = GRIP_WIDTH[o.kind]
            new = max(new, w)
            o.xy = self.grip[:2].copy()
            if new > w + RELEASE_MARGIN:
                events["released"] = self.held
                self._drop(self.held)
        elif new < old:
            i = self._grasp_candidate(old, new)
            if i is not None:
                self._attach(i)
                new = GRIP_WIDTH[self.objects[i].kind]
                events["grasped"] = i
        self.opening = float(new)
        return events

    def _grasp_candidate(self, old: float, new: float) -> int | None:
        best: tuple[float, float, int] | None = None
        z = float(self.grip[2])
        for i, o in enumerate(self.objects):
            w = GRIP_WIDTH[o.kind]
            if not old >= w >= new:
                continue
            if not self.is_free(i):
                continue
            d = float(np.hypot(*(o.xy - self.grip[:2])))
            b = self.base(i)
            if d <= GRASP_TOL and b <= z <= b + GRASP_BAND[o.kind]:
                key = (-b, d, i)
                if best is None or key < best:
                    best = key
        return None if best is None else best[2]

    def _attach(self, i: int) -> None:
        o = self.objects[i]
        o.support = None
        o.covers = None
        o.xy = self.grip[:2].copy()
        self.held = i

    def _drop(self, i: int) -> None:
        o = self.objects[i]
        self.held = None
        o.xy = self.grip[:2].copy()
        o.support = None
        o.covers = None
        under = [j for j in range(len(self.objects)) if j != i and self.is_free(j)]
        under.sort(key=lambda j: -self.base(j))
        for j in under:
            u = self.objects[j]
            d = float(np.hypot(*(u.xy - o.xy)))
            if o.kind == "cup":
                if u.kind == "cup" and d <= STACK_TOL:
                    o.support = j
                    return
                if u.kind == "cube" and d <= COVER_TOL:
                    o.support = u.support
                    o.covers = j
                    return
            else:
                if (u.kind == "cube" and d <= 1.3 * CUBE_HALF) or (u.kind == "cup" and d <= CUP_RADIUS):
                    o.support = j
                    return

    # ------------------------------------------------------------------ rendering
    def observe_state(self) -> np.ndarray:
        """Proprioceptive state ``[x, y, z, gripper]`` (float32)."""
        return np.array([self.grip[0], self.grip[1], self.grip[2], self.opening], dtype=np.float32)

    def _draw_background(self, cv: Canvas) -> None:
        cv.fill(FLOOR)
        cv.rect(0.5, 0.5, 0.5, 0.5, TABLE)
        for s in self.sites:
            border, fill = (AUX_BORDER, AUX_FILL) if s.aux else (SITE_BORDER, SITE_FILL)
            cv.rect(s.xy[0], s.xy[1], SITE_HALF, SITE_HALF, border)
            cv.rect(s.xy[0], s.xy[1], SITE_HALF - 0.024, SITE_HALF - 0.024, fill)
        cv.ring(READY_POSE[0], READY_POSE[1], 0.03, 0.018, READY_MARK)

    def _draw_scene(self, cv: Canvas, background: bool = True) -> None:
        if background:
            self._draw_background(cv)
        order = sorted(
            (i for i in range(len(self.objects)) if i != self.held),
            key=lambda i: (self.base(i), 0 if self.objects[i].kind == "cube" else 1, i),
        )
        if self.held is not None:
            order.append(self.held)
        for i in order:
            self._draw_object(cv, i)

    def _draw_object(self, cv: Canvas, i: int) -> None:
        o = self.objects[i]
        h = self.base(i)
        k = depth_scale(h)
        light = 1.0 + 0.5 * h
        c = COLORS[o.color]
        x, y = float(o.xy[0]), float(o.xy[1])
        if o.kind == "cube":
            cv.rect(x, y, CUBE_HALF * k, CUBE_HALF * k, shade(c, 0.6 * light))
            cv.rect(x, y, CUBE_HALF * k * 0.7, CUBE_HALF * k * 0.7, shade(c, light))
        else:
            cv.disk(x, y, CUP_RADIUS * k, shade(c, 0.6 * light))
            cv.disk(x, y, CUP_RADIUS * k * 0.8, shade(c, light))
            if o.support is not None and i != self.held:
                # a stacked cup shows a pale rim inside, so a stack reads as a stack at 64 px
                cv.ring(x, y, CUP_RADIUS * k * 0.7, CUP_RADIUS * k * 0.5, shade(c, 1.45 * light))
            cv.disk(x, y, CUP_RADIUS * k * 0.35, shade(c, 0.75 * light))

    def render_table(self, size: int = IMAGE_SIZE) -> np.ndarray:
        """The fixed top-down camera: the whole table."""
        cv = Canvas(size, (0.5, 0.5), 0.5)
        # the table camera's background (table, pads, ready mark) never changes within an episode
        key = (size, tuple((s.name, float(s.xy[0]), float(s.xy[1]), s.aux) for s in self.sites))
        if self._bg_key != key:
            self._draw_background(cv)
            self._bg_key, self._bg = key, cv.buf.copy()
        else:
            cv.buf[...] = self._bg
        self._draw_scene(cv, background=False)
        gx, gy, gz = (float(v) for v in self.grip)
        k = depth_scale(gz)
        col = shade(FINGER, 1.0 + 1.5 * gz)
        gap = 0.014 + 0.03 * self.opening
        fw, fl = 0.011 * k, 0.034 * k
        cv.rect(gx - (gap + fw) * k, gy, fw, fl, col)
        cv.rect(gx + (gap + fw) * k, gy, fw, fl, col)
        cv.rect(gx, gy - fl, (gap + 2 * fw) * k, 0.006 * k, col)
        return cv.img

    def wrist_half_width(self) -> float:
        """Half width (table units) of the wrist camera's window: it widens as the gripper rises."""
        return 0.07 + 0.3 * float(self.grip[2])

    def render_wrist(self, size: int = IMAGE_SIZE) -> np.ndarray:
        """The wrist camera: looks straight down from the gripper; the fingers are fixed in frame."""
        gx, gy = float(self.grip[0]), float(self.grip[1])
        cv = Canvas(size, (gx, gy), self.wrist_half_width())
        self._draw_scene(cv)
        c = size // 2
        gap = int(round(size * (0.06 + 0.25 * self.opening)))
        fw = max(2, size // 16)
        fl = size // 5
        cv.rect_px(c - fl, c + fl, c - gap - fw, c - gap, FINGER)
        cv.rect_px(c - fl, c + fl, c + gap, c + gap + fw, FINGER)
        return cv.img
