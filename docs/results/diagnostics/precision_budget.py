"""How precise must a chunk be? The feedback expert, executed the way a policy is served.

A served policy answers one call with a chunk of actions, and the client executes the whole
chunk before it calls again. This script drives each episode the same way, with the feedback
expert (``hamlet_sim.reactive.ReactiveExpert``) as the "policy": at every chunk boundary it
rolls the expert forward on a copy of the world for ``--chunk`` steps, and the actions it
took there become the chunk. The chunk is then executed open loop in the real episode with a
chunk-level error added to every x/y action of it: a bias drawn once per chunk
(``--bias-scope chunk``, an error the next chunk is free to undo) or once per episode
(``--bias-scope episode``, a systematic error that every chunk repeats), N(0, ``--bias``²)
per axis in action units, plus N(0, ``--step-noise``²) per step, plus ``--constant DX,DY`` on
every step (a measured bias of a policy, e.g. the built-in model's descent drift). With no error
the expert's own success comes back (a check that the chunked execution loses nothing), and
the curve over the bias says how precise a chunk must be for a given success rate.

An action-unit bias b moves the gripper 0.04·b table units per step, so 16 steps of
b = 0.04 drift 0.026 table units, a grasp's whole tolerance (0.025).

    python docs/results/diagnostics/precision_budget.py TASK N [--chunk 16] [--bias 0.05,...]
        [--bias-scope chunk|episode] [--step-noise S] [--constant DX,DY]

Prints one row per bias: full success, partial success, and the mean number of chunks.
Everything is deterministic by seed (episode seeds 50000…, error seeds from the same numbers).
"""

from __future__ import annotations

import argparse
import copy
import sys

import numpy as np

import hamlet_sim
from hamlet_sim.reactive import ReactiveExpert


def expert_chunk(env, expert, length: int) -> list[np.ndarray]:
    """The expert's next ``length`` actions, from a copy of the episode (the real one is untouched)."""
    env2, expert2 = copy.deepcopy((env, expert))
    actions = []
    for _ in range(length):
        a = expert2()
        actions.append(a)
        _, _, terminated, truncated, _ = env2.step(a)
        if terminated or truncated:
            break
    return actions


def run_episode(
    task: str,
    seed: int,
    chunk: int,
    bias: float,
    per_episode: bool,
    step_noise: float,
    constant: tuple[float, float] = (0.0, 0.0),
) -> tuple[bool, bool, int]:
    env = hamlet_sim.make(task)
    env.reset(seed=seed)
    expert = ReactiveExpert(env, seed=seed)
    rng = np.random.default_rng([seed, 0xB1A5])
    offset = np.asarray(constant, dtype=np.float32)
    chunks = 0
    while True:
        actions = expert_chunk(env, expert, chunk)
        if chunks == 0 or not per_episode:
            b = rng.normal(0.0, bias, size=2) + offset
        chunks += 1
        for a in actions:
            # The real expert is called at every step too: its one bit of memory (retreat after
            # a release) must see the episode as it really goes, for the next chunk's plan.
            expert()
            a = np.array(a, dtype=np.float32)
            a[:2] += b
            if step_noise > 0:
                a[:2] += rng.normal(0.0, step_noise, size=2)
            a = np.clip(a, -1.0, 1.0).astype(np.float32)
            _, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                return bool(info["success"]), bool(info["partial_success"]), chunks
    # unreachable: every episode ends at its step limit


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("task", choices=hamlet_sim.TASKS)
    p.add_argument("episodes", type=int)
    p.add_argument("--chunk", type=int, default=16, help="actions per chunk (the built-in model's: 16)")
    p.add_argument("--bias", default="0,0.02,0.05,0.1,0.2", help="comma-separated bias std devs per axis, action units (one table row each)")
    p.add_argument("--bias-scope", choices=["chunk", "episode"], default="chunk", help="draw the bias per chunk or once per episode")
    p.add_argument("--step-noise", type=float, default=0.0, help="per-step noise std dev, action units")
    p.add_argument("--constant", default="0,0", help="DX,DY added to every step's action, action units")
    p.add_argument("--seed", type=int, default=50000, help="first episode seed")
    args = p.parse_args()
    if args.episodes < 1 or args.chunk < 1:
        p.error("episodes and --chunk must be at least 1")
    try:
        biases = [float(b) for b in args.bias.split(",")]
    except ValueError:
        p.error(f"--bias wants comma-separated numbers >= 0, got {args.bias!r}")
    if any(not b >= 0 for b in biases):
        p.error(f"--bias values must be >= 0, got {args.bias!r}")
    try:
        dx, dy = (float(v) for v in args.constant.split(","))
    except ValueError:
        p.error(f"--constant wants DX,DY (two numbers), got {args.constant!r}")

    print(f"{args.task}, {args.episodes} episodes from seed {args.seed}, chunk {args.chunk}, bias per {args.bias_scope}, step noise {args.step_noise}, constant {dx:g},{dy:g}")
    print("| chunk bias (action units) | drift per chunk (table units) | full success | partial success | chunks per episode |")
    print("|---:|---:|---:|---:|---:|")
    for bias in biases:
        results = [run_episode(args.task, args.seed + i, args.chunk, bias, args.bias_scope == "episode", args.step_noise, (dx, dy)) for i in range(args.episodes)]
        full = 100.0 * np.mean([r[0] for r in results])
        partial = 100.0 * np.mean([r[1] for r in results])
        mean_chunks = np.mean([r[2] for r in results])
        drift = 0.04 * bias * args.chunk
        print(f"| {bias:g} | {drift:.3f} | {full:.0f} % | {partial:.0f} % | {mean_chunks:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
