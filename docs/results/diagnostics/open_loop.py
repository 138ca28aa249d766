"""Open-loop error of a served policy on recorded demonstrations, per phase of the motion.

Usage: python docs/results/diagnostics/open_loop.py HOST:PORT DATASET [--episodes N] [--every K]

Replays each episode of a LeRobot dataset written by `python -m hamlet_sim.record` through the
server: one episode per demonstration, a call every K frames (default: the actions one call
returns, GetMetadata's action_horizon, which a client executes whole, as the evaluation runs) with that frame's images and state, so the memory sees what it sees in closed
loop when the policy does exactly what the expert did. Each returned chunk is compared with the
recorded actions of the next K frames.

The frames are grouped by the phase of the recorded state (z < 0.2 is "low", a gripper opening
above 0.9 "open", anything less — closing, or holding an object — "closed") and, per group, the script prints the mean signed error (prediction −
label: a bias that closed loop turns into drift) and the RMSE of dx, dy, dz and the gripper
command, in action units (fractions of the per-step maximum speed). Use demonstrations the
policy was not trained on (record them with a fresh `--seed`) to see generalization; the
training set shows the fit.
"""
import argparse
import io
import json
import uuid
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from PIL import Image

from hamlet_client import PolicyClient

LOW_Z = 0.2
OPEN = 0.9  # the gripper state is the opening, 1 = fully open


def frames(path: Path) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    t = pq.read_table(path).to_pydict()
    images = {
        cam: np.stack([np.asarray(Image.open(io.BytesIO(f["bytes"])).convert("RGB")) for f in t[f"observation.images.{cam}"]])
        for cam in ("table", "wrist")
    }
    return images, np.asarray(t["observation.state"], np.float32), np.asarray(t["action"], np.float32)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("server")
    p.add_argument("dataset", type=Path)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--every", type=int, default=None, help="frames between calls (default: the served chunk length)")
    args = p.parse_args()

    tasks = [json.loads(line)["task"] for line in (args.dataset / "meta/tasks.jsonl").read_text().splitlines() if line]
    files = sorted((args.dataset / "data").glob("chunk-*/episode_*.parquet"))[: args.episodes]
    if not files:
        raise SystemExit(f"{args.dataset}: no data/chunk-*/episode_*.parquet files")
    errors: dict[str, list[np.ndarray]] = {}
    first: dict[str, list[np.ndarray]] = {}
    with PolicyClient(args.server) as client:
        if args.every is None:
            args.every = client.metadata().action_horizon
        for path in files:
            images, state, action = frames(path)
            ep = client.start_episode(tasks[0], episode_id=f"openloop-{path.stem}-{uuid.uuid4().hex[:6]}")
            with ep:
                for t in range(0, len(action), args.every):
                    chunk = ep.act({cam: images[cam][t] for cam in images}, state[t])
                    n = min(len(chunk), args.every, len(action) - t)
                    for j in range(n):
                        s = state[t + j]
                        phase = ("low" if s[2] < LOW_Z else "high") + (", open" if s[3] > OPEN else ", closed")
                        err = chunk[j] - action[t + j]
                        errors.setdefault(phase, []).append(err)
                        if j == 0:
                            first.setdefault(phase, []).append(err)
    print(f"{args.dataset} ({len(files)} episodes, a call every {args.every} frames): prediction - label")
    print(f"{'phase':<14} {'frames':>6}  {'mean dx':>8} {'mean dy':>8} {'mean dz':>8} {'mean grip':>9}  "
          f"{'rmse dx':>7} {'rmse dy':>7} {'rmse dz':>7} {'rmse grip':>9}  {'1st-step rmse dx, dy':>20}")
    for phase in sorted(errors):
        e = np.array(errors[phase])
        f = np.array(first[phase]) if phase in first else np.zeros((0, 4))
        mean, rmse = e.mean(0), np.sqrt((e**2).mean(0))
        frmse = np.sqrt((f**2).mean(0)) if len(f) else np.full(4, np.nan)
        print(f"{phase:<14} {len(e):>6}  " + " ".join(f"{v:+8.3f}" for v in mean[:3]) + f" {mean[3]:+9.3f}  "
              + " ".join(f"{v:7.3f}" for v in rmse[:3]) + f" {rmse[3]:9.3f}  {frmse[0]:9.3f}, {frmse[1]:.3f}")


if __name__ == "__main__":
    main()
