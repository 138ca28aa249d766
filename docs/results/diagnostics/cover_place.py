"""Cover-and-Stack, the first cover: which cup a served policy takes, and how far from the cube it lets go.

Usage: python docs/results/diagnostics/cover_place.py HOST:PORT EPISODES [--seed 9000] [--hold-open R] [--shift-cube D] [--expert]

Closed loop from seeds S..., executing what the server returns, up to the task's step limit.
Per episode, the first grasp of a cup (the nearest one, which the task asks for, or the other)
and the first release of a cup after it: the xy distance from the cup's center to the cube's
center when it is let go. A release covers the cube only within world.COVER_TOL (0.03), so
this separates "takes the wrong cup" from "carries it but lets go beside the cube" from "never
grasps a cup". The summary gives the counts, the quartiles of the release distance, the mean
and spread of the signed offset (a bias, or scatter), and the offset split along the carry
(from where the cup was grasped to the cube: negative means let go short) and across it, and
how many steps before the release the carried cup had hidden the cube from both cameras, and
how much of the cube the cameras show at the release and when the carry starts its descent,
and how high the gripper is at the release, and the carry's timing: steps from the lift to the
descent, and how far the cup moved in them against how far it had to go; and whether the carry
corrects a lateral detour: the cup's offset across the line from the grasp point to the cube
when it is half-way along it (the expert's transits pass a random waypoint up to 0.06 to the
side there) against its offset across that line at the release (a slope near 1: the detour is
never corrected; near 0: it is).

``--hold-open R`` is an intervention: while a cup is carried farther than R from the cube, an
"open" command of the policy is executed as "close", so the policy cannot let go early. If it
then goes on to the cube, the early release is a grip decision; if it stays where it is, the
policy believes it has arrived. ``--shift-cube D`` moves the cube by D along the carry (away
from the grasp point; < 0 towards it) at the lift, so the release says whether the policy aims
at the cube it sees during the carry (the offset along the carry unchanged) or at where it saw
it before (the offset along the carry moves by −D). ``--expert`` rolls the scripted expert instead of the server
(HOST:PORT is then ignored), for the same numbers from the demonstrator.
"""

from __future__ import annotations

import argparse
import contextlib
import uuid
from collections.abc import Iterator

import gymnasium as gym
import numpy as np

import hamlet_sim  # noqa: F401  (registers the envs)
from hamlet_client import PolicyClient
from hamlet_sim import make_expert
from hamlet_sim.world import COVER_TOL, World


#: heights that mark a carry: lifted above LIFT_Z, then descending once below DESCENT_Z
LIFT_Z, DESCENT_Z = 0.3, 0.25


def blue_pixels(image: np.ndarray) -> int:
    """Pixels of an RGB image in the cube's blue (both of its shades; the cups are red)."""
    img = image.astype(int)
    return int(((img[..., 2] > img[..., 0] + 40) & (img[..., 2] > img[..., 1] + 20)).sum())


class ExpertEpisode:
    """The scripted expert behind the episode interface of PolicyClient: one action per call.
    Keyword arguments go to :func:`hamlet_sim.make_expert` (``cover_jitter=…``; stack_place.py)."""

    def __init__(self, env: gym.Env, seed: int, **expert_options: float) -> None:
        self.expert = make_expert(env, seed=seed, **expert_options)

    def __enter__(self) -> "ExpertEpisode":
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def act(self, images: dict, state: np.ndarray) -> list[np.ndarray]:
        return [self.expert(None)]


def closed_loop(client: PolicyClient | None, env: gym.Env, seed: int, tag: str,
                **expert_options: float) -> Iterator[World]:
    """One closed-loop episode from ``seed``, executing what the server (or, with no client, the
    scripted expert given ``expert_options``) returns, up to the task's step limit: yields the
    episode's world after each executed step (a reset makes a new one). A caller that has seen enough
    stops early; wrap it in ``contextlib.closing`` so that the server's episode ends then."""
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    t, done = 0, False
    ctx = (ExpertEpisode(env, seed, **expert_options) if client is None
           else client.start_episode(u.instruction, episode_id=f"{tag}-{seed}-{uuid.uuid4().hex[:6]}"))
    with ctx as ep:
        while not done and t < u.step_limit:
            for a in ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]):
                obs, _, terminated, truncated, _ = env.step(np.clip(a, -1.0, 1.0).astype(np.float32))
                t += 1
                done = terminated or truncated
                yield u.world
                if done:
                    break


def episode(client: PolicyClient | None, env: gym.Env, seed: int, hold_open: float | None = None,
            shift_cube: float = 0.0) -> dict:
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    w = u.world
    nearest = u.progress["nearest"]
    out: dict = {"seed": seed, "grasped": None, "release_distance": None, "release_offset": None,
                 "along": None, "across": None, "covered": False, "steps_hidden": None,
                 "cube_pixels": None, "release_z": None, "descent": None, "held_open": 0,
                 "mid_across": None}
    grasped_at, hidden_at, lifted = None, None, False
    lift = None  # (step, cup xy) when the carried cup first rises above LIFT_Z
    t, done = 0, False
    ctx = ExpertEpisode(env, seed) if client is None else client.start_episode(u.instruction, episode_id=f"cover-{seed}-{uuid.uuid4().hex[:6]}")
    with ctx as ep:
        while not done and t < u.step_limit:
            for a in ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"]):
                held_before = w.held
                a = np.clip(a, -1.0, 1.0).astype(np.float32)
                if (hold_open is not None and w.held is not None and w.objects[w.held].kind == "cup" and a[3] < 0
                        and np.hypot(*(w.objects[w.held].xy - w.objects[0].xy)) > hold_open):
                    a[3] = 1.0  # the intervention: no early release
                    out["held_open"] += 1
                obs, _, terminated, truncated, info = env.step(a)
                t += 1
                done = terminated or truncated
                if out["grasped"] is None and w.held is not None and w.objects[w.held].kind == "cup":
                    out["grasped"] = "nearest" if w.held == nearest else "other"
                    grasped_at = w.objects[w.held].xy.copy()
                if grasped_at is not None and w.held is not None and out["descent"] is None:
                    # the carry's descent: the first step below DESCENT_Z after the lift above LIFT_Z
                    if not lifted and w.grip[2] > LIFT_Z:
                        lifted, lift = True, (t, w.objects[w.held].xy.copy())
                        if shift_cube:
                            carry = w.objects[0].xy - grasped_at
                            w.objects[0].xy = w.objects[0].xy + shift_cube * carry / max(float(np.hypot(*carry)), 1e-6)
                    if lifted and w.grip[2] < DESCENT_Z:
                        cup_xy = w.objects[w.held].xy
                        out["descent"] = {
                            "distance": float(np.hypot(*(cup_xy - w.objects[0].xy))),
                            "steps": t - lift[0],
                            "moved": float(np.hypot(*(cup_xy - lift[1]))),
                            "to_go": float(np.hypot(*(w.objects[0].xy - lift[1]))),
                            "cube_pixels": [blue_pixels(obs["table"]), blue_pixels(obs["wrist"])],
                        }
                if lifted and out["mid_across"] is None and w.held is not None:
                    # the carried cup's offset across the grasp-point -> cube line, half-way along it
                    carry = w.objects[0].xy - grasped_at
                    length = float(np.hypot(*carry))
                    if length > 1e-6:
                        rel, u_along = w.objects[w.held].xy - grasped_at, carry / length
                        if rel @ u_along >= 0.5 * length:
                            out["mid_across"] = float(rel[0] * u_along[1] - rel[1] * u_along[0])
                if grasped_at is not None and hidden_at is None and w.held is not None:
                    if blue_pixels(obs["table"]) + blue_pixels(obs["wrist"]) == 0:
                        hidden_at = t  # the carried cup now hides the cube from both cameras
                if out["grasped"] is not None and held_before is not None and w.held is None:
                    cup = w.objects[held_before]
                    offset = cup.xy - w.objects[0].xy
                    out["release_offset"] = [float(offset[0]), float(offset[1])]
                    out["release_distance"] = float(np.hypot(*offset))
                    # the offset along the carry (grasp point -> cube; < 0: let go short) and across it
                    carry = w.objects[0].xy - grasped_at
                    if np.hypot(*carry) > 1e-6:
                        u_along = carry / np.hypot(*carry)
                        out["along"] = float(offset @ u_along)
                        out["across"] = float(offset[0] * u_along[1] - offset[1] * u_along[0])
                    out["covered"] = bool(info["partial_success"])
                    out["steps_hidden"] = None if hidden_at is None else t - hidden_at
                    out["cube_pixels"] = [blue_pixels(obs["table"]), blue_pixels(obs["wrist"])]
                    out["release_z"] = float(w.grip[2])
                    return out
                if done:
                    break
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("server")
    p.add_argument("episodes", type=int)
    p.add_argument("--seed", type=int, default=9000)
    p.add_argument("--hold-open", type=float, default=None, metavar="R",
                   help="execute the policy's 'open' as 'close' while the carried cup is farther than R from the cube")
    p.add_argument("--shift-cube", type=float, default=0.0, metavar="D",
                   help="move the cube by D along the carry when the carried cup is lifted")
    p.add_argument("--expert", action="store_true", help="roll the scripted expert instead of the server")
    args = p.parse_args()
    env = gym.make("hamlet_sim/CoverAndStack-v0")
    rows = []
    with contextlib.nullcontext(None) if args.expert else PolicyClient(args.server) as client:
        for s in range(args.episodes):
            r = episode(client, env, args.seed + s, args.hold_open, args.shift_cube)
            rows.append(r)
            d = "-" if r["release_distance"] is None else "{:.3f} (dx {:+.3f}, dy {:+.3f})".format(r["release_distance"], *r["release_offset"])
            print(f"seed {r['seed']}: grasped {r['grasped'] or 'no cup'}, released {d} from the cube, covered {r['covered']}")
    n = len(rows)
    by = {k: sum(r["grasped"] == k for r in rows) for k in ("nearest", "other", None)}
    dist = np.array([r["release_distance"] for r in rows if r["release_distance"] is not None])
    print(f"{n} episodes: first cup grasped nearest {by['nearest']}, other {by['other']}, none {by[None]}; "
          f"released {len(dist)}, within COVER_TOL {COVER_TOL} {int((dist <= COVER_TOL).sum())}, "
          f"covered {sum(r['covered'] for r in rows)}")
    if len(dist):
        q = np.percentile(dist, [25, 50, 75])
        offsets = np.array([r["release_offset"] for r in rows if r["release_offset"] is not None])
        mean, std = offsets.mean(0), offsets.std(0)
        print(f"release distance from the cube: quartiles {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f}; "
              f"offset (cup - cube) mean dx {mean[0]:+.3f}, dy {mean[1]:+.3f}, std {std[0]:.3f}, {std[1]:.3f}")
        along = np.array([r["along"] for r in rows if r["along"] is not None])
        across = np.array([r["across"] for r in rows if r["across"] is not None])
        print(f"along the carry (grasp point -> cube, < 0 short): mean {along.mean():+.3f}, std {along.std():.3f}, "
              f"short in {int((along < 0).sum())} of {len(along)}; across it: mean {across.mean():+.3f}, std {across.std():.3f}")
        hidden = [r["steps_hidden"] for r in rows if r["release_distance"] is not None]
        gaps = np.array([h for h in hidden if h is not None])
        print(f"the cube vanished from both cameras before the release in {len(gaps)} of {len(hidden)}"
              + (f", the release coming a median {np.median(gaps):.0f} steps later (quartiles "
                 f"{np.percentile(gaps, 25):.0f} / {np.percentile(gaps, 75):.0f})" if len(gaps) else ""))
        seen = np.array([r["cube_pixels"] for r in rows if r["cube_pixels"] is not None])
        print(f"cube pixels in view at the release (table / wrist; about 25 / 180 unoccluded and near): median "
              f"{np.median(seen[:, 0]):.0f} / {np.median(seen[:, 1]):.0f}; none in either in {int((seen.sum(1) == 0).sum())} of {len(seen)}")
        desc = [r["descent"] for r in rows if r["release_distance"] is not None and r["descent"] is not None]
        if desc:
            dd = np.array([d["distance"] for d in desc])
            px = np.array([d["cube_pixels"] for d in desc])
            print(f"at the carry's descent (first step below z {DESCENT_Z} after the lift), in {len(desc)} of the releases: "
                  f"distance to the cube median {np.median(dd):.3f}; cube pixels table / wrist median "
                  f"{np.median(px[:, 0]):.0f} / {np.median(px[:, 1]):.0f}, none in either in {int((px.sum(1) == 0).sum())}")
            steps = np.array([d["steps"] for d in desc])
            moved = np.array([d["moved"] for d in desc])
            to_go = np.array([d["to_go"] for d in desc])
            print(f"the carry from the lift (above z {LIFT_Z}) to the descent: steps quartiles "
                  f"{np.percentile(steps, 25):.0f} / {np.median(steps):.0f} / {np.percentile(steps, 75):.0f}; "
                  f"the cup moved a median {np.median(moved):.3f} of {np.median(to_go):.3f} to go "
                  f"(ratio median {np.median(moved / np.maximum(to_go, 1e-6)):.2f}); "
                  f"speed median {np.median(moved / np.maximum(steps, 1)):.4f} per step; "
                  f"correlation of steps with to-go {np.corrcoef(steps, to_go)[0, 1]:+.2f}, of moved with to-go "
                  f"{np.corrcoef(moved, to_go)[0, 1]:+.2f}")
        pairs = np.array([(r["mid_across"], r["across"]) for r in rows
                          if r["mid_across"] is not None and r["across"] is not None])
        if len(pairs) > 2 and pairs[:, 1].std() == 0:
            print(f"across the carry half-way along it, in {len(pairs)} of the releases: offset mean "
                  f"{pairs[:, 0].mean():+.3f}, std {pairs[:, 0].std():.3f}; every release exactly on the line")
        elif len(pairs) > 2:
            slope = np.polyfit(pairs[:, 0], pairs[:, 1], 1)[0]
            print(f"across the carry half-way along it, in {len(pairs)} of the releases: offset mean "
                  f"{pairs[:, 0].mean():+.3f}, std {pairs[:, 0].std():.3f}; against the release's offset across it: "
                  f"correlation {np.corrcoef(pairs[:, 0], pairs[:, 1])[0, 1]:+.2f}, slope {slope:+.2f} "
                  f"(1: the detour kept, 0: corrected)")
        z = np.array([r["release_z"] for r in rows if r["release_z"] is not None])
        print(f"gripper height at the release: quartiles {np.percentile(z, 25):.2f} / {np.median(z):.2f} / "
              f"{np.percentile(z, 75):.2f} (the expert descends to about 0.06 before letting go)")
    if args.hold_open is not None:
        print(f"--hold-open {args.hold_open}: 'open' executed as 'close' in {sum(r['held_open'] for r in rows)} steps, "
              f"in {sum(r['held_open'] > 0 for r in rows)} episodes")


if __name__ == "__main__":
    main()
