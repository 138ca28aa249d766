"""One line per evaluated policy: partial (full) success per task, the average full success over
the issue's three tasks (Twice, Cover-and-Stack, Swap Cubes) and over all four (with Thrice),
read from runs/s19/eval-<NAME>-<TASK>-<SEED>.json.

Usage: python3 summary4.py NAME [NAME …] --seed S
"""

import argparse
import json
from pathlib import Path

THREE = ("PickPlaceTwice", "CoverAndStack", "SwapCubes")
ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+")
    p.add_argument("--seed", type=int, required=True)
    args = p.parse_args()
    print("| policy, seed | PnP Twice | Cover-and-Stack | Swap Cubes | PnP Thrice | avg. full (3) | avg. full (4) |")
    for name in args.names:
        cells, full = [], {}
        for task in (*THREE, "PickPlaceThrice"):
            path = ROOT / f"runs/s19/eval-{name}-{task}-{args.seed}.json"
            if not path.exists():
                cells.append("—")
                continue
            r = json.loads(path.read_text())
            cells.append(f"{100 * r['partial_success_rate']:.0f} ({100 * r['success_rate']:.0f})")
            full[task] = 100 * r["success_rate"]
        three = f"{sum(full[t] for t in THREE) / 3:.1f}" if all(t in full for t in THREE) else "—"
        four = f"{sum(full.values()) / 4:.1f}" if len(full) == 4 else "—"
        print(f"| `{name}`, {args.seed} | " + " | ".join(cells) + f" | {three} | {four} |")


if __name__ == "__main__":
    main()
