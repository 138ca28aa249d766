"""The (weighted) element-wise mean of checkpoints' weights: how the built-in model is made.

Usage (repository root, the project's venv):
    python docs/results/average_checkpoints.py A B [C ...] OUT [--weights 0.5,0.25,0.25]
        [--drop memory_probe.] [--extrapolate]

A, B, ... are checkpoint directories of the same architecture (the same tensor names and
shapes), ideally fine-tuning runs from one init, the case in which averaging works ("model
soups"). Without --weights every checkpoint counts the same. The mean is computed in f32 and
stored in f16, like `hamlet model convert --dtype f16`; OUT gets A's `config.json`,
`stats.json` and `tokenizer.json`, so A decides how the result is served (its
`actions_per_call`, its noise scale) and normalized. All runs must share A's normalization:
every stage after the base keeps its init's `stats.json`, so runs from one init do; the script
refuses ones that differ. `--drop PREFIX` (repeatable) leaves out every tensor whose name starts
with PREFIX, in any checkpoint, before they are compared: training-only read-outs that one run
has and another lacks, e.g. `memory_probe.` of `hamlet train hamlet --memory-probe` (never
served). `--extrapolate` lets weights be negative (they still sum to 1): `SOUP A --weights 2,-1`
takes a two-way mean SOUP = (A + B) / 2 apart again into B, up to f16 rounding (session 45 got
session 44's FS0 back from the built-in model this way), and 1.5,-0.5 steps past a run.

The sum is taken in argument order, each weight applied before adding, so a given command
always writes the same bytes (session 16's two-way mean, `A B OUT`, is reproduced bit for bit).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file, save_file

CHECKPOINT_FILES = ("model.safetensors", "config.json", "stats.json", "tokenizer.json")


class AveragingError(Exception):
    """A reason the checkpoints cannot be averaged, worded for the person who ran the script."""


def parse_weights(text: str | None, count: int, allow_negative: bool = False) -> list[float]:
    if text is None:
        return [1.0 / count] * count
    try:
        weights = [float(w) for w in text.split(",")]
    except ValueError:
        raise AveragingError(f"--weights {text!r}: expected {count} comma-separated numbers") from None
    if len(weights) != count:
        raise AveragingError(f"--weights has {len(weights)} numbers for {count} checkpoints")
    if any(not np.isfinite(w) for w in weights):
        raise AveragingError(f"--weights {text!r}: every weight must be finite")
    if not allow_negative and any(w < 0 for w in weights):
        raise AveragingError(
            f"--weights {text!r}: every weight must be >= 0 (--extrapolate allows negative ones)"
        )
    if abs(sum(weights) - 1.0) > 1e-6:
        raise AveragingError(f"--weights {text!r} sum to {sum(weights)}, expected 1")
    return weights


def average(checkpoints: list[Path], out: Path, weights: list[float], drop: tuple[str, ...] = ()) -> str:
    if len(checkpoints) < 2:
        raise AveragingError(f"averaging needs at least two checkpoints, got {len(checkpoints)}")
    for d in checkpoints:
        for f in CHECKPOINT_FILES:
            if not (d / f).is_file():
                raise AveragingError(f"{d} is not a checkpoint directory: it has no {f}")
    if any(out.resolve() == d.resolve() for d in checkpoints):
        raise AveragingError(f"OUT {out} is one of the checkpoints being averaged: name a new directory")
    first = checkpoints[0]
    for d in checkpoints[1:]:
        if (first / "stats.json").read_text() != (d / "stats.json").read_text():
            raise AveragingError(
                f"{first}/stats.json and {d}/stats.json differ: the runs were normalized differently"
            )
    tensors = [load_file(d / "model.safetensors") for d in checkpoints]
    dropped = 0
    if drop:
        kept = [{k: v for k, v in t.items() if not k.startswith(drop)} for t in tensors]
        dropped = sum(len(t) - len(k) for t, k in zip(tensors, kept))
        tensors = kept
    for d, t in zip(checkpoints[1:], tensors[1:]):
        if t.keys() != tensors[0].keys():
            odd = sorted(t.keys() ^ tensors[0].keys())[:5]
            raise AveragingError(f"{first} and {d} hold different tensors: {odd} …")
    mean, differ = {}, 0
    for name, x in tensors[0].items():
        for d, t in zip(checkpoints[1:], tensors[1:]):
            if t[name].shape != x.shape:
                raise AveragingError(f"{name}: shape {x.shape} in {first} against {t[name].shape} in {d}")
        values = [t[name].astype(np.float32) for t in tensors]
        differ += int(any(not np.array_equal(values[0], v) for v in values[1:]))
        acc = np.float32(weights[0]) * values[0]
        for w, v in zip(weights[1:], values[1:]):
            acc = acc + np.float32(w) * v
        mean[name] = acc.astype(np.float16)
    out.mkdir(parents=True, exist_ok=True)
    save_file(mean, out / "model.safetensors")
    for f in CHECKPOINT_FILES[1:]:
        shutil.copy(first / f, out / f)
    shown = ", ".join(f"{w:g}" for w in weights)
    left_out = f" ({dropped} left out by --drop)" if drop else ""
    return f"{len(mean)} tensors, {differ} differ{left_out}; weights {shown}; wrote {out}"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", type=Path, help="checkpoint directories, then OUT")
    parser.add_argument("--weights", help="comma-separated, one per checkpoint, summing to 1")
    parser.add_argument(
        "--extrapolate",
        action="store_true",
        help="allow negative weights (still summing to 1), e.g. 2,-1 to undo a two-way mean",
    )
    parser.add_argument(
        "--drop", action="append", default=[], metavar="PREFIX", help="leave out tensors whose name starts with PREFIX"
    )
    args = parser.parse_args(argv)
    *checkpoints, out = args.checkpoints
    try:
        weights = parse_weights(args.weights, len(checkpoints), args.extrapolate)
        print(average(checkpoints, out, weights, tuple(args.drop)))
    except AveragingError as err:
        print(f"average_checkpoints: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
