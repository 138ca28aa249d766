"""Measure the scripted experts' episode lengths (the basis of the step limits).

    python -m hamlet_sim.measure [--episodes 100]

Runs the expert on seeds ``0 .. episodes-1`` (env seed = expert seed = s) with no step limit
and prints, per task, the success count and mean / min / max / std of the episode lengths, with
the step limit ``ceil(2.5 × mean)`` they imply (hard-coded in ``hamlet_sim.envs``).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

import numpy as np

from .envs import ENV_CLASSES
from .expert import make_expert


def expert_lengths(task: str, seeds: Sequence[int]) -> tuple[list[int], list[bool]]:
    """Episode lengths and successes of the expert on ``seeds`` (no step limit)."""
    env = ENV_CLASSES[task](step_limit=100_000)
    lengths, successes = [], []
    for s in seeds:
        obs, info = env.reset(seed=s)
        expert = make_expert(env, seed=s)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            done = terminated or truncated or expert.done
        lengths.append(env.t)
        successes.append(bool(info["success"]))
    return lengths, successes


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m hamlet_sim.measure", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=100)
    args = p.parse_args(argv)
    for name in ENV_CLASSES:
        lengths, ok = expert_lengths(name, range(args.episodes))
        a = np.array(lengths)
        print(
            f"{name}: success {sum(ok)}/{len(ok)}  mean {a.mean():.2f}  min {a.min()}  max {a.max()}  "
            f"std {a.std():.1f}  -> step limit {math.ceil(2.5 * a.mean())}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
