"""One Cover-and-Stack episode of a served policy, printed step by step while a cup is held.

Usage: python docs/results/session27/carry_trace.py HOST:PORT SEED

Per step: the call's action index (0 = a new call), the gripper pose, the cube's offset from the
gripper (where the cup would land if let go there) and the executed action. Session 27 used it
on the built-in model at seed 9036 to see where a carry's miss arises (the aim or the descent).
"""

from __future__ import annotations

import sys

import numpy as np

from hamlet_client import PolicyClient
from hamlet_sim import make


def main() -> None:
    target, seed = sys.argv[1], int(sys.argv[2])
    env = make("CoverAndStack")
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    w = u.world
    client = PolicyClient(target)
    ep = client.start_episode(u.instruction)
    t, done, carried = 0, False, 0
    try:
        while not done:
            for j, a in enumerate(np.asarray(ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]),
                                             dtype=np.float32)):
                if w.held is not None and w.objects[w.held].kind == "cup":
                    carried += 1
                    cube = next(o for o in w.objects if o.kind == "cube")
                    d = cube.xy - w.grip[:2]
                    print(f"t={t:3d} action {j}  grip=({w.grip[0]:.3f}, {w.grip[1]:.3f}, {w.grip[2]:.3f})  "
                          f"cube - grip=({d[0]:+.3f}, {d[1]:+.3f})  action={np.round(a, 2)}")
                obs, _, term, trunc, _ = env.step(np.clip(a, -1.0, 1.0))
                t += 1
                done = term or trunc
                if done:
                    break
            if carried > 5 and w.held is None:
                break  # the first carry of a cup has ended
    finally:
        ep.end()
        client.close()


if __name__ == "__main__":
    main()
