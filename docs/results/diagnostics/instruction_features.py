"""How much of the instruction survives into the backbone features the action head reads?

Usage: python docs/results/diagnostics/instruction_features.py [CKPT_DIR] [--episodes N]
           [--every K] [--seed S]

Pick-and-Place Twice and Thrice differ only in their instruction, and no built-in model has
acted on it (`instruction_swap.py`). This asks where the difference is lost. It drives Twice
episodes with the reactive expert and, every K-th frame, runs the checkpoint's backbone (the
independent NumPy reference of tests/fixtures/reference/backbone.py, float64, with the
checkpoint's weights) on the same two camera views twice: once with the Twice instruction and
once with the Thrice one. Per group of rows of the output (image rows, the instruction's rows,
the moment tokens' outputs) it prints

    told apart:   mean over frames of |f_twice - f_thrice| / |f_twice|   (same frame)
    frame to frame: mean over frames of |f(t) - f(t')| / |f(t)|, t' the next probed frame of
                  the same episode (same instruction): how much the rows move when the scene
                  does, the scale the head has learned to read,

row norms taken per row and averaged. The sequence is causal (images, then text, then moment
tokens), so the image rows cannot depend on the instruction: their "told apart" is 0 by
construction and checks the script. The instruction rows are compared over the trailing
", then return" rows both instructions share (the rows before them differ in count), and at the
last word that differs ("twice" against "times"). The mean token embedding of each instruction
(the LM's input, before any image is seen) is the last line, for scale.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from safetensors.numpy import load_file

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_sim.envs import PickPlaceThriceEnv, PickPlaceTwiceEnv
from hamlet_sim.reactive import ReactiveExpert

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "reference"))
import backbone  # noqa: E402


def tokenize(vocab: dict[str, int], text: str) -> list[int]:
    # The tokenizer.json the checkpoints ship: Lowercase, then BertPreTokenizer (words and
    # single punctuation marks), then a closed word-level vocabulary.
    words = re.findall(r"\w+|[^\w\s]", text.lower())
    missing = [w for w in words if w not in vocab]
    if missing:
        raise SystemExit(f"instruction {text!r}: words {missing} are not in the checkpoint's vocabulary")
    return [vocab[w] for w in words]


def relative(a: np.ndarray, b: np.ndarray) -> float:
    """Mean over rows of |a - b| / |a|, a and b [rows, d]."""
    return float(np.mean(np.linalg.norm(a - b, axis=-1) / np.maximum(np.linalg.norm(a, axis=-1), 1e-12)))


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoint", nargs="?", default=str(ROOT / "src" / "model" / "builtin"))
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--every", type=int, default=12)
    p.add_argument("--seed", type=int, default=6000)
    args = p.parse_args()

    ckpt = Path(args.checkpoint)
    cfg = json.loads((ckpt / "config.json").read_text())
    weights = {k: v.astype(np.float32) for k, v in load_file(ckpt / "model.safetensors").items()}
    vocab = json.loads((ckpt / "tokenizer.json").read_text())["model"]["vocab"]
    tokens = {
        "twice": tokenize(vocab, PickPlaceTwiceEnv.instruction),
        "thrice": tokenize(vocab, PickPlaceThriceEnv.instruction),
    }
    shared_tail = 0
    while tokens["twice"][-1 - shared_tail] == tokens["thrice"][-1 - shared_tail]:
        shared_tail += 1
    cameras = [c["name"] for c in cfg["embodiment"]["cameras"]]
    image_rows = len(cameras) * backbone.tokens_per_view(cfg["vision"])
    n_m = int(cfg["hamlet"]["moment_tokens"])

    def features(obs: dict, which: str) -> dict[str, np.ndarray]:
        views = np.stack([obs[c] for c in cameras])[None].astype(np.float64) / 255.0
        out = backbone.forward(weights, cfg, views, np.asarray([tokens[which]]))[0].astype(np.float64)
        return {
            "image rows": out[:image_rows],
            "instruction row of the last differing word": out[-n_m - shared_tail - 1 : -n_m - shared_tail],
            f"instruction rows (last {shared_tail}, shared words)": out[-n_m - shared_tail : -n_m],
            "moment outputs": out[-n_m:],
            "embedding of the instruction (mean)": weights[
                "backbone.eagle_model.language_model.model.embed_tokens.weight"
            ][tokens[which]].astype(np.float64).mean(0, keepdims=True),
        }

    apart: dict[str, list[float]] = {}
    moving: dict[str, list[float]] = {}
    env = gym.make("hamlet_sim/PickPlaceTwice-v0")
    for e in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + e)
        expert = ReactiveExpert(env, seed=args.seed + e)
        previous = None
        step, done = 0, False
        while not done:
            if step % args.every == 0:
                f = {k: features(obs, k) for k in tokens}
                for group in f["twice"]:
                    apart.setdefault(group, []).append(relative(f["twice"][group], f["thrice"][group]))
                    if previous is not None:
                        moving.setdefault(group, []).append(relative(previous[group], f["twice"][group]))
                previous = f["twice"]
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            done = terminated or truncated
            step += 1
    print(f"{ckpt}: PickPlaceTwice driven by the reactive expert, {args.episodes} episodes from seed "
          f"{args.seed}, every {args.every}th frame ({len(apart['image rows'])} frames)")
    print(f"{'rows':<44} {'told apart':>11} {'frame to frame':>15}")
    for group in apart:
        print(f"{group:<44} {np.mean(apart[group]):>11.4f} {np.mean(moving.get(group, [np.nan])):>15.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
