"""Render a rollout to an animated GIF: both camera views side by side, upscaled, with a caption.

    python -m hamlet_sim.render --task SwapCubes --seed 0 --out swap.gif
    python -m hamlet_sim.render --task SwapCubes --seed 0 --out swap.gif --policy localhost:50051

Without ``--policy`` the scripted expert acts. With ``--policy HOST:PORT`` a policy served by
``hamlet serve`` acts: each call returns a chunk of actions (``[16, 4]`` for the default model),
all of which are executed before the next call, until the episode ends (``hamlet_client`` is
imported only then).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np
from PIL import Image, ImageDraw

from . import TASKS, frame, make, make_expert, task_name

CAPTION_H = 14


def caption(img: np.ndarray, text: str) -> np.ndarray:
    """``img`` with a black strip below it carrying ``text``."""
    h, w, _ = img.shape
    canvas = Image.new("RGB", (w, h + CAPTION_H), (0, 0, 0))
    canvas.paste(Image.fromarray(img), (0, 0))
    ImageDraw.Draw(canvas).text((4, h + 1), text, fill=(255, 255, 255))
    return np.asarray(canvas)


def _status(t: int, info: dict[str, Any]) -> str:
    s = f"t={t:3d}  partial={'yes' if info['partial_success'] else 'no '}  success={'yes' if info['success'] else 'no'}"
    if "pnp_count" in info:
        s += f"  pnp={info['pnp_count']}"
    return s


def expert_rollout(env: Any, seed: int) -> Iterator[tuple[dict[str, np.ndarray], dict[str, Any]]]:
    """Yield ``(obs, info)`` from reset to the end of an expert episode."""
    obs, info = env.reset(seed=seed)
    expert = make_expert(env, seed=seed)
    yield obs, info
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(expert(obs))
        done = terminated or truncated
        yield obs, info


def policy_rollout(env: Any, seed: int, target: str) -> Iterator[tuple[dict[str, np.ndarray], dict[str, Any]]]:
    """Yield ``(obs, info)`` of an episode acted by the policy served at ``target``."""
    from hamlet_client import PolicyClient  # lazy: the simulator itself needs no gRPC

    client = PolicyClient(target)
    obs, info = env.reset(seed=seed)
    yield obs, info
    ep = client.start_episode(env.unwrapped.instruction)
    try:
        done = False
        while not done:
            actions = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"])
            for a in np.asarray(actions, dtype=np.float32):
                obs, _, terminated, truncated, info = env.step(np.clip(a, -1.0, 1.0))
                done = terminated or truncated
                yield obs, info
                if done:
                    break
    finally:
        ep.end()
        client.close()


def render_gif(
    frames: Iterator[tuple[dict[str, np.ndarray], dict[str, Any]]],
    out: str | Path,
    *,
    scale: int = 4,
    fps: int = 10,
    stride: int = 1,
    on_frame: Callable[[int, dict[str, Any]], None] | None = None,
) -> int:
    """Write the rollout ``frames`` as a GIF; returns the number of steps rendered."""
    images: list[Image.Image] = []
    t = -1
    for t, (obs, info) in enumerate(frames):
        if on_frame is not None:
            on_frame(t, info)
        if t % stride == 0 or info["success"]:
            images.append(Image.fromarray(caption(frame(obs, scale), _status(t, info))))
    if not images:
        raise ValueError("no frames to render")
    duration = int(round(1000 * stride / fps))
    durations = [duration] * (len(images) - 1) + [1500]  # hold the last frame
    images[0].save(out, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=False)
    return t


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m hamlet_sim.render", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True, help=f"task name or env id: {', '.join(TASKS)}")
    p.add_argument("--seed", type=int, default=0, help="layout seed (and expert seed)")
    p.add_argument("--out", required=True, help="output .gif path")
    p.add_argument("--policy", metavar="HOST:PORT", help="roll out the policy served there instead of the expert")
    p.add_argument("--scale", type=int, default=4, help="upscaling factor of the 64×64 views (default 4)")
    p.add_argument("--stride", type=int, default=1, help="keep every n-th frame (default 1)")
    p.add_argument("--step-limit", type=int, help="override the task's step limit")
    args = p.parse_args(argv)
    try:
        name = task_name(args.task)
    except ValueError as e:
        p.error(str(e))
    kwargs = {"step_limit": args.step_limit} if args.step_limit else {}
    env = make(name, **kwargs)
    fps = int(env.metadata.get("render_fps", 10))
    last: dict[str, Any] = {}

    def keep(_t: int, info: dict[str, Any]) -> None:
        last.update(info)

    rollout = policy_rollout(env, args.seed, args.policy) if args.policy else expert_rollout(env, args.seed)
    steps = render_gif(rollout, args.out, scale=max(1, args.scale), fps=fps, stride=max(1, args.stride), on_frame=keep)
    print(f"{name} seed {args.seed}: {steps} steps, success={last.get('success')}, "
          f"partial_success={last.get('partial_success')} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
