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

``PROBE_LAYOUTS`` and ``PROBE_TRAIN`` (environment) change the 400 layouts and the 300 fitted
on: the ridge fit has 512 features from the moments, so 300 frames understate what is readable
(session 11 used 2400 and 2000).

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


def frames(task: str) -> tuple[list[np.ndarray], np.ndarray, str]:
    env = gym.make(f"hamlet_sim/{task}-v0")
    rng = np.random.default_rng(7)
    images, targets = [], []
    for s in range(LAYOUTS):
        obs, _ = env.reset(seed=40000 + s)
        expert = hamlet_sim.make_expert(env, seed=40000 + s)
        for _ in range(int(rng.integers(0, 150))):
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if terminated or truncated:
                break
        images.append(np.stack([obs["table"], obs["wrist"]]) / 255.0)
        targets.append(np.r_[env.unwrapped.scene_state(), obs["state"]])
    return images, np.array(targets), env.unwrapped.instruction


def ridge_mae(
    features: np.ndarray, targets: np.ndarray, lam: float = 1.0, keep: np.ndarray | None = None
) -> np.ndarray:
    """Held-out MAE of a ridge fit on the first TRAIN frames (of those ``keep`` selects)."""
    keep = np.ones(len(features), bool) if keep is None else keep
    fit, test = np.flatnonzero(keep[:TRAIN]), TRAIN + np.flatnonzero(keep[TRAIN:])
    f = (features - features[fit].mean(0)) / (features[fit].std(0) + 1e-8)
    a = np.c_[f, np.ones(len(f))]
    penalty = np.diag(np.r_[np.ones(f.shape[1]), 0.0])  # the intercept is not shrunk
    w = np.linalg.solve(a[fit].T @ a[fit] + lam * penalty, a[fit].T @ targets[fit])
    return np.abs(a[test] @ w - targets[test]).mean(0)


NEAR, OPEN = 0.1, 0.6
ON_IT = 4 * GRID  # closer than this the object is carried or the gripper is right above it


def near_field(targets: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Object slot ``k``'s (x, y) offset from the gripper, and the frames where the open
    gripper is near it."""
    n_scene = len(hamlet_sim.SCENE_NAMES)
    offset = targets[:, 3 * k : 3 * k + 2] - targets[:, n_scene : n_scene + 2]
    dist = np.abs(offset).max(1)
    used = np.abs(targets[:, 3 * k : 3 * k + 2]).sum(1) > 0
    return offset, used & (dist < NEAR) & (dist > ON_IT) & (targets[:, n_scene + 3] > OPEN)



def main() -> None:
    ckpt = Path(sys.argv[1])
    tasks = sys.argv[2:] or list(hamlet_sim.TASKS)
    weights = {k: v.astype(np.float64) for k, v in load_safetensors(ckpt / "model.safetensors").items()}
    cfg = json.loads((ckpt / "config.json").read_text())
    vocab = json.loads((ckpt / "tokenizer.json").read_text())["model"]["vocab"]
    names = list(hamlet_sim.SCENE_NAMES) + [f"grip.{n}" for n in hamlet_sim.STATE_NAMES]
    n_img = 2 * (cfg["vision"]["image_size"] // cfg["vision"]["patch_size"]) ** 2
    n_m = cfg["hamlet"]["moment_tokens"]
    for task in tasks:
        images, targets, instruction = frames(task)
        words = instruction.lower().replace(",", "").replace(".", "").split()
        ids = np.array([[vocab.get(w, 0) for w in words]])
        moments, pooled = [], []
        for img in images:
            out = reference.forward(weights, cfg, img[None], ids)[0]
            moments.append(out[-n_m:].reshape(-1))
            pooled.append(out[:n_img].mean(0))
        varies = targets[:TRAIN].std(0) > 1e-3
        spread = np.abs(targets[TRAIN:] - targets[:TRAIN].mean(0)).mean(0)
        print(f"{task}: MAE on {LAYOUTS - TRAIN} held-out frames (table units); 'spread' = MAE of the mean")
        print(f"  {'dimension':12s} {'spread':>7s} {'moments':>8s} {'images':>7s}")
        em, ei = ridge_mae(np.array(moments), targets), ridge_mae(np.array(pooled), targets)
        for j in np.flatnonzero(varies):
            print(f"  {names[j]:12s} {spread[j]:7.3f} {em[j]:8.3f} {ei[j]:7.3f}")
        for k in range(SCENE_OBJECTS):
            offset, near = near_field(targets, k)
            n_test = int(near[TRAIN:].sum())
            if near[:TRAIN].sum() < 20 or n_test < 5:
                continue
            test = TRAIN + np.flatnonzero(near[TRAIN:])
            spread_k = np.abs(offset[test] - offset[:TRAIN][near[:TRAIN]].mean(0)).mean(0)
            em_k = ridge_mae(np.array(moments), offset, keep=near)
            ei_k = ridge_mae(np.array(pooled), offset, keep=near)
            for c in range(2):
                label = f"near{k}.d{'xy'[c]}"
                print(f"  {label:12s} {spread_k[c]:7.3f} {em_k[c]:8.3f} {ei_k[c]:7.3f}   n={n_test}")


if __name__ == "__main__":
    main()
