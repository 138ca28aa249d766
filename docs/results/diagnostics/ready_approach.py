"""How a served policy comes back to the ready pose after Pick-and-Place's last transfer, split by
the side the cube started on.

Usage: python docs/results/diagnostics/ready_approach.py HOST:PORT TASK EPISODES [--seed S]
           [--state-offset DX,DY]

Closed loop from seeds S... (default 9000), whole chunks, as trace_events.py. Once the task's
transfer count reaches its instructed number, the gripper's path is followed until success, a
new grasp or the step limit: the closest it came to the ready pose in xy and in z, where it
was then, and how many steps it spent near the ready pose (within 0.05 in xy and 0.1 in z,
trace_events.py's "ready@") without being at it (the task's 0.03 and 0.05). Session 40 asked
it after the Twice traces showed the stem-tower models losing Twice almost only when the cube
starts on the right.
"""
import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_sim.envs import READY_TOL_XY, READY_TOL_Z
from hamlet_sim.world import READY_POSE
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task")
p.add_argument("episodes", type=int)
p.add_argument("--seed", type=int, default=9000)
p.add_argument("--state-offset", default="0,0", help="DX,DY added to the sent state after the last transfer")
args = p.parse_args()
try:
    offset = np.array([float(v) for v in args.state_offset.split(",")], dtype=np.float32)
    assert offset.shape == (2,)
except (ValueError, AssertionError):
    p.error(f"--state-offset wants two numbers DX,DY, got {args.state_offset!r}")

env = gym.make(f"hamlet_sim/{args.task}-v0")
need = env.unwrapped.n_transfers
limit = env.unwrapped.step_limit
ready = np.array(READY_POSE)
rows: dict[str, list[tuple]] = {"left": [], "right": []}
with PolicyClient(args.server) as client:
    for s in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + s)
        u = env.unwrapped
        w = u.world
        start = u.progress["side"]
        path: list[np.ndarray] = []  # gripper positions after the last transfer
        info: dict = {}
        t, done, regrasp = 0, False, False
        ep = client.start_episode(u.instruction, episode_id=f"ready-{s}-{uuid.uuid4().hex[:6]}")
        with ep:
            while not done and t < limit and not regrasp:
                state = obs["state"].copy()
                if u.progress["pnp_count"] >= need:
                    state[:2] += offset
                chunk = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, state)
                for a in chunk:
                    held_before = w.held
                    obs, _, term, trunc, info = env.step(np.clip(a, -1, 1).astype(np.float32))
                    t += 1
                    if u.progress["pnp_count"] >= need:
                        if held_before is None and w.held is not None:
                            regrasp = True
                            break
                        path.append(w.grip.copy())
                    if term or trunc:
                        done = True
                        break
        outcome = "success" if info.get("success") else ("regrasp" if regrasp else "other")
        if not path:
            rows[start].append((args.seed + s, outcome, None))
            continue
        g = np.array(path)
        dxy = np.hypot(g[:, 0] - ready[0], g[:, 1] - ready[1])
        dz = np.abs(g[:, 2] - ready[2])
        k = int(np.argmin(dxy))
        near = int(np.sum((dxy < 0.05) & (dz < 0.1) & ~((dxy <= READY_TOL_XY) & (dz <= READY_TOL_Z))))
        rows[start].append((args.seed + s, outcome, (float(dxy.min()), float(dz.min()), g[k], near, len(g))))

print(f"{args.task}, {args.episodes} episodes from seed {args.seed}; state offset {args.state_offset}; after transfer {need}:")
for start, items in rows.items():
    outcomes: dict[str, int] = {}
    for _, o, _ in items:
        outcomes[o] = outcomes.get(o, 0) + 1
    print(f"start {start}: {len(items)} episodes, " + ", ".join(f"{k} {n}" for k, n in sorted(outcomes.items())))
    reached = [r for _, _, r in items if r is not None]
    if reached:
        at = np.array([r[2][:2] for r in reached])
        print(
            f"  {len(reached)} finished transfer {need}: median closest xy {np.median([r[0] for r in reached]):.3f}, "
            f"mean (x, y) there ({at[:, 0].mean():.3f}, {at[:, 1].mean():.3f})"
        )
    for seed, o, r in items:
        if r is None:
            print(f"  seed {seed}: {o}, never finished transfer {need}")
            continue
        dxy, dz, at, near, n = r
        print(
            f"  seed {seed}: {o:8s} closest xy {dxy:.3f} (at x {at[0]:.3f} y {at[1]:.3f} z {at[2]:.3f}), "
            f"closest z {dz:.3f}, {near} of {n} steps near but not at ready"
        )
