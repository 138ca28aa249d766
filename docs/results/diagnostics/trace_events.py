"""What happens in a served policy's episodes, event by event: grasps, releases, transfers.

Usage: python docs/results/diagnostics/trace_events.py HOST:PORT TASK EPISODES [--seed S] [--verbose]

Closed loop from seeds S... (default 6000), whole chunks, up to the task's step limit. Per
episode it prints one line of events: ``g<i>@t(d)`` a grasp of object i at step t with the
fingers d from its center, ``r<i>@t(x,y)`` a release at (x, y) with the site it landed in (or
``-`` for none), ``T<n>`` the task's transfer count after that release, ``ready@t`` the first
time after a release that the gripper came back near the ready pose (within
0.05 in xy, 0.1 in z), ``close@t(d)`` the first low close (z < 0.15) after a release with the
fingers d from the nearest free object's center, then the outcome and
where the gripper ended. The summary counts, per episode, how far it got. It answers "after
the first transfer, what goes wrong?", which closed-loop success rates cannot.
"""
import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_sim.world import READY_POSE
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task")
p.add_argument("episodes", type=int)
p.add_argument("--seed", type=int, default=6000)
p.add_argument("--verbose", action="store_true", help="print every episode's events")
args = p.parse_args()

env = gym.make(f"hamlet_sim/{args.task}-v0")
limit = env.unwrapped.step_limit
outcomes: dict[str, int] = {}
first_next: dict[str, int] = {}  # what came first after the first release
with PolicyClient(args.server) as client:
    for s in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + s)
        u = env.unwrapped
        w = u.world
        events: list[str] = []
        grasps = releases = 0
        info: dict = {}
        t, done = 0, False
        watch_ready = watch_close = False  # armed by a release: log the next visit / close once
        after_first_release: int | None = None  # index in events just past the first release
        ep = client.start_episode(u.instruction, episode_id=f"trace-{s}-{uuid.uuid4().hex[:6]}")
        with ep:
            while not done and t < limit:
                chunk = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"])
                for a in chunk:
                    before = [o.xy.copy() for o in w.objects]
                    grip = w.grip.copy()
                    held_before = w.held
                    if watch_close and a[3] > 0 and grip[2] < 0.15 and w.held is None:
                        free = [o.xy for i, o in enumerate(w.objects) if w.is_free(i)]
                        d = min(float(np.hypot(*(xy - grip[:2]))) for xy in free) if free else float("nan")
                        events.append(f"close@{t + 1}({d:.3f})")
                        watch_close = False
                    obs, _, term, trunc, info = env.step(np.clip(a, -1, 1).astype(np.float32))
                    t += 1
                    if w.held is not None and held_before is None:
                        grasps += 1
                        d = float(np.hypot(*(before[w.held] - grip[:2])))
                        events.append(f"g{w.held}@{t}({d:.3f})")
                    if held_before is not None and w.held is None:
                        releases += 1
                        o = w.objects[held_before]
                        site = next((st.name for st in w.sites if w.in_site(held_before, st.name)), "-")
                        events.append(f"r{held_before}@{t}({o.xy[0]:.2f},{o.xy[1]:.2f} {site})")
                        if "pnp_count" in info:
                            events.append(f"T{info['pnp_count']}")
                        watch_ready = watch_close = True
                        if after_first_release is None:
                            after_first_release = len(events)
                    near_ready = (
                        np.hypot(w.grip[0] - READY_POSE[0], w.grip[1] - READY_POSE[1]) < 0.05
                        and abs(w.grip[2] - READY_POSE[2]) < 0.1
                    )
                    if watch_ready and near_ready:
                        events.append(f"ready@{t}")
                        watch_ready = False
                    if term or trunc:
                        done = True
                        break
        g = w.grip
        outcome = "success" if info.get("success") else ("partial" if info.get("partial_success") else "none")
        key = f"{outcome}, {grasps} grasps, {releases} releases"
        outcomes[key] = outcomes.get(key, 0) + 1
        if after_first_release is not None:
            # after the first release: ready pose first (Twice: "done", the wrong branch), a close first, or neither
            after = events[after_first_release:]
            nxt = next((e.split("@")[0] for e in after if e.startswith(("ready@", "close@"))), "neither")
            first_next[nxt] = first_next.get(nxt, 0) + 1
        if args.verbose:
            sites = " ".join(f"{st.name}=({st.xy[0]:.2f},{st.xy[1]:.2f})" for st in w.sites)
            print(
                f"seed {args.seed + s} [{sites}]: {outcome} at t={t}; end grip ({g[0]:.2f},{g[1]:.2f},{g[2]:.2f}) "
                f"open {w.opening:.2f}; " + " ".join(events)
            )
print(f"{args.task}, {args.episodes} episodes from seed {args.seed}:")
for k, n in sorted(outcomes.items(), key=lambda kv: -kv[1]):
    print(f"  {n:3d}  {k}")
print("after the first release, first came: " + ", ".join(f"{k} {n}" for k, n in sorted(first_next.items())))
