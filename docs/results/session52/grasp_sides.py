"""Session 52: where the first cup grasps are lost, from saved diagnostic outputs (no server).

Usage: python docs/results/session52/grasp_sides.py [--cover-place runs/s19/cp-NAME.txt ...]
           [--grasp-path runs/s52/gp-NAME.txt ...] [--wrist]

--cover-place: per cover_place.py output, the episodes that grasp no cup, split by where the cup
to take stands (x >= 0.55, the right of the table, or not), against how many layouts stand there.
--grasp-path: per grasp_path.py output, the gripper's offset from the cup to take at the first
printed step below z 0.1: how many lie at -x and at +y of it, and the median.
--wrist: the share of the wrist camera's view that is the cup (red) with the gripper at z 0 and
0.06, centred on the cup to take of seed 9000 and 0.03 / 0.06 beside it.
"""

from __future__ import annotations

import argparse
import re

import numpy as np

import hamlet_sim

RIGHT = 0.55  # cups at x >= RIGHT stand on the right of the table
SEED = re.compile(r"^seed (\d+): ")
LOST = re.compile(r"^seed (\d+): grasped no cup")
STEP = re.compile(r"^\s+t\s+\d+: grip \([\d.]+, [\d.]+, ([\d.]+)\).*cup to take \(([-+\d.]+), ([-+\d.]+)\)")


def cup_to_take(env, seed: int) -> np.ndarray:
    env.reset(seed=seed)
    u = env.unwrapped
    return u.world.objects[u.progress["nearest"]].xy.copy()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cover-place", nargs="*", default=[], metavar="F")
    p.add_argument("--grasp-path", nargs="*", default=[], metavar="F")
    p.add_argument("--wrist", action="store_true")
    args = p.parse_args()
    env = hamlet_sim.make("CoverAndStack")
    for f in args.cover_place:
        lines = open(f).read().splitlines()
        seeds = [int(m[1]) for line in lines if (m := SEED.match(line))]
        lost = {int(m[1]) for line in lines if (m := LOST.match(line))}
        if not seeds:
            p.error(f"{f}: no episode lines (expected cover_place.py's 'seed N: grasped ...')")
        right = {s for s in seeds if cup_to_take(env, s)[0] >= RIGHT}
        print(f"{f}: lost {len(lost & right)} of {len(right)} layouts with the cup at x >= {RIGHT}, "
              f"{len(lost - right)} of {len(seeds) - len(right)} elsewhere")
    for f in args.grasp_path:
        offsets, first = [], False
        for line in open(f):
            if SEED.match(line):
                first = True
            elif first and (m := STEP.match(line)) and float(m[1]) < 0.1:
                offsets.append((float(m[2]), float(m[3])))
                first = False
        o = np.array(offsets)
        if not len(o):
            p.error(f"{f}: no steps below z 0.1 (expected grasp_path.py's output)")
        print(f"{f}: {len(o)} episodes; first step below z 0.1 at -x of the cup in {(o[:, 0] < 0).sum()}, "
              f"+y in {(o[:, 1] > 0).sum()}; median offset ({np.median(o[:, 0]):+.3f}, {np.median(o[:, 1]):+.3f})")
    if args.wrist:
        cup = cup_to_take(env, 9000)
        w = env.unwrapped.world
        for z in (0.0, 0.06):
            for off in ((0.0, 0.0), (-0.03, 0.03), (-0.06, 0.026)):
                w.grip[:] = [cup[0] + off[0], cup[1] + off[1], z]
                img = w.render_wrist().astype(int)
                red = ((img[..., 0] > img[..., 1] + 40) & (img[..., 0] > img[..., 2] + 40)).mean()
                print(f"wrist view at z {z:.2f}, gripper - cup {off}: {red:.0%} cup")


if __name__ == "__main__":
    main()
