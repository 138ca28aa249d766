"""Pick-and-Place Twice / Thrice traces (trace_events.py --verbose) counted by how each episode
ended: success, the transfers it made (the task's count at its last release), and whether it
went on past the instructed count.

Usage: python3 count_transfers.py N TRACE.txt ...   (N: the instructed transfers, 2 or 3)
"""
import re
import sys
from collections import Counter

need = int(sys.argv[1])
for path in sys.argv[2:]:
    kinds: Counter[str] = Counter()
    for line in open(path):
        if not line.startswith("seed "):
            continue
        outcome = line.split(":")[1].split()[0]
        counts = [int(n) for n in re.findall(r" T(\d+)", line)]
        made = max(counts, default=0)
        if outcome == "success":
            kinds["success"] += 1
        elif made > need:
            kinds[f"went on past {need} transfers"] += 1
        elif made == need:
            kinds[f"{need} transfers, no return"] += 1
        else:
            kinds[f"stopped after {made}"] += 1
    print(path, dict(sorted(kinds.items())))
