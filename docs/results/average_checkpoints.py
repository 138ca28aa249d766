"""The element-wise mean of two checkpoints' weights: how session 16's built-in model was made.

Usage (repository root, the project's venv):
    python docs/results/average_checkpoints.py A B OUT

A and B are checkpoint directories of the same architecture (the same tensor names and
shapes), ideally two fine-tuning runs from one init, the case in which averaging works ("model
soups"). The mean is computed in f32 and stored in f16, like `hamlet model convert --dtype f16`;
OUT gets A's `config.json`, `stats.json` and `tokenizer.json`, so A decides how the result is
served (its `actions_per_call`, its noise scale) and normalized. Both runs must share A's
normalization: every stage after the base keeps its init's `stats.json`, so runs from one init
do; the script refuses two that differ.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file, save_file


def main(a: Path, b: Path, out: Path) -> None:
    for d in (a, b):
        for f in ("model.safetensors", "config.json", "stats.json", "tokenizer.json"):
            if not (d / f).is_file():
                sys.exit(f"{d} is not a checkpoint directory: it has no {f}")
    if (a / "stats.json").read_text() != (b / "stats.json").read_text():
        sys.exit(f"{a}/stats.json and {b}/stats.json differ: the runs were normalized differently")
    wa, wb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    if wa.keys() != wb.keys():
        sys.exit(f"the two checkpoints hold different tensors: {sorted(wa.keys() ^ wb.keys())[:5]} …")
    out.mkdir(parents=True, exist_ok=True)
    mean, differ = {}, 0
    for name, x in wa.items():
        y = wb[name]
        if x.shape != y.shape:
            sys.exit(f"{name}: shape {x.shape} in {a} against {y.shape} in {b}")
        x, y = x.astype(np.float32), y.astype(np.float32)
        differ += int(not np.array_equal(x, y))
        mean[name] = ((x + y) / 2).astype(np.float16)
    save_file(mean, out / "model.safetensors")
    for f in ("config.json", "stats.json", "tokenizer.json"):
        shutil.copy(a / f, out / f)
    print(f"{len(wa)} tensors, {differ} differ; wrote {out}")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*map(Path, sys.argv[1:4]))
