"""How a served policy's first grasp misses: the sideways drift while it descends.

Usage: python docs/results/diagnostics/descent_drift.py HOST:PORT TASK EPISODES

Closed loop from seeds 6000..., whole chunks, until the first object is grasped or the closing
fingers pass its width without grasping it (the moment a grasp happens or not). Reports:
* the misses by kind at that moment: too far in xy (> world.GRASP_TOL), too high (above the
  grasp band), or both;
* the mean dx, dy the policy commands while low and open (z < 0.2) — the expert's descent is
  vertical, so anything here is drift — per side of the table;
* the correlation of the xy offset at the start of that descent with the mean dx, dy
  (a policy that corrects its offset scores near -1, one that ignores it near 0).
Pick-and-Place and Swap Cubes (the first object is object 0).
"""
import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_client import PolicyClient
from hamlet_sim.world import GRASP_BAND, GRASP_TOL, GRIP_WIDTH

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task")
p.add_argument("episodes", type=int)
p.add_argument("--calls", type=int, default=None,
               help="calls per episode at most (default: 96 steps' worth of the served chunk, 6 whole chunks)")
args = p.parse_args()

env = gym.make(f"hamlet_sim/{args.task}-v0")
width, band = GRIP_WIDTH["cube"], GRASP_BAND["cube"]
kinds: dict[str, int] = {}
rows = []  # cube x, mean dx, mean dy, offset x, offset y at the descent's start
with PolicyClient(args.server) as client:
    if args.calls is None:
        args.calls = 96 // client.metadata().action_horizon
    for s in range(args.episodes):
        obs, _ = env.reset(seed=6000 + s)
        w = env.unwrapped.world
        cube = w.objects[0].xy.copy()
        low: list[tuple[float, float, float, float]] = []
        kind = "never closed"
        ep = client.start_episode(env.unwrapped.instruction, episode_id=f"drift-{s}-{uuid.uuid4().hex[:6]}")
        with ep:
            for _ in range(args.calls):
                for a in ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]):
                    if w.grip[2] < 0.2 and w.held is None:
                        off = w.grip[:2] - cube
                        low.append((float(a[0]), float(a[1]), float(off[0]), float(off[1])))
                    was_open = w.opening
                    obs, *_ = env.step(np.clip(a, -1, 1).astype(np.float32))
                    if w.held == 0:
                        kind = "grasped"
                    elif w.held is None and was_open >= width >= w.opening:
                        far = float(np.hypot(*(w.grip[:2] - cube))) > GRASP_TOL
                        high = float(w.grip[2]) > band
                        kind = "miss: " + ("too far and too high" if far and high else "too far" if far else "too high")
                    if kind != "never closed":
                        break
                if kind != "never closed":
                    break
        kinds[kind] = kinds.get(kind, 0) + 1
        if low:
            d = np.array(low)
            rows.append((cube[0], d[:, 0].mean(), d[:, 1].mean(), d[0, 2], d[0, 3]))

print(f"{args.task}, {args.episodes} episodes: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())))
if not rows:
    print("  no episode reached the low, open phase: no drift to report")
    raise SystemExit(0)
r = np.array(rows)
for side, m in (("cube left ", r[:, 0] < 0.5), ("cube right", r[:, 0] >= 0.5)):
    if m.any():
        print(f"  {side}: mean dx {r[m, 1].mean():+.3f}, dy {r[m, 2].mean():+.3f} while low and open (n={m.sum()})")
if len(r) > 2:
    print(f"  corr(offset x at the descent's start, mean dx) {np.corrcoef(r[:, 3], r[:, 1])[0, 1]:+.2f}, "
          f"corr(offset y, mean dy) {np.corrcoef(r[:, 4], r[:, 2])[0, 1]:+.2f} (correcting: near -1)")
