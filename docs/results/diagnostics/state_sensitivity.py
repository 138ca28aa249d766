"""How much does a served policy's action move when only the state it is sent moves?

Usage: python docs/results/diagnostics/state_sensitivity.py HOST:PORT TASK FRAMES [--seed S] [--delta D]

For FRAMES layouts from seeds S... (default 6000) the scripted expert is rolled a random
number of steps (0–199, so every phase shows up) and the policy is asked for a chunk on that
frame, in a fresh episode each time (the memory holds that frame only), with the state as it is
and with each of x, y, z moved by ±D (default 0.05) while the images stay. Printed: per moved
dimension, the mean over frames and chunk rows of the central difference of each action
dimension, d(action)/d(state), in action units per table unit; beside it the same difference
of the scripted expert's next action when the gripper itself is moved by ±D (a deep copy of
the expert and its env per side), the response of a controller that knows where it is. A
policy that steers by the state comes near the expert's diagonal; one that steers by the
images (which did not move) has ≈ 0 there.
Session 43 asked it after closed-loop state offsets (ready_approach.py, first_grasp.py
--state-offset) moved nothing.
"""
import argparse
import copy
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_sim.expert import ScriptedExpert
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("task")
p.add_argument("frames", type=int)
p.add_argument("--seed", type=int, default=6000)
p.add_argument("--delta", type=float, default=0.05)
args = p.parse_args()
if not 0 < args.delta < 0.5:
    p.error(f"--delta wants a number in (0, 0.5), got {args.delta}")

env = gym.make(f"hamlet_sim/{args.task}-v0")
names = ["x", "y", "z"]
jac = np.zeros((args.frames, 3, 4))  # [frame, moved state dim, action dim]
ref = np.zeros((args.frames, 3, 4))  # the expert's, the gripper itself moved
with PolicyClient(args.server) as client:

    def chunk(obs, instruction, state):
        ep = client.start_episode(instruction, episode_id=f"sens-{uuid.uuid4().hex[:8]}")
        with ep:
            return np.array(ep.act({"table": obs["table"], "wrist": obs["wrist"]}, state))

    for f in range(args.frames):
        seed = args.seed + f
        obs, _ = env.reset(seed=seed)
        expert = ScriptedExpert(env, seed=seed)
        steps = int(np.random.default_rng(seed).integers(0, 200))
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step(expert(obs))
            if term or trunc:
                break
        instruction = env.unwrapped.instruction
        for d in range(3):
            up, down = obs["state"].copy(), obs["state"].copy()
            up[d] += args.delta
            down[d] -= args.delta
            diff = (chunk(obs, instruction, up) - chunk(obs, instruction, down)) / (2 * args.delta)
            jac[f, d] = diff.mean(axis=0)
            moved = []
            for sign in (1, -1):
                e = copy.deepcopy(expert)  # copies the env it reads, too
                e.env.world.grip[d] += sign * args.delta
                moved.append(np.asarray(e(None), dtype=np.float64))
            ref[f, d] = (moved[0] - moved[1]) / (2 * args.delta)

mean, ref_mean = jac.mean(axis=0), ref.mean(axis=0)
print(f"{args.task}, {args.frames} frames from seed {args.seed}, delta {args.delta}: mean d(action)/d(state), policy (expert)")
print("state moved | d(dx) | d(dy) | d(dz) | d(grip)")
for d, n in enumerate(names):
    print(f"{n:11s} | " + " | ".join(f"{v:+.3f} ({r:+.3f})" for v, r in zip(mean[d], ref_mean[d])))
