"""The session-36 screen as a markdown table: one row per (run, step), partial success with full
success in parentheses per task, and the average full success over the three tasks, read from
the per-task evaluation files runs/s19/eval-<RUN><STEP>-<TASK>-<SEED>.json.

Usage: python3 summary.py [RUN:STEP …] [--seed S]   (default: LS and LSE at 6000 and 8000)
"""

import argparse
import json
from pathlib import Path

TASKS = ("PickPlaceTwice", "CoverAndStack", "SwapCubes")
ROOT = Path(__file__).resolve().parents[3]


def row(run: str, step: str, seed: int) -> str:
    cells, full = [], []
    for task in TASKS:
        path = ROOT / f"runs/s19/eval-{run}{step}-{task}-{seed}.json"
        if not path.exists():
            cells.append("—")
            continue
        r = json.loads(path.read_text())
        cells.append(f"{100 * r['partial_success_rate']:.0f} ({100 * r['success_rate']:.0f})")
        full.append(100 * r["success_rate"])
    avg = f"{sum(full) / len(full):.1f}" if len(full) == len(TASKS) else "—"
    return f"| `{run}` step {step} | " + " | ".join(cells) + f" | {avg} |"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoints", nargs="*", default=["LS:6000", "LS:8000", "LSE:6000", "LSE:8000"])
    p.add_argument("--seed", type=int, default=5000)
    a = p.parse_args()
    print("| checkpoint | PnP Twice | Cover-and-Stack | Swap Cubes | avg. full |")
    print("|---|---|---|---|---:|")
    for c in a.checkpoints:
        run, step = c.split(":")
        print(row(run, step, a.seed))


if __name__ == "__main__":
    main()
