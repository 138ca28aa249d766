"""Session 51: a policy's weights with its backbone (every `backbone.*` tensor: the vision tower,
the connector, the language model, the moment tokens) taken from another checkpoint, as f16.
Does the built-in model's memory and action head still work on the backbone after a third scene
schedule, untrained on its features?

Usage (repository root, the project's venv):
    python docs/results/session51/swap_backbone.py POLICY BACKBONE OUT

OUT gets POLICY's config, statistics and tokenizer; the two must share the backbone's shapes.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file, save_file


def main() -> None:
    if len(sys.argv) != 4:
        sys.exit("usage: swap_backbone.py POLICY BACKBONE OUT (checkpoint directories)")
    policy, backbone, out = (Path(a) for a in sys.argv[1:4])
    weights = load_file(str(policy / "model.safetensors"))
    donor = load_file(str(backbone / "model.safetensors"))
    swapped = 0
    for name in weights:
        if name.startswith("backbone."):
            if donor.get(name) is None or donor[name].shape != weights[name].shape:
                sys.exit(f"{backbone}: no tensor {name} of shape {weights[name].shape}")
            weights[name] = donor[name]
            swapped += 1
    out.mkdir(parents=True, exist_ok=True)
    save_file({k: v.astype(np.float16) for k, v in weights.items()}, str(out / "model.safetensors"))
    for f in ("config.json", "stats.json", "tokenizer.json"):
        shutil.copy(policy / f, out / f)
    print(f"{swapped} backbone tensors from {backbone}; wrote {out}")


if __name__ == "__main__":
    main()
