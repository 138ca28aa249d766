"""Success-rate evaluation of a served policy on the ``hamlet_sim`` tasks (the paper's Table 1).

Usage::

    python -m hamlet_client.eval --server 127.0.0.1:50051 --task all --trials 24 --seed 0 --json out.json

For each task and each trial ``i`` (seed ``S + i``) the evaluator resets the task's environment,
starts an episode with the environment's instruction, and loops: ``act`` on the current
observation, execute the returned chunk of ``k`` actions (stopping early when the episode
terminates or truncates), ``act`` again. The episode is ended on the server afterwards.

Episode ids are ``eval-<task>-<seed>``, so a rerun against the same server and weights gives the
same actions (the server seeds its flow-matching noise from (episode id, step)); if such an id is
still live (a crashed earlier run), a random suffix is added and a warning printed.

A trial counts as a *success* if the last step's ``info["success"]`` is true, and as a *partial
success* if ``info["partial_success"]`` was true at any step or the trial succeeded.

JSON output (``--json OUT``): for one task, an object::

    {"task", "trials", "seed", "success_rate", "partial_success_rate",   # rates in [0, 1]
     "latency_ms": {"p50", "p99", "mean", "calls"},                      # client-measured act()
     "server_total_ms": {"p50", "p99", "mean", "calls"},                 # server-reported Timing.total_ms
     "episodes": [{"seed", "success", "partial_success", "steps", "calls", "episode_id"}]}

For several tasks (``--task all`` or a comma-separated list), an object
``{"server", "model", "memory_mode", "actions_per_call", "seed", "trials", "tasks": [<one object
per task>], "average":
{"success_rate", "partial_success_rate"}, "latency_ms": {...}}`` where ``average`` is the mean
over tasks and ``latency_ms`` pools every act call.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import uuid
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from .client import PolicyClient, PolicyMetadata
from .errors import EpisodeExists, HamletError

__all__ = [
    "EpisodeRecord",
    "TaskResult",
    "run_episode",
    "evaluate_task",
    "format_table",
    "percentiles",
    "main",
]

#: Task name -> (column group title, partial-success column title), as in the paper's Table 1.
TASK_LABELS: dict[str, tuple[str, str]] = {
    "PickPlaceTwice": ("Pick-and-Place Twice", "PnP Once"),
    "CoverAndStack": ("Cover-and-Stack", "Cover Cube"),
    "SwapCubes": ("Swap Cubes", "Stage Cube"),
    "PickPlaceThrice": ("Pick-and-Place Thrice", "PnP Once"),
}

#: Hard cap on env steps per trial, used only when the environment declares no step limit.
FALLBACK_MAX_STEPS = 10_000


@dataclass
class EpisodeRecord:
    """The outcome of one trial."""

    seed: int
    success: bool
    partial_success: bool
    steps: int
    calls: int
    episode_id: str


@dataclass
class TaskResult:
    """All trials of one task."""

    task: str
    seed: int
    episodes: list[EpisodeRecord] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    server_ms: list[float] = field(default_factory=list)

    @property
    def trials(self) -> int:
        return len(self.episodes)

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.success for e in self.episodes])) if self.episodes else 0.0

    @property
    def partial_success_rate(self) -> float:
        return float(np.mean([e.partial_success for e in self.episodes])) if self.episodes else 0.0

    def to_json(self) -> dict[str, Any]:
        """The task's JSON object (see the module docstring)."""
        return {
            "task": self.task,
            "trials": self.trials,
            "seed": self.seed,
            "success_rate": self.success_rate,
            "partial_success_rate": self.partial_success_rate,
            "latency_ms": percentiles(self.latencies_ms),
            "server_total_ms": percentiles(self.server_ms),
            "episodes": [asdict(e) for e in sorted(self.episodes, key=lambda e: e.seed)],
        }


def percentiles(values: Sequence[float]) -> dict[str, float | int | None]:
    """``{"p50", "p99", "mean", "calls"}`` of ``values`` (``None`` entries when empty)."""
    if not values:
        return {"p50": None, "p99": None, "mean": None, "calls": 0}
    arr = np.asarray(values, dtype=np.float64)
    return {
        "p50": float(np.percentile(arr, 50)),
        "p99": float(np.percentile(arr, 99)),
        "mean": float(arr.mean()),
        "calls": int(arr.size),
    }


def _camera_images(obs: dict[str, Any], cameras: Sequence[str]) -> dict[str, np.ndarray]:
    missing = [c for c in cameras if c not in obs]
    if missing:
        raise KeyError(f"the environment's observation has no camera {missing} (keys: {sorted(obs)})")
    return {c: obs[c] for c in cameras}


def run_episode(
    client: PolicyClient,
    env: Any,
    task: str,
    seed: int,
    *,
    cameras: Sequence[str] = ("table", "wrist"),
    execute: int | None = None,
    max_steps: int | None = None,
    latencies_ms: list[float] | None = None,
    server_ms: list[float] | None = None,
) -> EpisodeRecord:
    """Run one trial of ``task`` in ``env`` (reset with ``seed``) against the server.

    Args:
        client: the connection.
        env: a gymnasium environment following the ``hamlet_sim`` interface.
        task: the task name (used in the episode id).
        seed: the reset seed.
        cameras: the policy's camera names (observation keys sent as images).
        execute: how many actions of each chunk to execute (``None``: the whole chunk).
        max_steps: safety cap on env steps, for environments without a step limit.
        latencies_ms: if given, the client-measured ms of every act call is appended.
        server_ms: if given, the server-reported total ms of every act call is appended.
    """
    obs, info = env.reset(seed=seed)
    instruction = env.unwrapped.instruction
    if max_steps is None:
        spec = getattr(env, "spec", None)
        max_steps = getattr(spec, "max_episode_steps", None) or FALLBACK_MAX_STEPS
    low = getattr(env.action_space, "low", None)
    high = getattr(env.action_space, "high", None)
    episode_id = f"eval-{task}-{seed}"
    try:
        episode = client.start_episode(instruction, episode_id=episode_id)
    except EpisodeExists:
        episode_id = f"{episode_id}-{uuid.uuid4().hex[:8]}"
        print(f"warning: episode id eval-{task}-{seed} is live on the server; using {episode_id}", file=sys.stderr)
        episode = client.start_episode(instruction, episode_id=episode_id)

    partial = bool(info.get("partial_success", False))
    success = bool(info.get("success", False))
    steps = calls = 0
    done = False
    with episode:
        while not done and steps < max_steps:
            t0 = time.perf_counter()
            chunk = episode.act(_camera_images(obs, cameras), obs["state"])
            if latencies_ms is not None:
                latencies_ms.append((time.perf_counter() - t0) * 1000.0)
            if server_ms is not None and episode.last_timing is not None:
                server_ms.append(episode.last_timing.total_ms)
            calls += 1
            n = len(chunk) if execute is None else max(1, min(execute, len(chunk)))
            for action in chunk[:n]:
                if low is not None and high is not None:
                    action = np.clip(action, low, high).astype(np.float32)
                obs, _reward, terminated, truncated, info = env.step(action)
                steps += 1
                partial = partial or bool(info.get("partial_success", False))
                success = bool(info.get("success", False))
                if terminated or truncated or steps >= max_steps:
                    done = True
                    break
    return EpisodeRecord(seed, success, partial or success, steps, calls, episode_id)


def evaluate_task(
    client: PolicyClient,
    task: str,
    trials: int,
    seed: int,
    *,
    cameras: Sequence[str] = ("table", "wrist"),
    execute: int | None = None,
    workers: int = 1,
    progress: Any = None,
) -> TaskResult:
    """Run ``trials`` trials of ``task`` (seeds ``seed .. seed + trials - 1``), ``workers`` at a time."""
    import hamlet_sim

    result = TaskResult(task=task, seed=seed)

    def one(i: int) -> tuple[EpisodeRecord, list[float], list[float]]:
        env = hamlet_sim.make(task)
        lat: list[float] = []
        srv: list[float] = []
        try:
            rec = run_episode(client, env, task, seed + i, cameras=cameras, execute=execute,
                              latencies_ms=lat, server_ms=srv)
        finally:
            env.close()
        return rec, lat, srv

    def record(out: tuple[EpisodeRecord, list[float], list[float]]) -> None:
        rec, lat, srv = out
        result.episodes.append(rec)
        result.latencies_ms.extend(lat)
        result.server_ms.extend(srv)
        if progress is not None:
            progress.update(1)
            progress.set_postfix(task=task, success=f"{100 * result.success_rate:.0f}%")

    if workers <= 1:
        for i in range(trials):
            record(one(i))
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for fut in as_completed([pool.submit(one, i) for i in range(trials)]):
                record(fut.result())
    result.episodes.sort(key=lambda e: e.seed)
    return result


def format_table(results: Sequence[TaskResult], meta: PolicyMetadata | None = None) -> str:
    """A text table in the form of the paper's Table 1: per task the partial-success and success
    rates (%), and ``Avg.`` = the mean success rate over the tasks; then act latency p50/p99."""
    row_name = "policy"
    if meta is not None:
        row_name = f"{meta.model_name} ({meta.memory_mode}, T={meta.history_length})"
    groups = []
    for r in results:
        title, partial = TASK_LABELS.get(r.task, (r.task, "Partial"))
        width = max(len(title), len(partial) + len("  Success"))
        groups.append((title, partial, width, r))
    first = max(len("Method"), len(row_name))
    line1 = " " * first + " | " + " | ".join(f"{t:^{w}}" for t, _, w, _ in groups) + " |"
    line2 = f"{'Method':<{first}}" + " | " + " | ".join(
        f"{p + '  Success':^{w}}" for _, p, w, _ in groups) + " | Avg."
    cells = []
    for _, p, w, r in groups:
        a, b = f"{100 * r.partial_success_rate:.1f}", f"{100 * r.success_rate:.1f}"
        cells.append(f"{f'{a:>{len(p)}}  {b:>7}':^{w}}")
    avg = float(np.mean([r.success_rate for r in results])) if results else 0.0
    line3 = f"{row_name:<{first}}" + " | " + " | ".join(cells) + f" | {100 * avg:.1f}"
    rule = "-" * max(len(line1), len(line2), len(line3))
    lat = percentiles([x for r in results for x in r.latencies_ms])
    srv = percentiles([x for r in results for x in r.server_ms])
    trials = sorted({r.trials for r in results})
    lines = [
        rule, line1, line2, rule, line3, rule,
        f"success rate (%) over {'/'.join(map(str, trials))} trials per task; partial-success columns in "
        "the paper's names; Avg. = mean success over tasks",
    ]
    if lat["calls"]:
        lines.append(
            f"act latency (client) p50 {lat['p50']:.1f} ms, p99 {lat['p99']:.1f} ms over {lat['calls']} calls"
            + (f"; server total p50 {srv['p50']:.1f} ms, p99 {srv['p99']:.1f} ms" if srv["calls"] else "")
        )
    return "\n".join(lines)


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m hamlet_client.eval",
        description="Evaluate a served HAMLET policy on the hamlet_sim tasks (success rates as in the paper's Table 1).",
    )
    parser.add_argument("--server", default="127.0.0.1:50051", help="HOST:PORT of `hamlet serve` (default %(default)s)")
    parser.add_argument("--task", default="all", help="a task name, a comma-separated list, or 'all' (default %(default)s)")
    parser.add_argument("--trials", type=int, default=24, help="trials per task (default %(default)s, as in the paper)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first trial; trial i uses seed+i (default %(default)s)")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON to OUT ('-' for stdout)")
    parser.add_argument("--execute", type=int, default=None,
                        help="actions of each chunk to execute before the next call (default: the whole chunk)")
    parser.add_argument("--workers", type=int, default=1, help="trials run concurrently (default %(default)s)")
    parser.add_argument("--timeout", type=float, default=30.0, help="per-call deadline in seconds (default %(default)s)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI; returns the exit code (0 ok, 2 usage or connection error)."""
    args = _parse_args(argv)
    try:
        import hamlet_sim
    except ImportError as err:
        print(f"error: the simulator is not importable ({err}); install the hamlet-policy distribution", file=sys.stderr)
        return 2
    known = list(hamlet_sim.TASKS)
    tasks = known if args.task == "all" else [t.strip() for t in args.task.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in known]
    if unknown or not tasks:
        print(f"error: unknown task {unknown or args.task!r}; choose from {', '.join(known)} or 'all'", file=sys.stderr)
        return 2

    from tqdm import tqdm

    with PolicyClient(args.server, timeout=args.timeout) as client:
        try:
            meta = client.metadata()
        except HamletError as err:
            print(f"error: cannot reach the policy server at {args.server}: {err}", file=sys.stderr)
            return 2
        results: list[TaskResult] = []
        with tqdm(total=args.trials * len(tasks), desc="eval", unit="ep", disable=args.no_progress, file=sys.stderr) as bar:
            for task in tasks:
                results.append(
                    evaluate_task(client, task, args.trials, args.seed, cameras=meta.camera_names,
                                  execute=args.execute, workers=args.workers, progress=bar)
                )

    print(f"server {args.server}, model {meta.model_name}, {meta.action_horizon} actions per call, seed {args.seed}")
    print(format_table(results, meta))
    if args.json:
        if len(results) == 1 and args.task != "all" and "," not in args.task:
            payload: dict[str, Any] = results[0].to_json()
        else:
            payload = {
                "server": args.server,
                "model": meta.model_name,
                "memory_mode": meta.memory_mode,
                # the chunk length the server returns (hamlet serve --actions-per-call)
                "actions_per_call": meta.action_horizon,
                "seed": args.seed,
                "trials": args.trials,
                "tasks": [r.to_json() for r in results],
                "average": {
                    "success_rate": float(np.mean([r.success_rate for r in results])),
                    "partial_success_rate": float(np.mean([r.partial_success_rate for r in results])),
                },
                "latency_ms": percentiles([x for r in results for x in r.latencies_ms]),
            }
        text = json.dumps(payload, indent=2)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w", encoding="utf-8") as f:
                f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
