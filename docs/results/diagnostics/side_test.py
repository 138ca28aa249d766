"""Does a served policy's first chunk depend, on average, on which side the first object is?

Usage: python docs/results/diagnostics/side_test.py HOST:PORT [TASK]

16 layouts (seeds 40000-40015); for each, 8 first calls from the ready pose with fresh episode
ids (fresh flow-matching noise); prints the mean first-chunk dx for layouts with the first
object left / right of centre, the spread between noise draws, and the correlation of the
object's x with the layout's mean dx. Averaging the draws removes the sampling noise that makes
a single-draw probe (`python -m hamlet_client.probe`) vary between runs. The expert's mean dx is
about -0.35 (left) and +0.35 (right).
"""

from __future__ import annotations

import sys
import uuid

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the environments)
from hamlet_client import PolicyClient


def main() -> None:
    addr = sys.argv[1]
    task = sys.argv[2] if len(sys.argv) > 2 else "PickPlaceTwice"
    env = gym.make(f"hamlet_sim/{task}-v0")
    rows = []
    with PolicyClient(addr) as client:
        for s in range(16):
            obs, _ = env.reset(seed=40000 + s)
            x = float(env.unwrapped.world.objects[0].xy[0])
            dxs = []
            for k in range(8):
                episode = client.start_episode(env.unwrapped.instruction, episode_id=f"side-{s}-{k}-{uuid.uuid4().hex[:6]}")
                with episode:
                    chunk = np.asarray(episode.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]))
                dxs.append(chunk[:, 0].mean())
            rows.append((x, float(np.mean(dxs)), float(np.std(dxs))))
    r = np.array(rows)
    left, right = r[r[:, 0] < 0.5], r[r[:, 0] >= 0.5]
    print(
        f"{task}: mean dx, object left {left[:, 1].mean():+.3f} (n={len(left)}), right {right[:, 1].mean():+.3f} "
        f"(n={len(right)}); spread between draws {r[:, 2].mean():.3f}; corr(x, mean dx) {np.corrcoef(r[:, 0], r[:, 1])[0, 1]:+.2f}"
    )


if __name__ == "__main__":
    main()
