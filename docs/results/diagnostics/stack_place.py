"""Cover-and-Stack, the stack: does a served policy put the second cup on the covering cup, or over where the cube was?

Usage: python docs/results/diagnostics/stack_place.py HOST:PORT EPISODES [--seed 9000] [--expert [--cover-jitter R]]
       python docs/results/diagnostics/stack_place.py --summarize OUTPUT.txt

Closed loop from seeds S..., executing what the server returns, up to the task's step limit.
Per episode, the release that first covers the cube (the covering cup and its offset from the
cube's centre), then the first release of the other cup after it: its offset from the covering
cup and from the cube, and whether it stacked (within world.STACK_TOL of the covering cup).

Every demonstration the built-in model was trained on centres the cover on the cube, so its
data cannot tell the two targets apart; a policy's own covers land off-centre (session 51:
median 0.024), and then they differ. The summary's slope is the least-squares fit, over both
axes, of the stack's offset from the cube on the cover's offset from the cube: 1 means the
second cup follows the covering cup wherever it went down, 0 means it goes over the cube
whatever the cover did (with its standard error from the residuals). It is fitted on the
releases aimed at the stack, within ``AIMED_RADIUS`` of the covering cup: a cup put down
elsewhere (back near where it stood, say) says nothing about which target it was aimed at.

``--expert`` rolls the scripted expert instead of the server (HOST:PORT is then ignored);
with ``--cover-jitter R`` its covers go down off-centre and its stacks follow them (slope 1).
``--summarize F`` prints the summary again from a run's printed episodes (to 0.001).
"""

from __future__ import annotations

import argparse
import contextlib
import re
from typing import Any

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from cover_place import closed_loop
from hamlet_client import PolicyClient
from hamlet_sim.expert import MAX_COVER_JITTER
from hamlet_sim.world import STACK_TOL

#: releases of the second cup farther than this from the covering cup are not aimed at the stack
#: (the policies' misses aimed at it lie within 0.09; the others 0.3–0.6 away)
AIMED_RADIUS = 0.1


def episode(client: PolicyClient | None, env: gym.Env, seed: int, cover_jitter: float = 0.0) -> dict[str, Any]:
    """One closed-loop episode: the cover's offset from the cube, and the stack's offsets from
    the covering cup and from the cube (None where the episode did not get there)."""
    u = env.unwrapped
    out: dict[str, Any] = {"seed": seed, "cover_offset": None, "stack_from_cup": None, "stack_from_cube": None,
                           "stacked": False}
    cover: int | None = None
    held = None  # what the fingers held before the step
    with contextlib.closing(closed_loop(client, env, seed, "stack", cover_jitter=cover_jitter)) as steps:
        for w in steps:
            held_before, held = held, w.held
            if held_before is not None and w.held is None and w.objects[held_before].kind == "cup":
                cube = w.objects[0].xy
                if cover is None and u.covered():
                    cover = held_before
                    out["cover_offset"] = (w.objects[cover].xy - cube).tolist()
                elif cover is not None and held_before != cover:
                    cup = w.objects[held_before].xy
                    out["stack_from_cup"] = (cup - w.objects[cover].xy).tolist()
                    out["stack_from_cube"] = (cup - cube).tolist()
                    out["stacked"] = bool(u.stacked())
                    break
    return out


def slope(rows: list[dict[str, Any]]) -> tuple[float, float, int] | None:
    """The least-squares slope (through the origin, both axes pooled) of the stack's offset from
    the cube on the cover's offset from the cube, its standard error, and the points used (two
    per release aimed at the stack: within AIMED_RADIUS of the covering cup)."""
    pairs = [(r["cover_offset"], r["stack_from_cube"]) for r in rows
             if r["stack_from_cup"] is not None and np.hypot(*r["stack_from_cup"]) <= AIMED_RADIUS]
    if not pairs:
        return None
    b = np.array([p[0] for p in pairs]).ravel()  # cover - cube
    a = np.array([p[1] for p in pairs]).ravel()  # stack - cube
    bb = float(b @ b)
    if bb < 1e-12:
        return None  # every cover centred: no lever to tell the targets apart
    s = float(a @ b) / bb
    dof = max(len(a) - 1, 1)
    se = float(np.sqrt(((a - s * b) ** 2).sum() / dof / bb))
    return s, se, len(a)


def summary(rows: list[dict[str, Any]]) -> list[str]:
    n = len(rows)
    covered = [r for r in rows if r["cover_offset"] is not None]
    stacks = [r for r in covered if r["stack_from_cup"] is not None]
    lines = [f"{n} episodes: covered {len(covered)}, of which released the other cup {len(stacks)}, "
             f"stacked {sum(r['stacked'] for r in stacks)} (STACK_TOL {STACK_TOL})"]
    if covered:
        cd = np.hypot(*np.array([r["cover_offset"] for r in covered]).T)
        lines.append(f"cover distance from the cube: median {np.median(cd):.3f}")
    if stacks:
        to_cup = np.hypot(*np.array([r["stack_from_cup"] for r in stacks]).T)
        to_cube = np.hypot(*np.array([r["stack_from_cube"] for r in stacks]).T)
        q = np.percentile(to_cup, [25, 50, 75])
        lines.append(f"second release from the covering cup: quartiles {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f}; "
                     f"from the cube: median {np.median(to_cube):.3f}; nearer the cube than the cup in "
                     f"{int((to_cube < to_cup).sum())} of {len(stacks)}")
        aimed = to_cup <= AIMED_RADIUS
        off = np.array([r["stack_from_cup"] for r in stacks])[aimed]
        lines.append(f"{int(aimed.sum())} of them within {AIMED_RADIUS} of the covering cup (aimed at the stack); "
                     f"within STACK_TOL of it {int((to_cup[aimed] <= STACK_TOL).sum())} (to the printed 0.001)")
        lines.append(f"offset (second cup - covering cup) of the aimed ones: mean dx {off[:, 0].mean():+.3f}, dy {off[:, 1].mean():+.3f}, "
                     f"std {off[:, 0].std():.3f}, {off[:, 1].std():.3f}")
    fit = slope(rows)
    if fit is not None:
        lines.append(f"slope of (stack - cube) on (cover - cube), both axes: {fit[0]:+.2f} ± {fit[1]:.2f} over {fit[2]} "
                     "points (1: follows the covering cup, 0: goes over the cube)")
    return lines


EPISODE_LINE = re.compile(r"^seed (\d+): cover - cube (\S+|\(.*?\)), second cup - covering cup (\S+|\(.*?\)), "
                          r"- cube (\S+|\(.*?\)), stacked (True|False)$")


def parse(lines: list[str]) -> list[dict[str, Any]]:
    """The rows of a run's printed episode lines (the summary lines are skipped)."""
    def point(text: str) -> list[float] | None:
        return None if text == "-" else [float(v) for v in text.strip("()").split(",")]

    rows = []
    for line in lines:
        m = EPISODE_LINE.match(line.strip())
        if m:
            rows.append({"seed": int(m[1]), "cover_offset": point(m[2]), "stack_from_cup": point(m[3]),
                         "stack_from_cube": point(m[4]), "stacked": m[5] == "True"})
    return rows


def format_row(r: dict[str, Any]) -> str:
    def fmt(v: list[float] | None) -> str:
        return "-" if v is None else "({:+.3f}, {:+.3f})".format(*v)

    return (f"seed {r['seed']}: cover - cube {fmt(r['cover_offset'])}, second cup - covering cup "
            f"{fmt(r['stack_from_cup'])}, - cube {fmt(r['stack_from_cube'])}, stacked {r['stacked']}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("server", nargs="?")
    p.add_argument("episodes", type=int, nargs="?")
    p.add_argument("--summarize", metavar="F", help="print the summary of a run's output file F instead")
    p.add_argument("--seed", type=int, default=9000)
    p.add_argument("--expert", action="store_true", help="roll the scripted expert instead of the server")
    p.add_argument("--cover-jitter", type=float, default=0.0, metavar="R",
                   help="with --expert: its covers go down up to R per axis off the cube's centre")
    args = p.parse_args()
    if args.summarize:
        with open(args.summarize) as f:
            rows = parse(f.readlines())
        if not rows:
            p.error(f"{args.summarize}: no episode lines (expected lines like 'seed 9000: cover - cube ...')")
        print("\n".join(summary(rows)))
        return
    if args.server is None or args.episodes is None:
        p.error("HOST:PORT and EPISODES are required (or --summarize F)")
    if args.episodes < 1:
        p.error("EPISODES must be at least 1")
    if not 0.0 <= args.cover_jitter <= MAX_COVER_JITTER:
        p.error(f"--cover-jitter must be in [0, {MAX_COVER_JITTER}] (the cup must still cover the cube)")
    if args.cover_jitter and not args.expert:
        p.error("--cover-jitter is the expert's; it needs --expert")
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    rows = []
    with contextlib.nullcontext(None) if args.expert else PolicyClient(args.server) as client:
        for s in range(args.episodes):
            r = episode(client, env, args.seed + s, args.cover_jitter)
            rows.append(r)
            print(format_row(r), flush=True)
    print("\n".join(summary(rows)))


if __name__ == "__main__":
    main()
