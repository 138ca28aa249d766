#!/usr/bin/env python3
"""Combines the evaluation JSONs of reproduce.sh into docs/results/history-tasks.{md,json}.

The table has the form of the paper's Table 1: per task the partial-success and full-success
rates, and the average full success over the three main history tasks (Thrice reported apart,
as the paper's longer-horizon probe).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAIN = ["PickPlaceTwice", "CoverAndStack", "SwapCubes"]
PROBE = "PickPlaceThrice"
PARTIAL = {"PickPlaceTwice": "PnP Once", "CoverAndStack": "Cover Cube", "SwapCubes": "Stage Cube",
           "PickPlaceThrice": "PnP Once"}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--runs", nargs="+", required=True, help="name=Label pairs, in table order")
    ap.add_argument("--note", default="", help="a paragraph (Markdown) printed under the title")
    args = ap.parse_args()

    times = []
    tsv = args.work / "times.tsv"
    if tsv.exists():
        for line in tsv.read_text().splitlines():
            name, secs = line.rsplit("\t", 1)
            times.append({"stage": name, "seconds": int(secs)})

    rows = []
    for pair in args.runs:
        name, label = pair.split("=", 1)
        path = args.work / f"eval-{name}.json"
        if not path.exists():
            continue
        ev = json.loads(path.read_text())
        tasks = {t["task"]: t for t in ev["tasks"]}
        trainer = args.work / name / "trainer_state.json"
        state = json.loads(trainer.read_text()) if trainer.exists() else {}
        rows.append({"name": name, "label": label, "memory_mode": ev.get("memory_mode"),
                     "trials": ev["trials"], "seed": ev["seed"], "tasks": tasks,
                     "average_success": sum(tasks[t]["success_rate"] for t in MAIN if t in tasks) / len(MAIN),
                     "latency_ms": ev.get("latency_ms"), "train_steps": state.get("step")})

    head = "| Method | " + " | ".join(f"{t}: {PARTIAL[t]} | {t}: Success" for t in MAIN) + " | Avg. (3 tasks) | " \
        + f"{PROBE}: {PARTIAL[PROBE]} | {PROBE}: Success |"
    sep = "|" + "---|" * (2 + 2 * len(MAIN) + 2)
    lines = ["# History-dependent tasks (the paper's Table 1, on the tabletop simulator)", ""]
    if args.note:
        lines += [args.note, ""]
    lines += [
             "Success rates in %; each cell is over the number of trials given below, evaluated over gRPC",
             "against `hamlet serve --checkpoint …` with `python -m hamlet_client.eval`.", "", head, sep]
    for r in rows:
        cells = []
        for t in MAIN:
            tr = r["tasks"].get(t)
            cells += [f"{100 * tr['partial_success_rate']:.1f}", f"{100 * tr['success_rate']:.1f}"] if tr else ["–", "–"]
        pr = r["tasks"].get(PROBE)
        probe = [f"{100 * pr['partial_success_rate']:.1f}", f"{100 * pr['success_rate']:.1f}"] if pr else ["–", "–"]
        lines.append(f"| {r['label']} | " + " | ".join(cells) + f" | {100 * r['average_success']:.1f} | " + " | ".join(probe) + " |")
    lines += ["", "| run | memory mode | trials per task | eval seed | training steps | client latency p50 / p99 (ms) |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        lat = r["latency_ms"] or {}
        lines.append(f"| {r['name']} | {r['memory_mode']} | {r['trials']} | {r['seed']} | {r['train_steps']} | "
                     f"{lat.get('p50', float('nan')):.1f} / {lat.get('p99', float('nan')):.1f} |")
    if times:
        lines += ["", "Wall time per stage:", "", "| stage | seconds |", "|---|---|"]
        lines += [f"| {t['stage']} | {t['seconds']} |" for t in times]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    args.out.with_suffix(".json").write_text(json.dumps({"runs": rows, "wall_time": times}, indent=2) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
