"""Where Swap Cubes' first cube was staged, and whether the third grasp (that cube, from the
auxiliary pad) happened: read from a `trace_events.py ... SwapCubes N --verbose` output.

Usage: python docs/results/session20/swap_staging.py TRACE.txt

Per episode with a staging release: its distance from the auxiliary pad's centre, and its
component along the carry (from the cube's start pad to the auxiliary pad; < 0: short) and
across it. The start pad is the one the second cube is moved to (the blue cube's), so the
along/across split needs the second transfer. Then the third grasp's share, split at 3.5 cm.
"""
import re
import sys

import numpy as np

PAD = r"\(([\d.]+),([\d.]+)\)"
HEAD = re.compile(rf"seed (\d+) \[left={PAD} right={PAD} aux={PAD}\]: (\w+)")
EVENT = re.compile(r"([gr])(\d)@(\d+)\(([^)]*)\)")

along, rows = [], []
for line in open(sys.argv[1]):
    m = HEAD.match(line)
    if not m:
        continue
    pads = {k: np.array([float(m[i]), float(m[i + 1])]) for k, i in (("left", 2), ("right", 4), ("aux", 6))}
    events = EVENT.findall(line)
    releases = [e for e in events if e[0] == "r"]
    if not releases:
        continue
    x, rest = releases[0][3].split(",")
    offset = np.array([float(x), float(rest.split()[0])]) - pads["aux"]
    if len(releases) > 1 and releases[1][3].split()[-1] in ("left", "right"):
        start = pads[releases[1][3].split()[-1]]
        u = (pads["aux"] - start) / np.linalg.norm(pads["aux"] - start)
        along.append(offset @ u)
    second_done = len(releases) > 1 and releases[1][3].split()[-1] in ("left", "right")
    # the third grasp: the staged cube (object 0) grasped again after the second transfer
    third = second_done and any(e[:2] == ("g", "0") for e in events[events.index(releases[1]) + 1:])
    rows.append((np.linalg.norm(offset), second_done, third, m[8]))

a = np.array(along)
print(f"staging releases: {len(rows)}; along the carry (n={len(a)}): median {np.median(a):+.3f}, "
      f"quartiles {np.percentile(a, 25):+.3f} / {np.percentile(a, 75):+.3f}, short in {(a < 0).sum()}")
for lo, hi in ((0.0, 0.035), (0.035, 1.0)):
    sel = [r for r in rows if r[1] and lo <= r[0] < hi]
    print(f"staged {lo:.3f}-{hi:.3f} from the centre, second transfer done: {len(sel)}; third grasp in "
          f"{sum(r[2] for r in sel)}, success in {sum(r[3] == 'success' for r in sel)}")
