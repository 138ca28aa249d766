"""``hamlet_sim``: a history-dependent tabletop simulator for the HAMLET policy server.

Importing the package registers four gymnasium environments, the paper's real-world tasks plus
its longer-horizon probe:

=====================  ===================================  ==========================
task name              env id                               partial success
=====================  ===================================  ==========================
``PickPlaceTwice``     ``hamlet_sim/PickPlaceTwice-v0``     PnP Once
``CoverAndStack``      ``hamlet_sim/CoverAndStack-v0``      Cover Cube
``SwapCubes``          ``hamlet_sim/SwapCubes-v0``          Stage Cube
``PickPlaceThrice``    ``hamlet_sim/PickPlaceThrice-v0``    PnP Once (+ ``pnp_count``)
=====================  ===================================  ==========================

Observations are ``{"table", "wrist"}`` 64×64 RGB images plus ``state = [x, y, z, gripper]``;
actions are ``[dx, dy, dz, gripper]`` in ``[-1, 1]`` (see :mod:`hamlet_sim.envs`).
:func:`make_expert` gives a scripted demonstrator; ``python -m hamlet_sim.record`` writes
LeRobot v2.1 datasets and ``python -m hamlet_sim.render`` renders rollouts to GIF.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from .envs import (
    ENV_CLASSES,
    EXPERT_MEAN_STEPS,
    FPS,
    STEP_LIMITS,
    CoverAndStackEnv,
    PickPlaceThriceEnv,
    SCENE_NAMES,
    PickPlaceTwiceEnv,
    SimState,
    SwapCubesEnv,
    TabletopEnv,
    frame,
)
from .expert import ScriptedExpert, make_expert

#: task name -> gymnasium env id
TASKS: dict[str, str] = {name: f"hamlet_sim/{name}-v0" for name in ENV_CLASSES}
#: task name -> instruction string (exact; the server's tokenizer vocabulary is built from them)
INSTRUCTIONS: dict[str, str] = {name: cls.instruction for name, cls in ENV_CLASSES.items()}
#: names of the four state / action dimensions
STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "gripper")
ACTION_NAMES: tuple[str, ...] = ("dx", "dy", "dz", "gripper")

# The env truncates at its own `step_limit`; the registered `max_episode_steps` is the same number,
# so `env.spec.max_episode_steps` tells evaluators the limit (gymnasium's TimeLimit then agrees).
for _name, _id in TASKS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point=f"hamlet_sim.envs:{ENV_CLASSES[_name].__name__}",
            max_episode_steps=STEP_LIMITS[_name],
        )


def task_name(task_name_or_id: str) -> str:
    """Resolve a task name (``"SwapCubes"``) or env id (``"hamlet_sim/SwapCubes-v0"``) to the name."""
    if task_name_or_id in TASKS:
        return task_name_or_id
    for name, env_id in TASKS.items():
        if task_name_or_id == env_id:
            return name
    raise ValueError(f"unknown task {task_name_or_id!r}; expected one of {sorted(TASKS)} or their env ids")


def make(task_name_or_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` by task name or env id. Keyword arguments go to ``gym.make`` / the env
    (``render_mode="rgb_array"``, ``step_limit=...``). A ``step_limit`` also becomes the
    ``max_episode_steps`` of gymnasium's TimeLimit wrapper (with plain ``gym.make``, pass both)."""
    if kwargs.get("step_limit") is not None and "max_episode_steps" not in kwargs:
        kwargs["max_episode_steps"] = int(kwargs["step_limit"])
    return gym.make(TASKS[task_name(task_name_or_id)], **kwargs)


__all__ = [
    "TASKS",
    "INSTRUCTIONS",
    "STATE_NAMES",
    "ACTION_NAMES",
    "FPS",
    "EXPERT_MEAN_STEPS",
    "STEP_LIMITS",
    "make",
    "make_expert",
    "task_name",
    "ScriptedExpert",
    "TabletopEnv",
    "SimState",
    "PickPlaceTwiceEnv",
    "PickPlaceThriceEnv",
    "CoverAndStackEnv",
    "SwapCubesEnv",
    "frame",
]
