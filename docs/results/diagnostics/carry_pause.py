"""Cover-and-Stack, the first carry: does a served policy stop short of the cube, where the stand-off demonstrations wait?

Usage: python docs/results/diagnostics/carry_pause.py HOST:PORT EPISODES [--seed 9000] [--expert] [--standoff D] [--trace]

Closed loop from seeds S..., executing what the server returns, up to the task's step limit.
Per episode, during the first carry (from the first cup grasp to its release, while the gripper
is above ``HIGH_Z``), the spells of at least ``MIN_STILL`` consecutive steps in which the
gripper moved less than ``STILL`` per step (in x, y and z: the lift and the descent are not
still), and how far from the cube each spell was.

`hamlet_sim.record --standoff D` (session 53) demonstrates a carry that stops D short of the
cube and waits there 2–4 steps, in view of it, before the last move. This tells whether a
policy trained on it does the same: the summary counts the episodes with a spell within
``BAND`` of the stand-off. The scripted expert with a stand-off stops in it in every episode
whose carry is longer than the stand-off; without one it does not stop during the carry.
``--expert`` rolls the scripted expert instead of the server (HOST:PORT is then ignored).
``--trace`` also prints each carry's steps above ``HIGH_Z`` as distance-from-the-cube:step-length.
"""

from __future__ import annotations

import argparse
import contextlib
from typing import Any

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from cover_place import closed_loop
from hamlet_client import PolicyClient
from hamlet_sim.expert import MAX_STANDOFF

#: a spell: at least MIN_STILL steps each moving the gripper less than STILL (x, y, z), above HIGH_Z
STILL, MIN_STILL, HIGH_Z = 0.004, 2, 0.25
#: a spell this close to the stand-off (either side) counts as stopping there
BAND = 0.05


def episode(client: PolicyClient | None, env: gym.Env, seed: int, standoff: float = 0.0) -> dict[str, Any]:
    """One closed-loop episode: the cube distances of the first carry's still spells (the spell's
    first step), the carry's length in steps (None: no cup was grasped) and its trace above
    HIGH_Z: (distance from the cube, how far the gripper moved) per step."""
    out: dict[str, Any] = {"seed": seed, "spells": [], "carry_steps": None, "trace": []}
    cup: int | None = None
    run, prev = 0, None  # the current spell's length, the gripper's last position
    with contextlib.closing(closed_loop(client, env, seed, "pause", standoff=standoff)) as steps:
        for w in steps:
            if cup is None and w.held is not None and w.objects[w.held].kind == "cup":
                cup, out["carry_steps"] = w.held, 0
            if cup is None:
                continue
            if w.held != cup:
                break  # released: the first carry is over
            out["carry_steps"] += 1
            grip = w.grip.copy()
            to_cube = float(np.hypot(*(grip[:2] - w.objects[0].xy)))
            moved = None if prev is None else float(np.linalg.norm(grip - prev))
            if moved is not None and grip[2] > HIGH_Z:
                out["trace"].append((to_cube, moved))
            run = run + 1 if moved is not None and grip[2] > HIGH_Z and moved < STILL else 0
            if run == MIN_STILL:
                out["spells"].append(to_cube)
            prev = grip
    return out


def summary(rows: list[dict[str, Any]], standoff: float) -> list[str]:
    carried = [r for r in rows if r["carry_steps"] is not None]
    stopped = [r for r in carried if r["spells"]]
    at = [r for r in carried if any(abs(d - standoff) <= BAND for d in r["spells"])]
    lines = [f"{len(rows)} episodes: a cup carried in {len(carried)}; held still in the carry (≥ {MIN_STILL} steps "
             f"moving under {STILL}, above z {HIGH_Z}) in {len(stopped)}; within {BAND} of the stand-off "
             f"{standoff} in {len(at)}"]
    if stopped:
        d = np.array([x for r in stopped for x in r["spells"]])
        q = np.percentile(d, [25, 50, 75])
        lines.append(f"still spells' distance from the cube: quartiles {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f} over {len(d)} spells")
    if carried:
        lines.append(f"carry length (grasp to release or episode end): median {np.median([r['carry_steps'] for r in carried]):.0f} steps")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("server")
    p.add_argument("episodes", type=int)
    p.add_argument("--seed", type=int, default=9000)
    p.add_argument("--expert", action="store_true", help="roll the scripted expert instead of the server")
    p.add_argument("--standoff", type=float, default=0.15, metavar="D",
                   help="the stand-off the summary looks for (default 0.15, record_so.sh's); with --expert "
                   "its carries stop there (pass 0 for the plain expert)")
    p.add_argument("--trace", action="store_true",
                   help="also print each carry's steps above z 0.25 as distance-from-the-cube:step-length")
    args = p.parse_args()
    if args.episodes < 1:
        p.error("EPISODES must be at least 1")
    if not 0.0 <= args.standoff <= MAX_STANDOFF:
        p.error(f"--standoff must be in [0, {MAX_STANDOFF}]")
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    rows = []
    with contextlib.nullcontext(None) if args.expert else PolicyClient(args.server) as client:
        for s in range(args.episodes):
            r = episode(client, env, args.seed + s, args.standoff if args.expert else 0.0)
            rows.append(r)
            spells = ", ".join(f"{d:.3f}" for d in r["spells"]) or "-"
            print(f"seed {r['seed']}: carry {r['carry_steps'] if r['carry_steps'] is not None else '-'} steps, "
                  f"still at {spells} from the cube", flush=True)
            if args.trace:
                print("  " + " ".join(f"{d:.2f}:{m:.3f}" for d, m in r["trace"]), flush=True)
    print("\n".join(summary(rows, args.standoff)))


if __name__ == "__main__":
    main()
