"""How much of a served policy's success comes from its history? The same weights, blinded.

Usage: python docs/results/diagnostics/no_history.py HOST:PORT TASK TRIALS [--seed S]

Runs TRIALS episodes of TASK (seeds S, S+1, …) the way ``python -m hamlet_client.eval`` does,
except that every call opens a new episode on the server and ends it after one step. The
memory is then seeded with the current observation at every call, exactly as at an episode
start (what a HAMLET model was trained on for its first frames), so the policy sees no past
at all. The difference from a normal evaluation on the same seeds is what the history adds;
it is an ablation of one model, not a separately trained single-frame baseline.
Prints full and partial success, and writes nothing.
"""
import argparse
import uuid

import numpy as np

import hamlet_sim
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task", choices=list(hamlet_sim.TASKS))
p.add_argument("trials", type=int)
p.add_argument("--seed", type=int, default=5000)
args = p.parse_args()

full = partial = 0
with PolicyClient(args.server, timeout=60) as client:
    meta = client.metadata()
    cameras = meta.camera_names
    for i in range(args.trials):
        env = hamlet_sim.make(args.task)
        obs, info = env.reset(seed=args.seed + i)
        instruction = env.unwrapped.instruction
        low, high = env.action_space.low, env.action_space.high
        done, success, part = False, False, bool(info.get("partial_success", False))
        while not done:
            with client.start_episode(instruction, episode_id=f"blind-{uuid.uuid4().hex}") as ep:
                chunk = ep.act({c: obs[c] for c in cameras}, obs["state"])
            for action in chunk:
                obs, _r, terminated, truncated, info = env.step(np.clip(action, low, high).astype(np.float32))
                part = part or bool(info.get("partial_success", False))
                success = bool(info.get("success", False))
                if terminated or truncated:
                    done = True
                    break
        env.close()
        full += success
        partial += part or success
print(
    f"{args.task}, {args.trials} trials from seed {args.seed}, no history "
    f"({meta.action_horizon} actions per call): success {100 * full / args.trials:.1f} %, "
    f"partial {100 * partial / args.trials:.1f} %"
)
