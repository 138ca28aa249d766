"""How precisely is the scene linearly readable from a checkpoint's backbone output?

Usage (repository root, the project's venv):
    python docs/results/diagnostics/scene_probe.py CHECKPOINT_DIR [TASK ...]

For each task (default: all four), rolls the scripted expert on 300 + 100 fresh layouts (seeds
40000...) and stops each at a random step, so the frames cover every phase; runs the NumPy
reference backbone (tests/fixtures/reference/backbone.py) on them and fits ridge regressions
on 300 from (a) the concatenated moment-token outputs, (b) the mean of the image-token outputs
to the scene vector (``TabletopEnv.scene_state``: object positions and heights, pad centres)
and the gripper state, then reports the mean absolute error on the other 100 in table units,
per dimension that varies. A grasp needs the fingers within 0.025 of the object.

Then the near field, what a grasp needs: for each object, the frames where the open gripper is
within 0.1 of it (but not on it), the object's offset from the gripper, probed the same way
on those frames only ("near" rows; "n" is how many held-out frames that leaves).

In a task that covers a cube (Cover-and-Stack) the frames with a cube covered are counted, and
the fit is repeated on the others ("u." rows): once covered the cube cannot be seen, and until
the other cup is picked up the look-alike cups do not show which one hides it, so on those
frames a single image cannot tell the cube's position (nor which cup is the nearest).
``PROBE_PHASE=clear`` stops every layout before its first grasp instead (nothing held or
covered, every object in view).

``PROBE_LAYOUTS`` and ``PROBE_TRAIN`` (environment) change the 400 layouts and the 300 fitted
on: the ridge fit has 512 features from the moments, so 300 frames understate what is readable
(session 11 used 2400 and 2000).

The near field of random frames is small (20-30 held-out frames at 2400 layouts). With
``PROBE_NEAR=N`` the probe also rolls the expert on N more layouts (seeds 60000...) and keeps,
of each, one frame drawn at random among those where the open gripper is near an object of
the slot ``PROBE_NEAR_SLOT`` (default 1: in Cover-and-Stack the nearest cup, the first grasp),
and fits the offset on the first 80 % of them ("nearset" rows, n = the held-out 20 %).
``PROBE_NEAR_GRIP=closed`` takes the frames with the gripper closed instead, i.e. carrying:
with ``PROBE_NEAR_SLOT=0`` in Cover-and-Stack, the cube's offset while a cup is brought over
it ("nearset0c" rows), what the cover needs to within world.COVER_TOL (0.03).

Independent of the checkpoint's own ``scene_probe.*`` tensors (trained by ``hamlet train
scene``): this asks whether the information is there for the action head to read.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import hamlet_sim
from hamlet_sim.envs import SCENE_OBJECTS
from hamlet_sim.world import GRID

sys.path.insert(0, str(Path(__file__).resolve().parent))
from linear_probe import load_safetensors, reference  # noqa: E402

LAYOUTS, TRAIN = int(os.environ.get("PROBE_LAYOUTS", 400)), int(os.environ.get("PROBE_TRAIN", 300))
NEAR_LAYOUTS, NEAR_SLOT = int(os.environ.get("PROBE_NEAR", 0)), int(os.environ.get("PROBE_NEAR_SLOT", 1))
NEAR_GRIP = os.environ.get("PROBE_NEAR_GRIP", "open")
#: "any" (default): each layout stopped at a random step of its first 150. "clear": stopped at a
#: random step before the first grasp, so nothing is held or covered and every object is in
#: plain view: what the memory's early entries can hold of the layout.
PHASE = os.environ.get("PROBE_PHASE", "any")
if PHASE not in ("any", "clear"):
    sys.exit(f"PROBE_PHASE must be 'any' or 'clear', got {PHASE!r}")
#: steps back (e.g. "16,32,48", the memory's spacing) whose moment outputs join the near set's
#: current ones in a second fit: is what the current frame hides readable from the history?
NEAR_HISTORY = [int(v) for v in os.environ.get("PROBE_NEAR_HISTORY", "").split(",") if v]
if NEAR_GRIP not in ("open", "closed"):
    sys.exit(f"PROBE_NEAR_GRIP must be 'open' or 'closed', got {NEAR_GRIP!r}")


def frames(task: str) -> tuple[list[np.ndarray], np.ndarray, str, np.ndarray]:
    """The randomly stopped frames: images, targets, the instruction, and per frame whether a
    cup covers a cube then (the cube is invisible, and until the other cup is picked up the
    look-alike cups do not show which one hides it: a single frame cannot tell its position)."""
    env = gym.make(f"hamlet_sim/{task}-v0")
    rng = np.random.default_rng(7)
    images, targets, covered = [], [], []
    for s in range(LAYOUTS):
        obs, _ = env.reset(seed=40000 + s)
        expert = hamlet_sim.make_expert(env, seed=40000 + s)
        if PHASE == "clear":
            # the steps before the first grasp, then one of them at random (replayed: the
            # expert and the simulator are deterministic for a seed)
            clear = 0
            while env.unwrapped.world.held is None and clear < 150:
                obs, _, terminated, truncated, _ = env.step(expert(obs))
                clear += 1
                if terminated or truncated:
                    break
            obs, _ = env.reset(seed=40000 + s)
            expert = hamlet_sim.make_expert(env, seed=40000 + s)
            stop = int(rng.integers(0, clear))
        else:
            stop = int(rng.integers(0, 150))
        for _ in range(stop):
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if terminated or truncated:
                break
        images.append(np.stack([obs["table"], obs["wrist"]]) / 255.0)
        targets.append(np.r_[env.unwrapped.scene_state(), obs["state"]])
        covered.append(any(o.covers is not None for o in env.unwrapped.world.objects))
    return images, np.array(targets), env.unwrapped.instruction, np.array(covered)


def ridge_errors(
    features: np.ndarray, targets: np.ndarray, lam: float = 1.0, keep: np.ndarray | None = None, *, train: int
) -> tuple[np.ndarray, np.ndarray]:
    """Held-out absolute errors of a ridge fit on the first ``train`` frames (of those ``keep``
    selects): ``(errors [n_test, dims], the held-out frames' indices)``."""
    keep = np.ones(len(features), bool) if keep is None else keep
    fit, test = np.flatnonzero(keep[:train]), train + np.flatnonzero(keep[train:])
    f = (features - features[fit].mean(0)) / (features[fit].std(0) + 1e-8)
    a = np.c_[f, np.ones(len(f))]
    penalty = np.diag(np.r_[np.ones(f.shape[1]), 0.0])  # the intercept is not shrunk
    w = np.linalg.solve(a[fit].T @ a[fit] + lam * penalty, a[fit].T @ targets[fit])
    return np.abs(a[test] @ w - targets[test]), test


def ridge_mae(
    features: np.ndarray, targets: np.ndarray, lam: float = 1.0, keep: np.ndarray | None = None, *, train: int
) -> np.ndarray:
    """Held-out MAE per dimension of :func:`ridge_errors`."""
    return ridge_errors(features, targets, lam, keep, train=train)[0].mean(0)


def instruction_ids(instruction: str, vocab: dict[str, int]) -> np.ndarray:
    """``[1, words]`` token ids of an instruction, normalized as the server's tokenizer does."""
    words = instruction.lower().replace(",", "").replace(".", "").split()
    return np.array([[vocab.get(w, 0) for w in words]])


NEAR, OPEN = 0.1, 0.6
CLOSED = 0.95  # the fingers are fully open at 1.0; around a cup they read 0.8
ON_IT = 4 * GRID  # closer than this the object is carried or the gripper is right above it


def near_field(targets: np.ndarray, k: int, grip: str = "open") -> tuple[np.ndarray, np.ndarray]:
    """Object slot ``k``'s (x, y) offset from the gripper, and the frames where the gripper,
    open (> OPEN; or with ``grip="closed"`` not fully open, < CLOSED: closed or carrying), is
    near it."""
    n_scene = len(hamlet_sim.SCENE_NAMES)
    offset = targets[:, 3 * k : 3 * k + 2] - targets[:, n_scene : n_scene + 2]
    dist = np.abs(offset).max(1)
    used = np.abs(targets[:, 3 * k : 3 * k + 2]).sum(1) > 0
    g = targets[:, n_scene + 3]
    return offset, used & (dist < NEAR) & (dist > ON_IT) & ((g > OPEN) if grip == "open" else (g < CLOSED))


def near_frames(task: str) -> tuple[list[np.ndarray], np.ndarray, list[list[np.ndarray]], np.ndarray]:
    """One frame per layout (of NEAR_LAYOUTS) with the gripper near slot NEAR_SLOT's object,
    drawn uniformly among an expert episode's first 150 steps that qualify; layouts where none
    does are skipped. Returns the images, the offsets (object minus gripper, x and y) and, per
    NEAR_HISTORY entry h, the images h steps earlier (clamped at the episode start, as training
    samples are), and the gripper's (x, y) from the state at each frame (what the policy is
    given besides the images)."""
    env = gym.make(f"hamlet_sim/{task}-v0")
    rng = np.random.default_rng(11)
    images, offsets, grips = [], [], []
    past: list[list[np.ndarray]] = [[] for _ in NEAR_HISTORY]
    for s in range(NEAR_LAYOUTS):
        obs, _ = env.reset(seed=60000 + s)
        expert = hamlet_sim.make_expert(env, seed=60000 + s)
        seen, rows = [], []
        for _ in range(150):
            seen.append(np.stack([obs["table"], obs["wrist"]]) / 255.0)
            rows.append(np.r_[env.unwrapped.scene_state(), obs["state"]])
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if terminated or truncated:
                break
        offset, near = near_field(np.array(rows), NEAR_SLOT, NEAR_GRIP)
        if near.any():
            t = int(rng.choice(np.flatnonzero(near)))
            images.append(seen[t])
            offsets.append(offset[t])
            grips.append(rows[t][-4:-2])
            for back, h in zip(past, NEAR_HISTORY):
                back.append(seen[max(0, t - h)])
    return images, np.array(offsets), past, np.array(grips).reshape(-1, 2)


def main() -> None:
    ckpt = Path(sys.argv[1])
    tasks = sys.argv[2:] or list(hamlet_sim.TASKS)
    weights = {k: v.astype(np.float64) for k, v in load_safetensors(ckpt / "model.safetensors").items()}
    cfg = json.loads((ckpt / "config.json").read_text())
    vocab = json.loads((ckpt / "tokenizer.json").read_text())["model"]["vocab"]
    names = list(hamlet_sim.SCENE_NAMES) + [f"grip.{n}" for n in hamlet_sim.STATE_NAMES]
    n_img = 2 * reference.tokens_per_view(cfg["vision"])
    n_m = cfg["hamlet"]["moment_tokens"]

    def features(images: list[np.ndarray], ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        moments, pooled = [], []
        for img in images:
            out = reference.forward(weights, cfg, img[None], ids)[0]
            moments.append(out[-n_m:].reshape(-1))
            pooled.append(out[:n_img].mean(0))
        return np.array(moments), np.array(pooled)

    for task in tasks:
        images, targets, instruction, covered = frames(task)
        ids = instruction_ids(instruction, vocab)
        moments, pooled = features(images, ids)
        varies = targets[:TRAIN].std(0) > 1e-3
        spread = np.abs(targets[TRAIN:] - targets[:TRAIN].mean(0)).mean(0)
        print(f"{task}: MAE on {LAYOUTS - TRAIN} held-out frames (table units); 'spread' = MAE of the mean")
        print(f"  {'dimension':12s} {'spread':>7s} {'moments':>8s} {'images':>7s}")
        em, ei = ridge_mae(moments, targets, train=TRAIN), ridge_mae(pooled, targets, train=TRAIN)
        for j in np.flatnonzero(varies):
            print(f"  {names[j]:12s} {spread[j]:7.3f} {em[j]:8.3f} {ei[j]:7.3f}")
        uncovered = ~covered
        if covered.any() and uncovered[:TRAIN].sum() >= 20 and uncovered[TRAIN:].sum() >= 5:
            # The same fit on the frames before any cover: what a single frame can show.
            test = TRAIN + np.flatnonzero(uncovered[TRAIN:])
            spread_u = np.abs(targets[test] - targets[:TRAIN][uncovered[:TRAIN]].mean(0)).mean(0)
            em_u = ridge_mae(moments, targets, keep=uncovered, train=TRAIN)
            ei_u = ridge_mae(pooled, targets, keep=uncovered, train=TRAIN)
            print(f"  uncovered frames only ({covered.mean():.0%} of the frames have a covered cube; n={len(test)}):")
            for j in np.flatnonzero(varies[: len(hamlet_sim.SCENE_NAMES)]):
                print(f"  {'u.' + names[j]:12s} {spread_u[j]:7.3f} {em_u[j]:8.3f} {ei_u[j]:7.3f}")
        for k in range(SCENE_OBJECTS):
            offset, near = near_field(targets, k)
            n_test = int(near[TRAIN:].sum())
            if near[:TRAIN].sum() < 20 or n_test < 5:
                continue
            test = TRAIN + np.flatnonzero(near[TRAIN:])
            spread_k = np.abs(offset[test] - offset[:TRAIN][near[:TRAIN]].mean(0)).mean(0)
            em_k = ridge_mae(moments, offset, keep=near, train=TRAIN)
            ei_k = ridge_mae(pooled, offset, keep=near, train=TRAIN)
            for c in range(2):
                label = f"near{k}.d{'xy'[c]}"
                print(f"  {label:12s} {spread_k[c]:7.3f} {em_k[c]:8.3f} {ei_k[c]:7.3f}   n={n_test}")
        if NEAR_LAYOUTS:
            near_images, offset, past, grips = near_frames(task)
            fit = int(0.8 * len(near_images))
            if fit < 20 or len(near_images) - fit < 5:
                print(f"  nearset: only {len(near_images)} of {NEAR_LAYOUTS} layouts come near slot {NEAR_SLOT}; skipped")
                continue
            nm, ni = features(near_images, ids)
            spread_n = np.abs(offset[fit:] - offset[:fit].mean(0)).mean(0)
            em_n, ei_n = ridge_mae(nm, offset, train=fit), ridge_mae(ni, offset, train=fit)
            for c in range(2):
                label = f"nearset{NEAR_SLOT}{'' if NEAR_GRIP == 'open' else 'c'}.d{'xy'[c]}"
                print(f"  {label:12s} {spread_n[c]:7.3f} {em_n[c]:8.3f} {ei_n[c]:7.3f}   n={len(near_images) - fit}")
            if past:
                # the current moments and those of the frames h steps back, side by side
                history = np.concatenate([nm] + [features(back, ids)[0] for back in past], axis=1)
                eh = ridge_mae(history, offset, train=fit)
                for c in range(2):
                    label = f"+hist.d{'xy'[c]}"
                    print(f"  {label:12s} {spread_n[c]:7.3f} {eh[c]:8.3f} {'-':>7s}   n={len(near_images) - fit}, "
                          f"moments of now and {','.join(map(str, NEAR_HISTORY))} steps back")
                # ... and the gripper's position from the state, as the policy has it: with the
                # cube hidden now, the offset is then the cube's position read from the past
                # minus a known gripper position
                es = ridge_mae(np.concatenate([history, grips], axis=1), offset, train=fit)
                for c in range(2):
                    label = f"+hist+s.d{'xy'[c]}"
                    print(f"  {label:12s} {spread_n[c]:7.3f} {es[c]:8.3f} {'-':>7s}   n={len(near_images) - fit}, "
                          f"the same and the state's gripper x, y")


if __name__ == "__main__":
    main()
