"""Copy DONOR's backbone.* tensors into a copy of HOST (config, stats, tokenizer and every other
tensor HOST's): usage graft_backbone.py HOST DONOR OUT."""
import shutil, sys
from pathlib import Path
import numpy as np
from safetensors.numpy import load_file, save_file
host, donor, out = map(Path, sys.argv[1:4])
shutil.copytree(host, out, ignore=shutil.ignore_patterns("step-*", "optimizer.safetensors", "trainer_state.json"))
h, d = load_file(host / "model.safetensors"), load_file(donor / "model.safetensors")
n = 0
for k in h:
    if k.startswith("backbone."):
        assert d[k].shape == h[k].shape, k
        h[k] = d[k].astype(h[k].dtype); n += 1
save_file(h, out / "model.safetensors")
print(f"grafted {n} backbone tensors of {donor} into {out}")
