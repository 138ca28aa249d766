"""Removes `scene_probe.target` from the stats.json of checkpoints trained with `--memory-probe`
before commit afadf62 (session 25's P3, P10, P30): that build stored the memory probe's target
normalization under the scene probes' name. Serving never reads it (the action and state
normalization are untouched), but average_checkpoints.py compares stats.json byte for byte
and the scene probes carried from the init were not trained against it.

Usage: python docs/results/session25/fix_stats.py CHECKPOINT_DIR [...]
"""

import json
import sys
from pathlib import Path

for d in sys.argv[1:]:
    p = Path(d) / "stats.json"
    stats = json.loads(p.read_text())
    if stats.pop("scene_probe.target", None) is not None:
        p.write_text(json.dumps(stats, indent=2))  # as the trainer writes it: no final newline
        print(f"{p}: removed scene_probe.target")
