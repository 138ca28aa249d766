"""DAgger-style data: a served policy drives, a feedback expert labels every state it visits.

    python -m hamlet_client.dagger --server 127.0.0.1:50051 --task PickPlaceTwice \\
        --episodes 100 --seed 40000 --out data/dagger/pnp2 [--beta 0.5]

Behaviour cloning trains only on the states the expert visits; a policy's own small errors take
it to states the demonstrations never show, and it has not learned to come back (the closed
loop drifts although the open-loop fit is good). DAgger (Ross et al., 2011) records the states
the *policy* visits, labelled with what the expert would do there, and trains on them as well.

Per episode (reset with seed ``seed + i``): the policy is called every ``--execute`` steps
(default: its whole chunk), as in an evaluation, so its memory sees what it sees there. Each
chunk is executed by the policy, or with probability ``--beta`` by the expert
(:class:`hamlet_sim.reactive.ReactiveExpert`, which can label any state). Every frame records
the observation and the expert's action for it, whoever acted. Episodes end at success or at
the task's step limit and are all kept (a failed one holds the most corrections). The output is
a LeRobot v2.1 dataset like ``python -m hamlet_sim.record`` writes, for ``hamlet train
--data``.
"""

from __future__ import annotations

import argparse
import sys
import uuid
from typing import Any, Sequence

import numpy as np
from tqdm import tqdm

import hamlet_sim
from hamlet_sim.reactive import CORRECT_RADIUS, ReactiveExpert
from hamlet_sim.record import DatasetWriter

from .client import PolicyClient
from .errors import HamletError


def rollout(
    client: PolicyClient,
    env: Any,
    seed: int,
    beta: float,
    execute: int | None,
    correct_radius: float = CORRECT_RADIUS,
) -> tuple[list, list, list, dict[str, Any], int]:
    """One episode; returns observations, expert actions, scene vectors, the last info and the
    number of steps the policy executed."""
    obs, info = env.reset(seed=seed)
    u = env.unwrapped
    expert = ReactiveExpert(env, seed=seed, correct_radius=correct_radius)
    rng = np.random.default_rng([int(seed), 0xDA66])
    observations, labels, scenes = [], [], []
    policy_steps = 0
    done = False
    ep = client.start_episode(u.instruction, episode_id=f"dagger-{seed}-{uuid.uuid4().hex[:8]}")
    with ep:
        while not done:
            chunk = ep.act({"table": obs["table"], "wrist": obs["wrist"]}, obs["state"])
            if execute is not None:
                chunk = chunk[:execute]
            expert_acts = rng.random() < beta
            for a in chunk:
                label = expert(obs)
                observations.append(obs)
                scenes.append(u.scene_state())
                labels.append(label)
                executed = label if expert_acts else np.clip(a, -1.0, 1.0).astype(np.float32)
                policy_steps += int(not expert_acts)
                obs, _, terminated, truncated, info = env.step(executed)
                done = terminated or truncated
                if done:
                    break
    return observations, labels, scenes, info, policy_steps


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m hamlet_client.dagger", description=__doc__.split("\n\n")[0])
    p.add_argument("--server", default="127.0.0.1:50051", help="HOST:PORT of `hamlet serve` (default 127.0.0.1:50051)")
    p.add_argument("--task", required=True, help=f"task name or env id: {', '.join(hamlet_sim.TASKS)}")
    p.add_argument("--episodes", type=int, default=50, help="episodes to record (default 50)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode i uses seed + i)")
    p.add_argument("--out", required=True, help="output dataset directory")
    p.add_argument("--beta", type=float, default=0.5, help="probability that the expert executes a chunk (default 0.5)")
    p.add_argument("--execute", type=int, default=None, help="actions of each chunk to execute before the next call (default: the whole chunk)")
    p.add_argument(
        "--correct-radius",
        type=float,
        default=CORRECT_RADIUS,
        help=f"the expert moves straight onto a grasp or place pose when below the hover height and this close to it in x/y, else climbs first (default {CORRECT_RADIUS})",
    )
    p.add_argument("--timeout", type=float, default=30.0, help="per-call deadline in seconds (default 30)")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be at least 1")
    if not 0.0 <= args.beta <= 1.0:
        p.error("--beta must be in [0, 1]")
    if args.execute is not None and args.execute < 1:
        p.error("--execute must be at least 1")
    if not args.correct_radius > 0:
        p.error("--correct-radius must be positive")
    try:
        name = hamlet_sim.task_name(args.task)
        writer = DatasetWriter(args.out, name, overwrite=args.overwrite)
    except (ValueError, FileExistsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    env = hamlet_sim.make(name)
    successes = policy_steps = 0
    failure: HamletError | None = None
    try:
        with PolicyClient(args.server, timeout=args.timeout) as client:
            for i in tqdm(range(args.episodes), desc=f"dagger {name}", unit="ep", disable=args.quiet):
                observations, labels, scenes, info, steps = rollout(client, env, args.seed + i, args.beta, args.execute, args.correct_radius)
                writer.add(observations, labels, scenes)
                successes += int(info["success"])
                policy_steps += steps
    except HamletError as e:
        failure = e
    finally:
        env.close()
    # The episodes recorded before a failure stay a readable dataset.
    info = writer.close()
    if failure is not None:
        print(f"error: {failure} (kept the {info['total_episodes']} episodes recorded before it in {args.out})", file=sys.stderr)
        return 1
    print(
        f"wrote {info['total_episodes']} episodes, {info['total_frames']} frames to {args.out} "
        f"({successes} successful; the policy executed {policy_steps} of the steps)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
