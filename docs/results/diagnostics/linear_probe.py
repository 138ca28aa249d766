"""Is the cube's position linearly readable from a checkpoint's frozen backbone output?

Usage (repository root, the project's venv):
    python docs/results/diagnostics/linear_probe.py CHECKPOINT_DIR [TASK]

Runs the NumPy reference backbone (tests/fixtures/reference/backbone.py) on the first
observation of 400 layouts (seeds 30000-30399), fits ridge regressions from (a) the raw table
pixels, (b) the vision tower's output, (c) the backbone output at the table-image tokens, and
(d) their mean over tokens (what uniform attention would see) to the cube's (x, y) on 300
layouts, and reports R^2 and mean absolute error on the other 100.
"""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the environments)

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "reference"))
import backbone as reference  # noqa: E402


def load_safetensors(path: Path) -> dict[str, np.ndarray]:
    """A minimal safetensors reader (f32/f16), so the probe needs nothing beyond NumPy."""
    raw = path.read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8 : 8 + n])
    dtypes = {"F32": np.float32, "F16": np.float16}
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        start, end = meta["data_offsets"]
        out[name] = np.frombuffer(raw[8 + n + start : 8 + n + end], dtype=dtypes[meta["dtype"]]).reshape(meta["shape"])
    return out


def ridge_r2(features: np.ndarray, targets: np.ndarray, lam: float = 1.0, train: int = 300) -> tuple[np.ndarray, np.ndarray]:
    f = (features - features[:train].mean(0)) / (features[:train].std(0) + 1e-8)
    a = np.c_[f, np.ones(len(f))]
    penalty = np.diag(np.r_[np.ones(f.shape[1]), 0.0])  # the intercept is not shrunk
    w = np.linalg.solve(a[:train].T @ a[:train] + lam * penalty, a[:train].T @ targets[:train])
    pred, truth = a[train:] @ w, targets[train:]
    r2 = 1 - ((pred - truth) ** 2).sum(0) / ((truth - truth.mean(0)) ** 2).sum(0)
    return r2, np.abs(pred - truth).mean(0)


def main() -> None:
    ckpt = Path(sys.argv[1])
    task = sys.argv[2] if len(sys.argv) > 2 else "PickPlaceTwice"
    weights = {k: v.astype(np.float64) for k, v in load_safetensors(ckpt / "model.safetensors").items()}
    cfg = json.loads((ckpt / "config.json").read_text())
    vocab = json.loads((ckpt / "tokenizer.json").read_text())["model"]["vocab"]
    env = gym.make(f"hamlet_sim/{task}-v0")
    words = env.unwrapped.instruction.lower().replace(",", "").replace(".", "").split()
    ids = np.array([[vocab.get(w, 0) for w in words]])
    n_tokens = reference.tokens_per_view(cfg["vision"])
    pixels, vision, tokens, cube = [], [], [], []
    for s in range(400):
        obs, _ = env.reset(seed=30000 + s)
        cube.append(env.unwrapped.world.objects[0].xy.copy())
        images = np.stack([obs["table"], obs["wrist"]])[None] / 255.0
        out = reference.forward(weights, cfg, images, ids)
        tokens.append(out[0, :n_tokens])
        vision.append(reference._vision(weights, cfg["vision"], (images[:, 0] - 0.5) / 0.5)[0].reshape(-1))
        pixels.append(images[0, 0].reshape(-1))
    targets = np.array(cube)
    tokens_arr = np.array(tokens)
    for name, feats in [
        ("raw table pixels", np.array(pixels)),
        ("vision tower output", np.array(vision)),
        ("backbone output, table tokens", tokens_arr.reshape(len(tokens_arr), -1)),
        ("backbone output, mean over tokens", tokens_arr.mean(1)),
    ]:
        r2, mae = ridge_r2(feats, targets)
        print(f"{name:34s} R^2 x {r2[0]:+.3f} y {r2[1]:+.3f}   MAE x {mae[0]:.3f} y {mae[1]:.3f}")


if __name__ == "__main__":
    main()
