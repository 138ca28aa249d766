"""How precisely does a past frame's memory entry know where the cube is?

Usage (repository root, the project's venv):
    python docs/results/diagnostics/moment_probe.py CHECKPOINT_DIR [--episodes N] [--every K]

In Cover-and-Stack the cube is hidden for the last ~10 steps of each carry, and what the policy
knows of it then comes from the memory: the n_m moment-token outputs (m'_t) of past frames, the
only part of a past frame that HAMLET keeps. The backbone and the moment tokens are frozen in
the HAMLET stage (DESIGN §2), so what those rows say about the cube was fixed before it: by TCL
in the paper's recipe (whose loss asks only that a frame be told from frames 16+ steps away); in
the built-in model's chain, which has no TCL, by the scene stage (whose probes read object
positions from these rows) and the single-frame base stage.

This script runs the scripted expert through Cover-and-Stack episodes (seeds 30000…), takes
every K-th frame while the target is in view, runs the NumPy reference backbone on it
(tests/fixtures/reference/backbone.py, independent of the Rust code) and fits ridge regressions
to the target's (x, y) and the gripper's (x, y) from
  (a) the backbone output at all image tokens of both views (what the current frame gives the
      action head),
  (b) the n_m moment-token outputs (what a past frame leaves in the memory),
  (c) the mean over the image tokens (a pooled summary of the same size as one row),
on 3/4 of the episodes (the penalty chosen on a third of those), reporting mean absolute error
on the other 1/4 (split by episode, so a layout is never in both). Three frame sets: the cube
before the first grasp (nothing carried); the cube while the first cup is carried 0.10-0.40
from it (the frames the memory holds during the cover's blind approach); the covering cup while
the second cup is carried 0.10-0.40 from it (the same for the stack). For each fit it also
reports how much of the target's squared error is shared by all frames of an episode (1: a bias
of the layout, the same in every frame; 0: noise that varies from frame to frame). A linear probe is a lower bound on what a trained
reader could get out; the comparison between (a) and (b) is the point.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the environments)
from hamlet_sim import make_expert

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "reference"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import backbone as reference  # noqa: E402
from linear_probe import load_safetensors  # noqa: E402

#: ridge penalties tried on the validation part (the features are standardized first)
LAMBDAS = (0.1, 1.0, 10.0, 100.0, 1000.0)

#: the frame sets probed; the target is the cube in the first two, the covering cup in the third
SETS = (
    "cube, before the first grasp",
    "cube, first cup carried 0.10-0.40 from it",
    "covering cup, second cup carried 0.10-0.40 from it",
)


def ridge_mae(x: np.ndarray, y: np.ndarray, fit: np.ndarray, test: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-target mean absolute error on the ``test`` rows of a ridge fit on the ``fit`` rows,
    and the residuals there."""
    mu, sd = x[fit].mean(0), x[fit].std(0) + 1e-8
    f = np.c_[(x - mu) / sd, np.ones(len(x))]
    penalty = np.diag(np.r_[np.ones(x.shape[1]), 0.0])  # the intercept is not shrunk
    w = np.linalg.solve(f[fit].T @ f[fit] + lam * penalty, f[fit].T @ y[fit])
    residual = f[test] @ w - y[test]
    return np.abs(residual).mean(0), residual


def probe(x: np.ndarray, y: np.ndarray, part: np.ndarray, episode: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Held-out MAE per target, each target's λ chosen on the validation part (episodes ≡ 1 mod
    4, fit on ≡ 2, 3) and then refit on both before the test part (≡ 0); and, per target, the
    share of the held-out squared error that is constant within an episode (its layout's own
    bias, which no averaging over that episode's frames removes)."""
    fit, val, test = part >= 2, part == 1, part == 0
    scores = np.array([ridge_mae(x, y, fit, val, lam)[0] for lam in LAMBDAS])  # [λ, target]
    best = scores.argmin(0)
    mae, shared = np.zeros(y.shape[1]), np.zeros(y.shape[1])
    for j, b in enumerate(best):
        m, residual = ridge_mae(x, y, fit | val, test, LAMBDAS[b])
        mae[j] = m[j]
        r, ep = residual[:, j], episode[test]
        means = {e: r[ep == e].mean() for e in np.unique(ep)}
        shared[j] = np.mean([means[e] ** 2 for e in ep]) / np.mean(r**2)
    return mae, LAMBDAS[int(np.bincount(best).argmax())], shared


def collect(episodes: int, every: int) -> dict[str, list]:
    """Frames of expert Cover-and-Stack episodes, each with its target's and the gripper's x, y:
    the cube until the first release, the covering cup while the second is carried."""
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    sets: dict[str, list] = {name: [] for name in SETS}
    for e in range(episodes):
        obs, _ = env.reset(seed=30000 + e)
        u = env.unwrapped
        expert = make_expert(env, seed=30000 + e)
        releases, held = 0, None
        for t in range(u.step_limit):
            w = u.world
            if held is not None and w.held is None:
                releases += 1
            held = w.held
            if releases == 2:
                break  # the stack is down: nothing is carried blind any more
            grip = w.grip[:2].copy()
            if t % every == 0:
                image = np.stack([obs["table"], obs["wrist"]]) / 255.0
                target = w.objects[0 if releases == 0 else u.progress["nearest"]].xy.copy()
                d = math.dist(target, grip)
                if releases == 0 and held is None:
                    sets[SETS[0]].append((image, target, grip, e))
                elif releases == 0 and 0.10 <= d <= 0.40:
                    sets[SETS[1]].append((image, target, grip, e))
                elif releases == 1 and held is not None and 0.10 <= d <= 0.40:
                    sets[SETS[2]].append((image, target, grip, e))
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if terminated or truncated:
                break
    return sets


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoint", type=Path)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--every", type=int, default=3, help="take every K-th step's frame")
    args = p.parse_args()
    weights = {k: v.astype(np.float64) for k, v in load_safetensors(args.checkpoint / "model.safetensors").items()}
    cfg = json.loads((args.checkpoint / "config.json").read_text())
    vocab = json.loads((args.checkpoint / "tokenizer.json").read_text())["model"]["vocab"]
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    words = env.unwrapped.instruction.lower().replace(",", "").replace(".", "").split()
    ids = np.array([[vocab.get(w, 0) for w in words]])
    n_img = 2 * reference.tokens_per_view(cfg["vision"])
    n_m = int(cfg["hamlet"]["moment_tokens"])
    print(f"{args.checkpoint}: {args.episodes} expert episodes, every {args.every}th frame, ridge λ from {LAMBDAS} on a validation split")
    for name, frames in collect(args.episodes, args.every).items():
        tokens, moments, pooled, targets, episode = [], [], [], [], []
        for i in range(0, len(frames), 64):
            batch = frames[i : i + 64]
            images = np.stack([f[0] for f in batch])
            out = reference.forward(weights, cfg, images, np.repeat(ids, len(batch), 0))
            tokens.append(out[:, :n_img].reshape(len(batch), -1))
            pooled.append(out[:, :n_img].mean(1))
            moments.append(out[:, -n_m:].reshape(len(batch), -1))
            targets += [np.r_[f[1], f[2]] for f in batch]
            episode += [f[3] for f in batch]
        y = np.array(targets)
        part = np.array(episode) % 4
        train, test = part != 0, part == 0
        spread = np.abs(y[test] - y[train].mean(0)).mean(0)
        print(f"\n{name}: {len(y)} frames ({train.sum()} fit, {test.sum()} held out); "
              f"MAE of the mean guess: target {spread[0]:.3f} / {spread[1]:.3f}, gripper {spread[2]:.3f} / {spread[3]:.3f}")
        print(f"  {'features':48s} {'dims':>5s}  target x / y      gripper x / y     λ     per-layout share (target x / y)")
        for label, feats in [
            ("(a) image tokens, both views", np.concatenate(tokens)),
            (f"(b) the {n_m} moment-token outputs (memory entry)", np.concatenate(moments)),
            ("(c) mean over the image tokens", np.concatenate(pooled)),
        ]:
            mae, lam, shared = probe(feats.astype(np.float64), y, part, np.array(episode))
            print(f"  {label:48s} {feats.shape[1]:5d}  {mae[0]:.4f} / {mae[1]:.4f}   {mae[2]:.4f} / {mae[3]:.4f}   "
                  f"{lam:<5g} {shared[0]:.2f} / {shared[1]:.2f}")


if __name__ == "__main__":
    main()
