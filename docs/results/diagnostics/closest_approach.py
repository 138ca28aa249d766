"""How close does a served policy's gripper get to the first object it should grasp?

Usage: python docs/results/diagnostics/closest_approach.py HOST:PORT TASK EPISODES

Closed loop from seeds 6000...; runs until the policy first closes the gripper low (z < 0.15) or
192 steps (12 whole chunks; counted in calls of the served chunk length), and records the smallest xy distance between the fingers and the first object to grasp
(the cube; in Cover-and-Stack the nearest cup). A grasp needs < 0.025 (world.GRASP_TOL).
"""
import sys, uuid, numpy as np, gymnasium as gym, hamlet_sim
from hamlet_client import PolicyClient
addr, task, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
env = gym.make(f"hamlet_sim/{task}-v0")
ds, zs = [], []
with PolicyClient(addr) as c:
    calls = 192 // c.metadata().action_horizon
    for s in range(n):
        obs, _ = env.reset(seed=6000 + s)
        w = env.unwrapped.world
        target = w.objects[0].xy.copy() if task != "CoverAndStack" else w.objects[env.unwrapped.progress["nearest"]].xy.copy()
        best = 9.0; zbest = None
        ep = c.start_episode(env.unwrapped.instruction, episode_id=f"closest-{s}-{uuid.uuid4().hex[:6]}")
        with ep:
            closed = False
            for call in range(calls):
                chunk = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"])
                for a in chunk:
                    d = float(np.hypot(*(w.grip[:2] - target)))
                    if d < best: best, zbest = d, float(w.grip[2])
                    if a[3] > 0 and w.grip[2] < 0.15: closed = True; break
                    obs, r, term, trunc, info = env.step(np.clip(a, -1, 1).astype(np.float32))
                if closed: break
        ds.append(best); zs.append(zbest)
ds = np.array(ds)
print(f"{task}: closest xy distance to the first object before the first low close, over {n} episodes: median {np.median(ds):.3f}, <0.025 (graspable) {np.mean(ds<0.025)*100:.0f} %, <0.05 {np.mean(ds<0.05)*100:.0f} %, <0.1 {np.mean(ds<0.1)*100:.0f} %")
