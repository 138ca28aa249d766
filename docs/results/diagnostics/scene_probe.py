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


def ridge_mae(features: np.ndarray, targets: np.ndarray, lam: float = 1.0) -> np.ndarray:
    f = (features - features[:TRAIN].mean(0)) / (features[:TRAIN].std(0) + 1e-8)
    a = np.c_[f, np.ones(len(f))]
    penalty = np.diag(np.r_[np.ones(f.shape[1]), 0.0])  # the intercept is not shrunk
    w = np.linalg.solve(a[:TRAIN].T @ a[:TRAIN] + lam * penalty, a[:TRAIN].T @ targets[:TRAIN])
    return np.abs(a[TRAIN:] @ w - targets[TRAIN:]).mean(0)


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
        print(f"{task}: MAE on 100 held-out frames (table units); 'spread' = MAE of the mean")
        print(f"  {'dimension':12s} {'spread':>7s} {'moments':>8s} {'images':>7s}")
        em, ei = ridge_mae(np.array(moments), targets), ridge_mae(np.array(pooled), targets)
        for j in np.flatnonzero(varies):
            print(f"  {names[j]:12s} {spread[j]:7.3f} {em[j]:8.3f} {ei[j]:7.3f}")


if __name__ == "__main__":
    main()
