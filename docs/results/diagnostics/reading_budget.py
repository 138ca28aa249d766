"""What Cover-and-Stack success does a given error in reading the target leave?

Usage (repository root, the project's venv):
    python docs/results/diagnostics/reading_budget.py [--episodes N] [--sigma 0,0.01,...]

The scripted expert (everything else exact: grasps, speeds, the release physics of
hamlet_sim.world) covers and stacks with its two place targets read wrong: the cover aims at
the cube's centre plus e1 and the stack at the covering cup's centre plus e2, e1 and e2 drawn
once per episode, N(0, sigma^2) per axis, independently. That is a policy whose only error is
its reading of where the target is when it goes blind (the cube leaves both cameras for the
last 6-10 cm of a carry, session 31). moment_probe.py measures how well a memory entry reads
the cube; this script says what success such a reading can give at best. Episodes are the
evaluation's layouts (seeds 50000...), deterministic by seed.

Prints per sigma: covered (partial success), full success, and the median distance between
the released cup and its target.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the environments)
from hamlet_sim.expert import ScriptedExpert
from hamlet_sim.world import CUP_NEST, snap


class MisreadingExpert(ScriptedExpert):
    """The scripted Cover-and-Stack plan with both place targets offset by a reading error:
    ``errors[0]`` (x, y) on the cover's target, ``errors[1]`` on the stack's."""

    def __init__(self, env: gym.Env, seed: int, errors: np.ndarray) -> None:
        super().__init__(env, seed=seed)
        self.errors = np.asarray(errors, dtype=np.float64).reshape(2, 2)

    def _plan(self) -> None:
        env = self.env
        self._episode, self._ops, self._k, self._at = env.episode_id, [], 0, None
        lay = env.layout
        near, other = env.progress["nearest"], env.progress["other"]

        def on_grid(p: np.ndarray) -> tuple[float, float]:
            q = np.clip(snap(p), 0.0, 1.0)
            return float(q[0]), float(q[1])

        # the covering cup drops where the fingers open, so its centre is the cover's target
        cover_at = on_grid(np.asarray(lay["cube"]) + self.errors[0])
        stack_at = on_grid(np.asarray(cover_at) + self.errors[1])
        self._transfer(near, "cup", lay["cups"][near - 1], cover_at, 0.0)
        self._transfer(other, "cup", lay["cups"][other - 1], stack_at, CUP_NEST)


def draw_errors(seed: int, sigma: float) -> np.ndarray:
    """The episode's two reading errors, N(0, sigma^2) per axis, [2, 2]."""
    return np.random.default_rng([seed, 0xEEAD]).normal(0.0, sigma, (2, 2))


def run_episode(env: gym.Env, seed: int, errors: np.ndarray) -> tuple[bool, bool]:
    """One Cover-and-Stack episode of the misreading expert: (covered, full success)."""
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    expert = MisreadingExpert(env, seed, errors)
    for _ in range(u.step_limit):
        obs, _, terminated, truncated, info = env.step(expert(obs))
        if terminated or truncated:
            break
    return bool(u.covered()), bool(info.get("success"))


def sigmas(text: str) -> list[float]:
    """``--sigma``: comma-separated standard deviations, each a number >= 0."""
    try:
        values = [float(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if any(not v >= 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"each sigma must be >= 0, got {text!r}")
    return values


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--sigma", type=sigmas, default="0,0.01,0.015,0.02,0.025,0.03",
                   help="reading errors to try: standard deviation per axis, table units, comma-separated")
    args = p.parse_args()
    if args.episodes < 1:
        p.error(f"--episodes must be at least 1, got {args.episodes}")
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    print(f"{'sigma per axis':>14s}  {'covered':>8s}  {'full':>6s}  cover error median")
    for sigma in args.sigma:
        covered = full = 0
        misses = []
        for e in range(args.episodes):
            errors = draw_errors(50000 + e, sigma)
            misses.append(float(np.hypot(*errors[0])))
            c, f = run_episode(env, 50000 + e, errors)
            covered, full = covered + c, full + f
        n = args.episodes
        print(f"{sigma:14.3f}  {100 * covered / n:7.1f}%  {100 * full / n:5.1f}%  {np.median(misses):.3f}")


if __name__ == "__main__":
    main()
