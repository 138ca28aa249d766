"""Does a served policy grasp the first object, and how far off is it when it closes?

Usage: python docs/results/diagnostics/first_grasp.py HOST:PORT TASK EPISODES [--execute K] [--calls N] [--add-action DX,DY,DZ,G]
           [--state-offset=DX,DY]

Closed loop from seeds 6000... for at most N calls (default 12). Per episode it records:
* the smallest xy distance between the fingers and the first object to grasp (the cube; in
  Cover-and-Stack the nearest cup) — the "closest approach" of closest_approach.py;
* the xy distance at the first step the policy commands a close with the fingers low (z < 0.15):
  the precision that actually matters (a grasp needs < 0.025, world.GRASP_TOL);
* whether the first object was grasped at any time within the calls.
This separates "never gets there" from "gets there but closes in the wrong place" from
"grasps". It is sharper than closed-loop partial success, which also needs the carry and place.

``--state-offset DX,DY`` (session 43) adds (DX, DY) to the gripper position in every state the
policy is sent: a policy that steers its approach by the state closes about (DX, DY) short of the
object, one that steers by the images is not moved. The summary then adds the mean signed
(x, y) offset of the gripper from the object at the first low close.
"""
import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task")
p.add_argument("episodes", type=int)
p.add_argument("--execute", type=int, default=None, help="actions of each chunk to execute (default all)")
p.add_argument("--calls", type=int, default=12)
p.add_argument(
    "--add-action",
    default=None,
    metavar="DX,DY,DZ,G",
    help="add this to every action before executing it (to test whether a measured bias explains the misses)",
)
p.add_argument("--state-offset", default="0,0", help="DX,DY added to the gripper position in the sent state")
args = p.parse_args()
try:
    state_offset = np.array([float(v) for v in args.state_offset.split(",")], np.float32)
    assert state_offset.shape == (2,)
except (ValueError, AssertionError):
    p.error(f"--state-offset: expected two comma-separated numbers DX,DY, got {args.state_offset!r}")
offset = np.zeros(4, np.float32)
if args.add_action is not None:
    try:
        offset = np.array([float(v) for v in args.add_action.split(",")], np.float32)
    except ValueError:
        offset = np.zeros(0)
    if offset.shape != (4,):
        p.error(f"--add-action: expected four comma-separated numbers DX,DY,DZ,G, got {args.add_action!r}")

env = gym.make(f"hamlet_sim/{args.task}-v0")
closest, at_close, grasped, signed = [], [], [], []
with PolicyClient(args.server) as client:
    for s in range(args.episodes):
        obs, _ = env.reset(seed=6000 + s)
        u = env.unwrapped
        w = u.world
        idx = 0 if args.task != "CoverAndStack" else u.progress["nearest"]
        target = w.objects[idx].xy.copy()
        best, first_close, got, first_offset = 9.0, None, False, None
        ep = client.start_episode(u.instruction, episode_id=f"grasp-{s}-{uuid.uuid4().hex[:6]}")
        with ep:
            for _ in range(args.calls):
                state = obs["state"].copy()
                state[:2] += state_offset
                chunk = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, state)
                if args.execute:
                    chunk = chunk[: args.execute]
                for a in chunk:
                    d = float(np.hypot(*(w.grip[:2] - target)))
                    best = min(best, d)
                    if first_close is None and a[3] > 0 and w.grip[2] < 0.15:
                        first_close = d
                        first_offset = w.grip[:2] - target
                    obs, *_ = env.step(np.clip(a + offset, -1, 1).astype(np.float32))
                    if w.held == idx:
                        got = True
                        break
                if got:
                    break
        closest.append(best)
        at_close.append(np.nan if first_close is None else first_close)
        grasped.append(got)
        if first_offset is not None:
            signed.append(first_offset)

closest, at_close, grasped = np.array(closest), np.array(at_close), np.array(grasped)
closed = ~np.isnan(at_close)
print(
    f"{args.task} ({args.episodes} episodes, execute {args.execute or 'all'}): "
    f"grasped {grasped.mean() * 100:.0f} %; closest approach median {np.median(closest):.3f} "
    f"(<0.025 {np.mean(closest < 0.025) * 100:.0f} %); closed low in {closed.mean() * 100:.0f} %, "
    f"distance at that close median {np.median(at_close[closed]) if closed.any() else float('nan'):.3f} "
    f"(<0.025 {np.mean(at_close[closed] < 0.025) * 100 if closed.any() else 0:.0f} %)"
)
if signed:
    mean = np.mean(signed, axis=0)
    print(f"state offset {args.state_offset}: mean gripper - object at that close (x, y) ({mean[0]:+.3f}, {mean[1]:+.3f})")
