"""Count Cover-and-Stack frames where a carried cup is low and 3-10 cm from the uncovered cube, and what the label does there."""
import sys, glob
import numpy as np, pyarrow.parquet as pq
for d in sys.argv[1:]:
    n_all = n_low = 0; opens = 0; toward = []; speed = []
    for f in sorted(glob.glob(f"{d}/data/chunk-*/*.parquet")):
        t = pq.read_table(f, columns=["observation.state", "observation.environment_state", "action"]).to_pydict()
        st = np.array(t["observation.state"]); env = np.array(t["observation.environment_state"]); act = np.array(t["action"])
        n_all += len(st)
        covered = False
        for s, e, a in zip(st, env, act):
            cube = e[0:2]
            for c in (1, 2):
                cup = e[3 * c:3 * c + 2]
                if e[3 * c + 2] < 0.005 and np.hypot(*(cup - cube)) < 0.03:
                    covered = True
            if covered:
                break
            held = [c for c in (1, 2) if e[3 * c + 2] > 0.005 and np.hypot(*(e[3 * c:3 * c + 2] - s[:2])) < 1e-3]
            if not held:
                continue
            cup = e[3 * held[0]:3 * held[0] + 2]
            dist = np.hypot(*(cube - cup))
            if s[2] < 0.2 and 0.03 < dist < 0.10:
                n_low += 1
                opens += a[3] < 0
                v = a[:2]
                if np.hypot(*v) > 1e-6:
                    toward.append(v @ (cube - cup) / np.hypot(*v) / dist)
                speed.append(np.hypot(*v))
    tw = np.array(toward)
    print(f"{d}: {n_all} frames; carried cup low (z<0.2) 3-10 cm from the uncovered cube: {n_low}; label opens in {opens}; "
          f"xy label toward the cube (cos>0.7) in {(tw > 0.7).sum()}; median |v| {np.median(speed) if speed else 0:.2f}")
