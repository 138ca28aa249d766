"""Session 31's probe table: reads probe.sh outputs and prints markdown rows.

Usage: python docs/results/session31/table.py LABEL=FILE [LABEL=FILE ...]
Each cell is the held-out MAE from the moment outputs / the mean image token.
"""

from __future__ import annotations

import sys

ROWS = [("object0.x", "cube x"), ("object0.y", "cube y"), ("object1.x", "nearest cup x"),
        ("grip.x", "gripper x"), ("near1.dx", "nearest cup offset dx (open gripper near it)")]


def read(path: str) -> dict[str, tuple[str, str, str]]:
    out = {}
    for line in open(path):
        parts = line.split()
        if len(parts) >= 4 and parts[0] in dict(ROWS):
            out[parts[0]] = (parts[1], parts[2], parts[3])
    return out


def main() -> None:
    columns = [arg.split("=", 1) for arg in sys.argv[1:]]
    tables = [(label, read(path)) for label, path in columns]
    print("| value | spread | " + " | ".join(label for label, _ in tables) + " |")
    print("|---|---:|" + "---:|" * len(tables))
    for key, name in ROWS:
        spread = next((t[key][0] for _, t in tables if key in t), "—")
        cells = [f"{t[key][1]} / {t[key][2]}" if key in t else "—" for _, t in tables]
        print(f"| {name} | {spread} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
