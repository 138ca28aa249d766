"""Record scripted-expert demonstrations as a LeRobot v2.1 dataset.

    python -m hamlet_sim.record --task PickPlaceTwice --episodes 50 --seed 0 --out data/pnp2

Layout written (one parquet file per episode, images embedded as PNG):

* ``meta/info.json`` — ``codebase_version`` "v2.1", fps, features (dtype / shape / names),
  totals, ``chunks_size``, ``data_path`` template, ``splits``;
* ``meta/episodes.jsonl`` — ``{"episode_index", "tasks", "length"}`` per episode;
* ``meta/tasks.jsonl`` — ``{"task_index", "task"}`` (one task: the instruction);
* ``meta/episodes_stats.jsonl`` — per episode and feature ``min/max/mean/std/count``; images
  per channel in 0..1, shaped ``[3, 1, 1]`` as LeRobot computes them;
* ``meta/stats.json`` — the same statistics over the whole dataset (read by GR00T's loader and
  by LeRobot v2.0 readers; v2.1 readers aggregate ``episodes_stats.jsonl`` themselves);
* ``data/chunk-000/episode_000000.parquet`` — columns ``observation.images.table``,
  ``observation.images.wrist`` (struct ``{bytes: PNG, path}``), ``observation.state``,
  ``observation.environment_state`` (the simulator's privileged scene vector, ``SCENE_NAMES``:
  object positions and pad centres, for vision pretraining; never a policy input) and
  ``action`` (list<float32>), ``timestamp`` (float32), ``frame_index``, ``episode_index``,
  ``index``, ``task_index`` (int64).

Episode ``i`` is reset with seed ``seed + i`` and its expert seeded with ``seed + i``. A frame is
the observation *before* an action and that action; the terminal observation is not stored.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image
from tqdm import tqdm

from . import ACTION_NAMES, FPS, INSTRUCTIONS, SCENE_NAMES, STATE_NAMES, TASKS, make, make_expert, task_name
from .expert import (MAX_COVER_JITTER, MAX_PLACE_JITTER, MAX_STANDOFF, MAX_STANDOFF_WAIT, MAX_WAYPOINT_OFFSET, STANDOFF_WAIT,
                     STANDOFF_WAIT_SPREAD, WAYPOINT_OFFSET, move_action)
from .reactive import ReactiveExpert
from .world import GRASP_TOL, IMAGE_SIZE, snap

CAMERAS = ("table", "wrist")
CODEBASE_VERSION = "v2.1"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
#: the share of the expert's moving steps that ``--action-noise`` perturbs
NOISE_FRACTION = 0.5
#: how far from the object ``--miss-rate`` closes the fingers (table units; a grasp needs
#: < GRASP_TOL, and a policy's misses measured 0.03–0.06)
MISS_RADIUS = (GRASP_TOL + 0.01, 0.065)
#: ``--miss-open``: the staged miss stops up to this much below the grasp pose (not below the
#: table), fingers open; served policies sat open 0.03-0.07 beside the cup to take at z 0-0.09
#: (session 52's grasp_path.py)
MISS_OPEN_DROP = 0.06
#: ``--place-miss-rate``: the carried object leaves its approach this far (x/y) from the place
#: pose (a served policy started its descent a median 0.077 away from the cube it covers, session
#: 18's cover_place.py, and released Swap Cubes' first cube a median 2.2 cm short of the pad's
#: centre along the carry, session 20's swap_staging.py) …
PLACE_MISS_TRIGGER = (0.05, 0.12)
#: … for a point this much short of it along the approach (at most the trigger distance) …
PLACE_MISS_SHORT = (0.02, 0.08)
#: … this far to either side of the approach …
PLACE_MISS_SIDE = 0.03
#: … and at this gripper height (the policy let go at 0.08-0.11; the place pose is 0.06 or 0.10)
PLACE_MISS_Z = (0.08, 0.2)
#: the feedback expert's radius for the recovery, as the DAgger rounds label it
PLACE_MISS_CORRECT_RADIUS = 0.12

_IMAGE_FEATURE = {"dtype": "image", "shape": [IMAGE_SIZE, IMAGE_SIZE, 3], "names": ["height", "width", "channel"]}
_SCALAR = {"shape": [1], "names": None}


def features() -> dict[str, dict[str, Any]]:
    """The ``features`` block of ``meta/info.json``."""
    feats: dict[str, dict[str, Any]] = {f"observation.images.{c}": dict(_IMAGE_FEATURE) for c in CAMERAS}
    feats["observation.state"] = {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": list(STATE_NAMES)}
    feats["observation.environment_state"] = {
        "dtype": "float32",
        "shape": [len(SCENE_NAMES)],
        "names": list(SCENE_NAMES),
    }
    feats["action"] = {"dtype": "float32", "shape": [len(ACTION_NAMES)], "names": list(ACTION_NAMES)}
    feats["timestamp"] = {"dtype": "float32", **_SCALAR}
    for k in ("frame_index", "episode_index", "index", "task_index"):
        feats[k] = {"dtype": "int64", **_SCALAR}
    return feats


def _schema() -> pa.Schema:
    image = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    fields = [pa.field(f"observation.images.{c}", image) for c in CAMERAS]
    fields += [
        pa.field("observation.state", pa.list_(pa.float32())),
        pa.field("observation.environment_state", pa.list_(pa.float32())),
        pa.field("action", pa.list_(pa.float32())),
        pa.field("timestamp", pa.float32()),
        pa.field("frame_index", pa.int64()),
        pa.field("episode_index", pa.int64()),
        pa.field("index", pa.int64()),
        pa.field("task_index", pa.int64()),
    ]
    # what Hugging Face `datasets` (and so LeRobot) reads back as the column types
    hf: dict[str, Any] = {f"observation.images.{c}": {"_type": "Image"} for c in CAMERAS}
    vectors = (
        ("observation.state", len(STATE_NAMES)),
        ("observation.environment_state", len(SCENE_NAMES)),
        ("action", len(ACTION_NAMES)),
    )
    for k, n in vectors:
        hf[k] = {"feature": {"dtype": "float32", "_type": "Value"}, "length": n, "_type": "Sequence"}
    hf["timestamp"] = {"dtype": "float32", "_type": "Value"}
    for k in ("frame_index", "episode_index", "index", "task_index"):
        hf[k] = {"dtype": "int64", "_type": "Value"}
    return pa.schema(fields, metadata={"huggingface": json.dumps({"info": {"features": hf}})})


def _png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


def _stats(x: np.ndarray, image: bool = False) -> dict[str, list[Any]]:
    """LeRobot-style stats: per dimension over frames; images per channel, in 0..1, as [C, 1, 1]."""
    if image:
        v = x.astype(np.float64) / 255.0  # (N, H, W, C)
        axes: tuple[int, ...] = (0, 1, 2)

        def shape(a: np.ndarray) -> list[Any]:
            return a.reshape(-1, 1, 1).tolist()

    else:
        v = x.astype(np.float64).reshape(len(x), -1)
        axes = (0,)

        def shape(a: np.ndarray) -> list[Any]:
            return a.reshape(-1).tolist()

    return {
        "min": shape(v.min(axis=axes)),
        "max": shape(v.max(axis=axes)),
        "mean": shape(v.mean(axis=axes)),
        "std": shape(v.std(axis=axes)),
        "count": [int(len(x))],
    }


def _merge_stats(parts: list[dict[str, list[Any]]]) -> dict[str, list[Any]]:
    """Dataset-level stats from per-episode stats (count-weighted mean and pooled variance)."""
    n = np.array([p["count"][0] for p in parts], dtype=np.float64)
    means = np.stack([np.asarray(p["mean"], dtype=np.float64) for p in parts])
    stds = np.stack([np.asarray(p["std"], dtype=np.float64) for p in parts])
    w = (n / n.sum()).reshape((-1,) + (1,) * (means.ndim - 1))
    mean = (w * means).sum(axis=0)
    var = (w * (stds**2 + (means - mean) ** 2)).sum(axis=0)
    return {
        "min": np.min(np.stack([np.asarray(p["min"]) for p in parts]), axis=0).tolist(),
        "max": np.max(np.stack([np.asarray(p["max"]) for p in parts]), axis=0).tolist(),
        "mean": mean.tolist(),
        "std": np.sqrt(var).tolist(),
        "count": [int(n.sum())],
    }


def rollout_expert(
    env: Any,
    seed: int,
    action_noise: float = 0.0,
    miss_rate: float = 0.0,
    place_jitter: float = 0.0,
    place_miss_rate: float = 0.0,
    waypoint_offset: float = WAYPOINT_OFFSET,
    settle: int = 0,
    cover_jitter: float = 0.0,
    miss_open: bool = False,
    standoff: float = 0.0,
    standoff_wait: int = STANDOFF_WAIT,
) -> tuple[list[dict[str, np.ndarray]], list[np.ndarray], dict[str, Any], list[np.ndarray]]:
    """One expert episode: observations before each action, the actions, the last info, and
    the privileged scene vector before each action (``TabletopEnv.scene_state``).

    ``action_noise`` > 0 (DART-style): the env executes the expert's x/y/z command plus
    N(0, σ²) noise (clipped to the action box) on a random :data:`NOISE_FRACTION` of the steps
    that move, while the *recorded* action stays the expert's own. The expert's moves are
    feedback on the gripper's position, so it corrects the perturbation on the next steps and
    the demonstration shows corrections a perfect rollout never contains. The noise stream is
    seeded by ``seed``.

    ``miss_rate`` > 0: that share of the grasps is deliberately missed, to demonstrate recovery.
    At the start of the descent to a grasp the env executes, instead of the expert's moves, a
    descent to a point :data:`MISS_RADIUS` away from the object and a close on nothing; then the
    expert takes over again from where the fingers are. The recorded actions stay the expert's
    own throughout: towards the object while the detour heads elsewhere, and, once the fingers
    have closed on nothing, open and go to the object (the state a policy that missed is in).
    With ``miss_open`` the miss does not close: the detour ends open beside the object, at a
    height drawn between the grasp pose and :data:`MISS_OPEN_DROP` below it (not below the
    table), and the expert moves onto the grasp pose from there and closes (the state a policy
    that descended beside the object is in).

    ``place_jitter`` > 0: the expert puts cubes down off the pads' centers (see
    :class:`hamlet_sim.expert.ScriptedExpert`), so later grasps are not at a pad's center.

    ``place_miss_rate`` > 0: that share of the places (a cube on a pad, a cup over the cube or
    on the other cup) starts its descent short, the way a served policy does (it lets the cup
    go about 5 cm short along the carry, and a cube about 2 cm short). On the approach to the hover
    pose above the place, once the carried object is
    :data:`PLACE_MISS_TRIGGER` from it, the env executes a move down to a point short of it
    (:data:`PLACE_MISS_SHORT` along the approach, :data:`PLACE_MISS_SIDE` across,
    :data:`PLACE_MISS_Z` high) with the fingers closed; from there the feedback expert
    (:class:`hamlet_sim.reactive.ReactiveExpert`, ``correct_radius`` 0.12 as in the DAgger
    rounds) finishes the place, and the scripted expert goes on after the release. From the
    start of the detour to the release the recorded actions are the feedback expert's: towards
    the place pose with the object held, never an open short of it.

    ``waypoint_offset``: the expert's largest lateral detour on a transit (see
    :class:`hamlet_sim.expert.ScriptedExpert`); 0: straight transits.

    ``cover_jitter`` > 0 (Cover-and-Stack): the covering cup goes down off the cube's centre, by
    up to that much per axis (still covering), and the other cup is stacked on it there (see
    :class:`hamlet_sim.expert.ScriptedExpert`).

    ``standoff`` > 0 (Cover-and-Stack): each cup's carry stops that far short of its place, with
    the place still in view, and waits there ``standoff_wait`` to 2 more steps before the last
    move (see :class:`hamlet_sim.expert.ScriptedExpert`).

    ``settle`` > 0: after a success the expert goes on for that many more steps, recorded like
    the others: it finishes its last move (Pick-and-Place: onto the exact ready pose, which the
    task counts as reached 0.03 away, about one full-speed step short) and then holds still.
    Without it an episode ends on the success step, whose action still moves at full speed, so
    no frame shows the gripper at the pose it was going to (session 40).
    """
    obs, info = env.reset(seed=seed)
    expert = make_expert(env, seed=seed, place_jitter=place_jitter, waypoint_offset=waypoint_offset,
                         cover_jitter=cover_jitter, standoff=standoff, standoff_wait=standoff_wait)
    noise_rng = np.random.default_rng([int(seed), 0xDA27])
    miss_rng = np.random.default_rng([int(seed), 0x3155])
    observations, actions, scenes = [], [], []
    decided: set[int] = set()  # plan steps whose miss-or-not has been drawn
    miss_target: np.ndarray | None = None
    miss_speed = (1.0, 1.0)
    place_rng = np.random.default_rng([int(seed), 0x91AC])
    place_decided: set[int] = set()  # plan steps (place approaches) whose miss-or-not has been drawn
    place_miss: dict[str, Any] | None = None  # the drawn place miss, until its detour starts
    detour: np.ndarray | None = None  # the place miss's low point short of the place, while going there
    feedback: ReactiveExpert | None = None  # labels (and then drives) from the detour to the release
    done = False
    while not done:
        w = env.unwrapped.world
        if place_miss_rate > 0 and feedback is None:
            pose = expert.place_approach() if w.held is not None else None
            if pose is None:
                place_miss = None
            elif expert.phase not in place_decided:
                place_decided.add(expert.phase)
                place_miss = _draw_place_miss(pose, place_rng) if place_rng.random() < place_miss_rate else None
            if place_miss is not None and math.hypot(*(w.grip[:2] - place_miss["pose"][:2])) <= place_miss["trigger"]:
                detour = _place_detour(w.grip, place_miss)
                feedback = ReactiveExpert(env, seed=seed, correct_radius=PLACE_MISS_CORRECT_RADIUS)
                place_miss = None
        held_before = w.held
        a = expert(obs) if feedback is None else feedback(obs)
        observations.append(obs)
        scenes.append(env.unwrapped.scene_state())
        actions.append(a)
        executed = a
        if detour is not None:
            step = move_action(w.grip, detour, *expert.move_speed(), 1.0)  # the object stays held
            if step is not None:
                executed = step
            else:
                detour = None  # there: the feedback expert drives from here
        descent = expert.grasp_descent() if miss_rate > 0 and feedback is None else None
        if descent is not None and expert.phase not in decided:
            decided.add(expert.phase)
            if miss_rng.random() < miss_rate:
                pose, sxy, sz = descent
                angle = miss_rng.uniform(0.0, 2.0 * np.pi)
                radius = miss_rng.uniform(*MISS_RADIUS)
                drop = miss_rng.uniform(0.0, MISS_OPEN_DROP) if miss_open else 0.0
                miss_target = snap(pose + np.array([radius * np.cos(angle), radius * np.sin(angle), -drop]))
                miss_target[:2] = np.clip(miss_target[:2], 0.0, 1.0)
                miss_target[2] = max(miss_target[2], 0.0)
                miss_speed = (sxy, sz)
        if miss_target is not None:
            w = env.unwrapped.world
            step = move_action(w.grip, miss_target, *miss_speed, -1.0)
            if step is not None:
                executed = step
            elif miss_open:
                miss_target = None  # open beside the object: the expert goes on from here
            elif w.opening > 0.0 and w.held is None:
                executed = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)  # close on nothing
            else:
                miss_target = None  # closed (on nothing, or on something by bad luck): the expert goes on
        # Only the expert's moves are perturbed (a grasp or release commands no motion, and
        # shaking the fingers while they close would make the expert miss), and only half of
        # them: a move ends when the gripper lands exactly on its target, which a perturbed step
        # never does. A detour is not perturbed.
        # Nor is a place miss and its recovery.
        if (feedback is None and miss_target is None and action_noise > 0 and np.any(a[:3] != 0.0)
                and noise_rng.random() < NOISE_FRACTION):
            executed = a.copy()
            executed[:3] = np.clip(a[:3] + noise_rng.normal(0.0, action_noise, 3), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(executed)
        done = terminated or truncated
        if feedback is not None and held_before is not None and w.held is None:
            feedback = None  # released: the scripted expert opens fully, waits and retreats
            expert.skip_to_release()
    if info.get("success"):
        for _ in range(settle):
            a = expert(obs)
            observations.append(obs)
            scenes.append(env.unwrapped.scene_state())
            actions.append(a)
            obs, _, _, _, info = env.step(a)
    return observations, actions, info, scenes


def _draw_place_miss(pose: np.ndarray, rng: np.random.Generator) -> dict[str, Any]:
    """Where and how a place miss towards ``pose`` leaves the approach."""
    trigger = float(rng.uniform(*PLACE_MISS_TRIGGER))
    return {
        "pose": pose,
        "trigger": trigger,
        "short": float(rng.uniform(PLACE_MISS_SHORT[0], min(PLACE_MISS_SHORT[1], trigger))),
        "side": float(rng.uniform(-PLACE_MISS_SIDE, PLACE_MISS_SIDE)),
        "z": float(rng.uniform(*PLACE_MISS_Z)),
    }


def _place_detour(grip: np.ndarray, miss: dict[str, Any]) -> np.ndarray:
    """The low point short of the place pose, along the gripper's approach to it."""
    pose = miss["pose"]
    d = pose[:2] - grip[:2]
    along = d / max(float(np.hypot(*d)), 1e-9)
    across = np.array([-along[1], along[0]])
    xy = np.clip(pose[:2] - miss["short"] * along + miss["side"] * across, 0.0, 1.0)
    return snap([xy[0], xy[1], miss["z"]])


def record(
    task: str,
    episodes: int,
    seed: int,
    out: str | Path,
    *,
    overwrite: bool = False,
    progress: bool = True,
    first_frames: int | None = None,
    action_noise: float = 0.0,
    miss_rate: float = 0.0,
    place_jitter: float = 0.0,
    place_miss_rate: float = 0.0,
    waypoint_offset: float = WAYPOINT_OFFSET,
    settle: int = 0,
    cover_jitter: float = 0.0,
    miss_open: bool = False,
    standoff: float = 0.0,
    standoff_wait: int = STANDOFF_WAIT,
) -> dict[str, Any]:
    """Record ``episodes`` expert demonstrations of ``task`` into ``out``; returns ``info.json``.

    An episode the expert fails (none did on the seeds tested) is skipped and the next seed
    tried, so the dataset holds only successful demonstrations.

    ``first_frames``: keep only each demonstration's first N frames (the approach from the ready
    pose to the first object, where the state is the same in every episode and only the images
    tell where to go); used to oversample that phase in training.

    ``action_noise``, ``miss_rate``, ``place_jitter``, ``place_miss_rate``,
    ``waypoint_offset``, ``settle``, ``cover_jitter``, ``miss_open``, ``standoff`` and
    ``standoff_wait``: see :func:`rollout_expert`.
    """
    if first_frames is not None and first_frames < 1:
        raise ValueError(f"first_frames must be at least 1, got {first_frames}")
    if not 0.0 <= action_noise <= 1.0:
        raise ValueError(f"action_noise must be in [0, 1], got {action_noise}")
    if not 0.0 <= miss_rate <= 1.0:
        raise ValueError(f"miss_rate must be in [0, 1], got {miss_rate}")
    if not 0.0 <= place_miss_rate <= 1.0:
        raise ValueError(f"place_miss_rate must be in [0, 1], got {place_miss_rate}")
    if not 0.0 <= place_jitter <= MAX_PLACE_JITTER:
        raise ValueError(f"place_jitter must be in [0, {MAX_PLACE_JITTER}] (a cube must rest on its pad), got {place_jitter}")
    if not 0.0 <= waypoint_offset <= MAX_WAYPOINT_OFFSET:
        raise ValueError(f"waypoint_offset must be in [0, {MAX_WAYPOINT_OFFSET}] (table units), got {waypoint_offset}")
    if settle < 0:
        raise ValueError(f"settle must be at least 0 (steps after the success), got {settle}")
    _check_cover_jitter(task, cover_jitter, place_miss_rate)
    _check_standoff(task, standoff, standoff_wait)
    if miss_open and miss_rate == 0:
        raise ValueError("miss_open shapes the staged grasp misses; it needs miss_rate > 0")
    writer = DatasetWriter(out, task, overwrite=overwrite)
    env = make(writer.task)
    attempt = seed
    bar = tqdm(total=episodes, desc=f"record {writer.task}", unit="ep", disable=not progress)
    while writer.episodes < episodes:
        failed = attempt - seed - writer.episodes
        if failed >= max(10, episodes):
            # never loop forever on settings under which the expert cannot succeed
            raise ValueError(
                f"the expert failed on {failed} of {attempt - seed} seeds from {seed}; giving up"
                + (f" (is --action-noise {action_noise} too large?)" if action_noise > 0 else "")
            )
        observations, actions, info, scenes = rollout_expert(
            env, attempt, action_noise, miss_rate, place_jitter, place_miss_rate, waypoint_offset, settle=settle,
            cover_jitter=cover_jitter, miss_open=miss_open, standoff=standoff, standoff_wait=standoff_wait,
        )
        attempt += 1
        if not info["success"]:
            tqdm.write(f"warning: expert failed on seed {attempt - 1}; skipped")
            continue
        if first_frames is not None:
            observations, actions = observations[:first_frames], actions[:first_frames]
            scenes = scenes[:first_frames]
        writer.add(observations, actions, scenes)
        bar.update(1)
        bar.set_postfix(frames=writer.frames)
    bar.close()
    env.close()
    return writer.close()


def _check_cover_jitter(task: str, cover_jitter: float, place_miss_rate: float) -> None:
    """Refuse a cover jitter the expert cannot demonstrate, naming why."""
    if not 0.0 <= cover_jitter <= MAX_COVER_JITTER:
        raise ValueError(f"cover_jitter must be in [0, {MAX_COVER_JITTER}] (the cup must still cover the cube), got {cover_jitter}")
    if cover_jitter == 0.0:
        return
    if task_name(task) != "CoverAndStack":
        raise ValueError(f"cover_jitter applies only to CoverAndStack, not {task!r}")
    if place_miss_rate > 0:
        # the feedback expert that finishes a missed place centres the cover on the cube, and the
        # planned stack would then aim at the jittered point, off the cup it should stack on
        raise ValueError("cover_jitter cannot be combined with place_miss_rate > 0: a recovered cover is "
                         "centred on the cube, and the stack would not be on the covering cup")


def _check_standoff(task: str, standoff: float, standoff_wait: int) -> None:
    """Refuse a stand-off the expert cannot demonstrate, naming why."""
    if not 0 <= standoff_wait <= MAX_STANDOFF_WAIT:
        raise ValueError(f"standoff_wait must be in [0, {MAX_STANDOFF_WAIT}] (steps), got {standoff_wait}")
    if standoff_wait != STANDOFF_WAIT and standoff == 0.0:
        raise ValueError("standoff_wait is the wait at a stand-off; it needs standoff > 0")
    if not 0.0 <= standoff <= MAX_STANDOFF:
        raise ValueError(f"standoff must be in [0, {MAX_STANDOFF}] (table units; the place must stay in the "
                         f"wrist camera's view), got {standoff}")
    if standoff > 0.0 and task_name(task) != "CoverAndStack":
        raise ValueError(f"standoff applies only to CoverAndStack (its two cup places), not {task!r}")


class DatasetWriter:
    """Writes episodes of one task, one at a time, as the LeRobot v2.1 layout above.

    ``add`` writes an episode's parquet file at once; ``close`` writes the ``meta/`` files and
    returns ``info.json``. A non-empty ``out`` is refused unless ``overwrite``.
    """

    def __init__(self, out: str | Path, task: str, *, overwrite: bool = False) -> None:
        self.task = task_name(task)
        self.root = Path(out)
        if self.root.exists() and any(self.root.iterdir()):
            if not overwrite:
                raise FileExistsError(f"{self.root} is not empty (pass --overwrite to replace it)")
            shutil.rmtree(self.root)
        (self.root / "meta").mkdir(parents=True, exist_ok=True)
        self.instruction = INSTRUCTIONS[self.task]
        self.fps = FPS
        self.episodes = 0
        self.frames = 0
        self._schema = _schema()
        self._episode_rows: list[dict[str, Any]] = []
        self._stats_rows: list[dict[str, Any]] = []

    def add(self, observations: list[dict[str, np.ndarray]], actions: list[np.ndarray], scenes: list[np.ndarray]) -> None:
        """One episode: the observation before each action, the action, the scene vector."""
        n = len(actions)
        if not (n == len(observations) == len(scenes)) or n == 0:
            raise ValueError(f"an episode needs as many observations and scenes as actions (> 0), got {len(observations)}, {n}, {len(scenes)}")
        ep = self.episodes
        frame_index = np.arange(n, dtype=np.int64)
        cols: dict[str, Any] = {}
        imgs: dict[str, np.ndarray] = {}
        for c in CAMERAS:
            imgs[c] = np.stack([o[c] for o in observations])
            cols[f"observation.images.{c}"] = [
                {"bytes": _png(imgs[c][k]), "path": f"frame_{k:06d}.png"} for k in range(n)
            ]
        state = np.stack([o["state"] for o in observations]).astype(np.float32)
        scene = np.stack(scenes).astype(np.float32)
        action = np.stack(actions).astype(np.float32)
        cols["observation.state"] = list(state)
        cols["observation.environment_state"] = list(scene)
        cols["action"] = list(action)
        cols["timestamp"] = (frame_index / self.fps).astype(np.float32)
        cols["frame_index"] = frame_index
        cols["episode_index"] = np.full(n, ep, dtype=np.int64)
        cols["index"] = self.frames + frame_index
        cols["task_index"] = np.zeros(n, dtype=np.int64)
        table = pa.Table.from_pydict(cols, schema=self._schema)
        path = self.root / DATA_PATH.format(episode_chunk=ep // CHUNKS_SIZE, episode_index=ep)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)

        stats = {f"observation.images.{c}": _stats(imgs[c], image=True) for c in CAMERAS}
        stats["observation.state"] = _stats(state)
        stats["observation.environment_state"] = _stats(scene)
        stats["action"] = _stats(action)
        for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
            stats[k] = _stats(np.asarray(cols[k]))
        self._stats_rows.append({"episode_index": ep, "stats": stats})
        self._episode_rows.append({"episode_index": ep, "tasks": [self.instruction], "length": n})
        self.frames += n
        self.episodes += 1

    def close(self) -> dict[str, Any]:
        """Writes ``meta/`` and returns ``info.json``."""
        info_json = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": "hamlet_sim",
            "total_episodes": self.episodes,
            "total_frames": self.frames,
            "total_tasks": 1,
            "total_videos": 0,
            "total_chunks": max(1, math.ceil(self.episodes / CHUNKS_SIZE)),
            "chunks_size": CHUNKS_SIZE,
            "fps": self.fps,
            "splits": {"train": f"0:{self.episodes}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": features(),
        }
        meta = self.root / "meta"
        (meta / "info.json").write_text(json.dumps(info_json, indent=4) + "\n")
        _write_jsonl(meta / "episodes.jsonl", self._episode_rows)
        _write_jsonl(meta / "tasks.jsonl", [{"task_index": 0, "task": self.instruction}])
        _write_jsonl(meta / "episodes_stats.jsonl", self._stats_rows)
        if self._stats_rows:
            parts = [r["stats"] for r in self._stats_rows]
            merged = {k: _merge_stats([p[k] for p in parts]) for k in parts[0]}
            (meta / "stats.json").write_text(json.dumps(merged, indent=4) + "\n")
        return info_json


def _write_jsonl(path: Path, rows: list[dict[str, Any]]) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m hamlet_sim.record", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True, help=f"task name or env id: {', '.join(TASKS)}")
    p.add_argument("--episodes", type=int, default=50, help="number of demonstrations (default 50, as in the paper)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i uses seed + i)")
    p.add_argument("--out", required=True, help="output dataset directory")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--first-frames",
        type=int,
        default=None,
        metavar="N",
        help="keep only the first N frames of each demonstration (the approach phase)",
    )
    p.add_argument(
        "--action-noise",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="DART-style: execute the expert's x/y/z command plus N(0, SIGMA^2) noise, record the "
        "expert's own action, so the demonstrations contain corrections (default 0: none)",
    )
    p.add_argument(
        "--miss-rate",
        type=float,
        default=0.0,
        metavar="P",
        help="the share of grasps the expert deliberately misses and then recovers from (the "
        "recorded actions are the recovery, never the miss; default 0: none)",
    )
    p.add_argument(
        "--miss-open",
        action="store_true",
        help="with --miss-rate: a missed grasp does not close on nothing; it stops open beside the "
        "object, up to 0.06 below the grasp pose, and the expert moves onto the object from there",
    )
    p.add_argument(
        "--place-miss-rate",
        type=float,
        default=0.0,
        metavar="P",
        help="the share of places (cubes and cups) that start their descent short of the "
        "place and are then finished by the feedback expert (recorded: its corrections, never an "
        "early release; default 0: none)",
    )
    p.add_argument(
        "--place-jitter",
        type=float,
        default=0.0,
        metavar="R",
        help=f"put cubes down up to R (per axis, at most {MAX_PLACE_JITTER}) off the pads' centers, so "
        "later grasps are not at a pad's center (default 0: on the center)",
    )
    p.add_argument(
        "--cover-jitter",
        type=float,
        default=0.0,
        metavar="R",
        help=f"Cover-and-Stack: put the covering cup down up to R (per axis, at most "
        f"{MAX_COVER_JITTER}, still covering) off the cube's centre and stack the other cup on it "
        "there (default 0: centred; not with --place-miss-rate)",
    )
    p.add_argument(
        "--standoff",
        type=float,
        default=0.0,
        metavar="D",
        help=f"Cover-and-Stack: stop each cup's carry D short of its place (table units, at most "
        f"{MAX_STANDOFF}), where the place is still in view, and wait there a few steps before the "
        "last move (default 0: carry straight on)",
    )
    p.add_argument(
        "--standoff-wait",
        type=int,
        default=STANDOFF_WAIT,
        metavar="N",
        help=f"with --standoff: wait N to N+{STANDOFF_WAIT_SPREAD} steps there (at most {MAX_STANDOFF_WAIT}; "
        f"default {STANDOFF_WAIT})",
    )
    p.add_argument(
        "--waypoint-offset",
        type=float,
        default=WAYPOINT_OFFSET,
        metavar="W",
        help=f"the expert's largest lateral detour on a transit between hover poses (table units, "
        f"at most {MAX_WAYPOINT_OFFSET}; default {WAYPOINT_OFFSET}; 0: straight transits, the rest "
        "of each seed's episode unchanged)",
    )
    p.add_argument(
        "--settle",
        type=int,
        default=0,
        metavar="N",
        help="after the success step, record N more steps of the expert finishing its last move "
        "(Pick-and-Place: onto the exact ready pose) and holding still (default 0: end on the "
        "success step, still moving)",
    )
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be at least 1")
    if args.first_frames is not None and args.first_frames < 1:
        p.error("--first-frames must be at least 1")
    if not 0.0 <= args.action_noise <= 1.0:
        p.error("--action-noise must be in [0, 1]")
    if not 0.0 <= args.miss_rate <= 1.0:
        p.error("--miss-rate must be in [0, 1]")
    if not 0.0 <= args.place_miss_rate <= 1.0:
        p.error("--place-miss-rate must be in [0, 1]")
    if not 0.0 <= args.place_jitter <= MAX_PLACE_JITTER:
        p.error(f"--place-jitter must be in [0, {MAX_PLACE_JITTER}]")
    if not 0.0 <= args.waypoint_offset <= MAX_WAYPOINT_OFFSET:
        p.error(f"--waypoint-offset must be in [0, {MAX_WAYPOINT_OFFSET}]")
    if args.settle < 0:
        p.error("--settle must be at least 0")
    try:
        info = record(
            args.task,
            args.episodes,
            args.seed,
            args.out,
            overwrite=args.overwrite,
            progress=not args.quiet,
            first_frames=args.first_frames,
            action_noise=args.action_noise,
            miss_rate=args.miss_rate,
            place_jitter=args.place_jitter,
            place_miss_rate=args.place_miss_rate,
            waypoint_offset=args.waypoint_offset,
            settle=args.settle,
            cover_jitter=args.cover_jitter,
            miss_open=args.miss_open,
            standoff=args.standoff,
            standoff_wait=args.standoff_wait,
        )
    except (ValueError, FileExistsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {info['total_episodes']} episodes, {info['total_frames']} frames to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
