"""When does Cover-and-Stack's cube drop out of sight during the carry, and for how long?

Usage (repository root, the project's venv):
    python docs/results/diagnostics/cover_occlusion.py [EPISODES] [--seed S]

Rolls the scripted expert (seeds S, S+1, ...; default 40000) and, on every step where the
first cup is carried towards the cube, asks each camera whether any pixel of the cube shows:
the scene is rendered again with the cube moved off the table and the two images compared.
Reports, per camera and for either camera, the gripper-cube distance at which the cube was
last seen before the release, and how many steps before the release that was. The policy has
to cover those last steps (and centimetres) from what it saw earlier: its history.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the environments)

OFF_TABLE = np.array([-5.0, -5.0])


def cube_shows(world, cube: int) -> tuple[bool, bool]:
    """(table camera, wrist camera): does any pixel differ when the cube is taken away?"""
    table, wrist = world.render_table(), world.render_wrist()
    saved = world.objects[cube].xy.copy()
    world.objects[cube].xy = OFF_TABLE.copy()
    try:
        table0, wrist0 = world.render_table(), world.render_wrist()
    finally:
        world.objects[cube].xy = saved
    return bool((table != table0).any()), bool((wrist != wrist0).any())


def carry(seed: int) -> list[tuple[float, bool, bool]] | None:
    """(gripper-cube distance, table shows the cube, wrist shows it) for each step of the first
    carry (a cup held, nothing covered yet), up to the release; None if it never covers."""
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    obs, _ = env.reset(seed=seed)
    expert = hamlet_sim.make_expert(env, seed=seed)
    world = env.unwrapped.world
    cube = next(i for i, o in enumerate(world.objects) if o.kind == "cube")
    steps: list[tuple[float, bool, bool]] = []
    for _ in range(300):
        if any(o.covers is not None for o in world.objects):
            return steps
        if world.held is not None:
            dist = float(np.abs(world.grip[:2] - world.objects[cube].xy).max())
            steps.append((dist, *cube_shows(world, cube)))
        obs, _, terminated, truncated, _ = env.step(expert(obs))
        if terminated or truncated:
            break
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episodes", type=int, nargs="?", default=100)
    ap.add_argument("--seed", type=int, default=40000)
    args = ap.parse_args()
    rows = {"table": ([], []), "wrist": ([], []), "either": ([], [])}
    never = 0
    for e in range(args.episodes):
        steps = carry(args.seed + e)
        if not steps:
            never += 1
            continue
        for name, col in (("table", 1), ("wrist", 2), ("either", None)):
            seen = [i for i, s in enumerate(steps) if (s[1] or s[2]) if col is None] if col is None else [
                i for i, s in enumerate(steps) if s[col]]
            last = seen[-1] if seen else -1
            rows[name][0].append(len(steps) - 1 - last)  # steps blind before the release
            rows[name][1].append(steps[last][0] if seen else np.nan)
    n = args.episodes - never
    print(f"{n} carries to a cover (of {args.episodes} expert episodes from seed {args.seed})")
    print(f"  {'camera':7s} {'blind steps before release: median [p10, p90]':46s} {'distance when last seen: median [p10, p90]'}")
    for name, (blind, dist) in rows.items():
        b, d = np.array(blind), np.array(dist)
        print(f"  {name:7s} {np.median(b):5.0f} [{np.percentile(b, 10):.0f}, {np.percentile(b, 90):.0f}]"
              f"{'':30s} {np.nanmedian(d):.3f} [{np.nanpercentile(d, 10):.3f}, {np.nanpercentile(d, 90):.3f}]")


if __name__ == "__main__":
    main()
