"""Does a served policy read the instruction where only the instruction tells the tasks apart?

Usage: python docs/results/diagnostics/instruction_swap.py HOST:PORT EPISODES [--seed S]

Pick-and-Place Twice and Thrice share everything but the instruction, and after the second
transfer they part: Twice returns to the ready pose, Thrice picks the cube up again. This
drives Pick-and-Place Twice episodes with the reactive expert (so every call sees the states a
correct run goes through) and, at every call, asks two episodes of the policy for a chunk from
the same observation: one told the Twice instruction, one told the Thrice instruction (each
keeps its own memory of the same frames). Per phase (transfers done: 0, 1, 2) it prints the
mean (dx, dy, dz) over each answer's first actions (8, or all of them where the server returns
fewer per call, as the built-in model's 4), the expert's over the same steps, the cosine of each
with the expert's, and how far apart the two answers are. A policy that ignores the instruction
gives the two the same numbers after the second transfer too, where the expert (Twice) heads
for the ready pose.
"""
import argparse
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_sim.envs import PickPlaceThriceEnv, PickPlaceTwiceEnv
from hamlet_sim.reactive import ReactiveExpert
from hamlet_client import PolicyClient

p = argparse.ArgumentParser()
p.add_argument("server")
p.add_argument("episodes", type=int)
p.add_argument("--seed", type=int, default=6000)
p.add_argument("--correct-radius", type=float, default=0.12)
args = p.parse_args()

HEAD = 8  # at most this many actions of each answer compared (the expert's next ones are what it does)
env = gym.make("hamlet_sim/PickPlaceTwice-v0")
instructions = {"twice": PickPlaceTwiceEnv.instruction, "thrice": PickPlaceThriceEnv.instruction}
rows: dict[int, dict[str, list]] = {}
heads_seen: set[int] = set()  # actions compared per call (HEAD, or the server's K if fewer)


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    n = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(a @ b) / n if n > 1e-9 else 0.0


with PolicyClient(args.server) as client:
    for s in range(args.episodes):
        obs, info = env.reset(seed=args.seed + s)
        u = env.unwrapped
        expert = ReactiveExpert(env, seed=args.seed + s, correct_radius=args.correct_radius)
        tag = uuid.uuid4().hex[:6]
        eps = {k: client.start_episode(v, episode_id=f"instr-{k}-{s}-{tag}") for k, v in instructions.items()}
        done = False
        try:
            while not done:
                phase = int(u.progress["pnp_count"])
                chunks = {
                    k: np.asarray(ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]))
                    for k, ep in eps.items()
                }
                steps = len(chunks["twice"])
                # a server that returns fewer actions per call than HEAD (--actions-per-call K)
                # is compared over its K: skipping such calls would leave every phase empty
                head = min(HEAD, steps)
                heads_seen.add(head)
                taken = []
                for _ in range(steps):
                    a = expert(obs)
                    taken.append(a)
                    obs, _, terminated, truncated, info = env.step(a)
                    done = terminated or truncated
                    if done:
                        break
                if len(taken) < head:
                    continue
                r = rows.setdefault(phase, {"twice": [], "thrice": [], "expert": [], "gap": []})
                r["expert"].append(np.mean(np.asarray(taken[:head])[:, :3], axis=0))
                for k in instructions:
                    r[k].append(np.mean(chunks[k][:head, :3], axis=0))
                r["gap"].append(float(np.abs(chunks["twice"][:head] - chunks["thrice"][:head]).mean()))
        finally:
            for ep in eps.values():
                ep.end()

if not rows:
    raise SystemExit("no call could be compared: every episode ended before a call's actions were taken")
compared = "/".join(str(h) for h in sorted(heads_seen))
print(f"PickPlaceTwice driven by the reactive expert, {args.episodes} episodes from seed {args.seed}")
print(f"phase = transfers done at the call; vectors = mean (dx, dy, dz) of the first {compared} actions of each call")
print(f"{'phase':>5} {'calls':>5} | {'expert':>20} | {'told twice':>20} cos | {'told thrice':>20} cos | |twice-thrice|")
for phase in sorted(rows):
    r = rows[phase]
    e = np.asarray(r["expert"])
    line = f"{phase:>5} {len(e):>5} | {np.array2string(e.mean(0), precision=2):>20} |"
    for k in instructions:
        v = np.asarray(r[k])
        cos = np.mean([cosine(a, b) for a, b in zip(v, e)])
        line += f" {np.array2string(v.mean(0), precision=2):>20} {cos:+.2f} |"
    line += f" {np.mean(r['gap']):.3f}"
    print(line)
