"""Does a served policy's first move follow the objects? A cheap gate before closed-loop evaluation.

Usage::

    python -m hamlet_client.probe --server 127.0.0.1:50051 --task PickPlaceTwice --seeds 200

At the first step of an episode the robot is at the ready pose, so the state is the same in
every episode and only the images can tell the policy where to go. For each seed the probe
resets the task, sends the first observation as step 0 of a fresh episode, and compares the
mean of each action dimension over the returned chunk with the mean over the scripted expert's
first ``k`` actions from the same reset. It reports, per dimension, the Pearson correlation
between the two across seeds, the mean |policy − expert| and the expert's spread. A policy that
ignores its images scores a correlation near 0 however low its training loss.

Each call samples the policy's noise afresh (the episode ids are unique), so the correlation
is itself noisy: over 40 seeds one checkpoint scored +0.31, +0.31, +0.47, +0.57, +0.45, +0.36 in
six runs, and +0.19 over 200 seeds. Hence the default of 200 seeds (~0.07 standard error).
"""

from __future__ import annotations

import argparse
import json
import sys
import uuid
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from .client import PolicyClient

#: act(env, obs, episode_id) -> chunk [k, action_dim]
ActFn = Callable[[Any, dict[str, Any], str], np.ndarray]

DIMENSIONS = ("dx", "dy", "dz", "gripper")


def _pearson(a: np.ndarray, b: np.ndarray) -> float | None:
    """Correlation of two samples, or None where either is constant (it is undefined)."""
    if a.std() == 0 or b.std() == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def first_chunk_alignment(act: ActFn, task: str, seeds: Sequence[int]) -> dict[str, Any]:
    """Compares the policy's first chunk with the expert's first actions over ``seeds``."""
    import hamlet_sim  # noqa: F401  (registers the environments)
    from hamlet_sim import TASKS
    from hamlet_sim.expert import make_expert

    policy, expert = [], []
    for seed in seeds:
        env = gym.make(TASKS[hamlet_sim.task_name(task)])
        obs, _ = env.reset(seed=seed)
        chunk = np.asarray(act(env, obs, f"probe-{task}-{seed}-{uuid.uuid4().hex[:8]}"), dtype=np.float64)
        demo = make_expert(env, seed=seed)
        moves = []
        for _ in range(len(chunk)):
            a = demo(obs)
            moves.append(a)
            obs, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
        policy.append(chunk.mean(axis=0))
        expert.append(np.asarray(moves, dtype=np.float64).mean(axis=0))
    p, e = np.array(policy), np.array(expert)
    dims = {}
    for d in range(p.shape[1]):
        name = DIMENSIONS[d] if d < len(DIMENSIONS) else f"a{d}"
        dims[name] = {
            "correlation": _pearson(p[:, d], e[:, d]),
            "mean_abs_error": float(np.abs(p[:, d] - e[:, d]).mean()),
            "expert_std": float(e[:, d].std()),
        }
    return {"task": task, "seeds": [int(s) for s in seeds], "dimensions": dims}


def served_act(client: PolicyClient, cameras: Sequence[str] = ("table", "wrist")) -> ActFn:
    """An ``ActFn`` that asks the server, one fresh episode per call."""

    def act(env: Any, obs: dict[str, Any], episode_id: str) -> np.ndarray:
        episode = client.start_episode(env.unwrapped.instruction, episode_id=episode_id)
        with episode:
            return np.asarray(episode.act({c: obs[c] for c in cameras}, obs["state"]))

    return act


def format_report(report: dict[str, Any]) -> str:
    lines = [f"{report['task']}: first chunk vs the expert's first moves over {len(report['seeds'])} seeds"]
    for name, d in report["dimensions"].items():
        corr = "undefined" if d["correlation"] is None else f"{d['correlation']:+.2f}"
        lines.append(
            f"  {name:8s} correlation {corr:>9s}   mean |Δ| {d['mean_abs_error']:.3f}   expert spread {d['expert_std']:.3f}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hamlet_client.probe", description=__doc__.split("\n\n")[0])
    ap.add_argument("--server", default="127.0.0.1:50051", help="HOST:PORT of `hamlet serve`")
    ap.add_argument("--task", default="PickPlaceTwice", help="a task name, a comma-separated list, or 'all'")
    ap.add_argument("--seeds", type=int, default=200, help="layouts probed per task (default 200)")
    ap.add_argument("--seed", type=int, default=8000, help="first seed (default 8000)")
    ap.add_argument("--json", help="also write the reports as JSON here")
    args = ap.parse_args(argv)
    from hamlet_sim import TASKS

    tasks = list(TASKS) if args.task == "all" else args.task.split(",")
    seeds = list(range(args.seed, args.seed + args.seeds))
    with PolicyClient(args.server) as client:
        reports = [first_chunk_alignment(served_act(client), t, seeds) for t in tasks]
    for r in reports:
        print(format_report(r))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(reports, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
