"""Cover-and-Stack, the first grasp: where the gripper goes, step by step, until it takes a cup.

Usage: python docs/results/diagnostics/grasp_path.py HOST:PORT SEED [SEED ...] [--every 10]

Closed loop on each seed, executing what the server returns, until a cup is grasped or the
step limit. Every ``--every`` steps it prints the gripper (x, y, z, opening), its xy offset from
the cup to take (the nearest to the cube) and from the other cup, and the action executed; the
summary line of an episode says when (if ever) the gripper first came within 0.1 of the cup
and went below z 0.1, how many steps it then spent there, and how many of them commanded a
close. Session 51's trace found 11 of 50 episodes on seed 9000 that never grasp a cup, the
gripper ending open beside it; this says whether such an episode arrives and sits (a fixed
point of the policy beside the cup) or never gets there.
"""

from __future__ import annotations

import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_client import PolicyClient

#: "arrived": the gripper this near (x/y) to the cup to take and this low
NEAR, LOW = 0.1, 0.1


def run(client: PolicyClient, env: gym.Env, seed: int, every: int) -> list[str]:
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    w = u.world
    near, other = u.progress["nearest"], u.progress["other"]
    cup = w.objects[near].xy.copy()  # where it stands (a grasped cup moves with the fingers)
    lines: list[str] = []
    t, done = 0, False
    arrived, there, closes, grasped = None, 0, 0, None
    with client.start_episode(u.instruction, episode_id=f"grasp-{seed}-{uuid.uuid4().hex[:6]}") as ep:
        while not done and t < u.step_limit and grasped is None:
            for a in ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]):
                a = np.clip(a, -1.0, 1.0).astype(np.float32)
                to_near = w.grip[:2] - w.objects[near].xy
                if np.hypot(*to_near) <= NEAR and w.grip[2] <= LOW:
                    arrived = t if arrived is None else arrived
                    there += 1
                    closes += int(a[3] > 0)
                if t % every == 0:
                    to_other = w.grip[:2] - w.objects[other].xy
                    lines.append(f"  t {t:3d}: grip ({w.grip[0]:.3f}, {w.grip[1]:.3f}, {w.grip[2]:.3f}) open {w.opening:.2f}; "
                                 f"- cup to take ({to_near[0]:+.3f}, {to_near[1]:+.3f}), - other ({to_other[0]:+.3f}, {to_other[1]:+.3f}); "
                                 f"action ({a[0]:+.2f}, {a[1]:+.2f}, {a[2]:+.2f}, {a[3]:+.2f})")
                obs, _, terminated, truncated, _ = env.step(a)
                t += 1
                done = terminated or truncated
                if w.held is not None:
                    grasped = ("the cup to take" if w.held == near else "the other cup", t)
                    break
                if done:
                    break
    head = (f"seed {seed}: cup to take at ({cup[0]:.3f}, {cup[1]:.3f}); "
            + (f"grasped {grasped[0]} at t {grasped[1]}" if grasped else f"no grasp in {t} steps")
            + ("; never within %.1f and below z %.1f of it" % (NEAR, LOW) if arrived is None
               else f"; within {NEAR} and below z {LOW} of it from t {arrived}, {there} steps there, {closes} of them closing"))
    return [head] + lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("server")
    p.add_argument("seeds", type=int, nargs="+")
    p.add_argument("--every", type=int, default=10, help="print the state every N steps (default 10)")
    args = p.parse_args()
    if args.every < 1:
        p.error("--every must be at least 1")
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    with PolicyClient(args.server) as client:
        for seed in args.seeds:
            print("\n".join(run(client, env, seed, args.every)), flush=True)


if __name__ == "__main__":
    main()
