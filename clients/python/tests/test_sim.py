"""hamlet_sim: registration, spaces, dynamics, success criteria, step limits and the experts."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import hamlet_sim
from hamlet_sim import EXPERT_MEAN_STEPS, STEP_LIMITS, TASKS, make, make_expert
from hamlet_sim.measure import expert_lengths
from hamlet_sim.world import GRID, READY_POSE, World

INSTRUCTIONS = {
    "PickPlaceTwice": "pick up the cube and place it on the other side, twice, then return",
    "PickPlaceThrice": "pick up the cube and place it on the other side, three times, then return",
    "CoverAndStack": "cover the cube with the nearest cup, then stack the other cup on top",
    "SwapCubes": "swap the two cubes using the auxiliary site",
}
PARTIAL_EVENT = {"PickPlaceTwice": "PnP Once", "PickPlaceThrice": "PnP Once", "CoverAndStack": "Cover Cube", "SwapCubes": "Stage Cube"}


def test_tasks_registered() -> None:
    assert TASKS == {name: f"hamlet_sim/{name}-v0" for name in INSTRUCTIONS}
    for name, env_id in TASKS.items():
        assert env_id in gym.registry
        for key in (name, env_id):
            env = make(key)
            assert env.unwrapped.instruction == INSTRUCTIONS[name]
            assert env.unwrapped.task_name == name
            env.close()
    with pytest.raises(ValueError, match="unknown task"):
        make("NoSuchTask")


@pytest.mark.parametrize("name", list(TASKS))
def test_spaces_and_info(name: str) -> None:
    env = gym.make(TASKS[name])
    space = env.observation_space
    assert space["table"].shape == (64, 64, 3) and space["table"].dtype == np.uint8
    assert space["wrist"].shape == (64, 64, 3) and space["wrist"].dtype == np.uint8
    assert space["state"].shape == (4,) and space["state"].dtype == np.float32
    assert env.action_space.shape == (4,) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, info = env.reset(seed=0)
    assert space.contains(obs)
    np.testing.assert_array_equal(obs["state"], np.array([*READY_POSE, 1.0], dtype=np.float32))
    for step in range(3):
        assert info["instruction"] == INSTRUCTIONS[name]
        assert info["success"] is False and info["partial_success"] is False
        if "PickPlace" in name:
            assert info["pnp_count"] == 0
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert space.contains(obs) and reward == 0.0 and not terminated and not truncated


@pytest.mark.parametrize("name", list(TASKS))
def test_layouts_are_seeded(name: str) -> None:
    env = make(name)
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    assert a["table"].tobytes() == b["table"].tobytes() and a["wrist"].tobytes() == b["wrist"].tobytes()
    assert a["table"].tobytes() != c["table"].tobytes()


def test_explicit_layout_is_validated() -> None:
    env = make("SwapCubes")
    env.reset(seed=0)
    good = dict(env.unwrapped.layout)
    env.reset(options={"layout": good})
    assert env.unwrapped.layout == good
    with pytest.raises(ValueError, match="layout.aux"):
        env.reset(options={"layout": {**good, "aux": (0.5, 0.1)}})
    cover = make("CoverAndStack")
    with pytest.raises(ValueError, match="nearest cup ambiguous"):
        cover.reset(options={"layout": {"cube": (0.5, 0.6), "cups": [(0.2, 0.6), (0.8, 0.6)]}})


def test_controller_grid_and_speeds() -> None:
    w = World()
    w.step(np.array([1.0, -1.0, -1.0, -1.0], dtype=np.float32))
    assert np.all(np.abs(w.grip / GRID - np.round(w.grip / GRID)) < 1e-12)
    np.testing.assert_allclose(w.grip, [READY_POSE[0] + 0.04, READY_POSE[1] - 0.04, READY_POSE[2] - 0.06], atol=GRID)
    w.step(np.array([0, 0, 0, 1.0], dtype=np.float32))
    assert w.opening == 0.75  # closes by 0.25 a step, opens by 0.25 a step
    w.step(np.array([0, 0, 0, -1.0], dtype=np.float32))
    assert w.opening == 1.0
    for _ in range(40):
        w.step(np.array([-1, -1, 1, 0], dtype=np.float32))
    np.testing.assert_array_equal(w.grip, [0.0, 0.0, 1.0])  # clipped to the workspace


def test_grasp_needs_open_fingers_around_the_object() -> None:
    env = make("PickPlaceTwice").unwrapped
    env.reset(seed=0)
    cube = env.world.objects[0].xy.copy()
    env.world.grip = np.array([cube[0], cube[1], 0.02])
    env.world.opening = 0.2  # fingers already closed: pushing down on a closed gripper grasps nothing
    env.step(np.array([0, 0, 0, 1], dtype=np.float32))
    assert env.world.held is None
    for _ in range(4):
        env.step(np.array([0, 0, 0, -1], dtype=np.float32))
    for _ in range(3):
        env.step(np.array([0, 0, 0, 1], dtype=np.float32))
    assert env.world.held == 0 and env.world.opening == pytest.approx(0.45)
    env.step(np.array([0, 0, 1, 1], dtype=np.float32))
    assert env.world.base(0) > 0.0  # lifted with the gripper


@pytest.mark.parametrize("name", list(TASKS))
def test_expert_solves_100_seeds_and_step_limit_matches(name: str) -> None:
    lengths, ok = expert_lengths(name, range(100))
    assert all(ok), [s for s, o in enumerate(ok) if not o]
    mean = float(np.mean(lengths))
    # EXPERT_MEAN_STEPS is hard-coded from `python -m hamlet_sim.measure` (the same computation)
    assert mean == pytest.approx(EXPERT_MEAN_STEPS[name], abs=0.006)
    assert STEP_LIMITS[name] == math.ceil(2.5 * EXPERT_MEAN_STEPS[name])
    assert max(lengths) < STEP_LIMITS[name]
    assert 80 <= mean <= 250  # 16 actions per inference call: a handful to a dozen calls


@pytest.mark.parametrize("name", list(TASKS))
def test_partial_success_precedes_success(name: str) -> None:
    env = make(name)
    obs, info = env.reset(seed=3)
    expert = make_expert(env, seed=3)
    t_partial = t_success = None
    total_reward = 0.0
    done, t = False, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        total_reward += reward
        t += 1
        if info["partial_success"] and t_partial is None:
            t_partial = t
            u = env.unwrapped
            if "PickPlace" in name:
                assert info["pnp_count"] == 1
            elif name == "CoverAndStack":
                assert u.world.objects[u.progress["nearest"]].covers == 0
            else:
                assert u.world.in_site(0, "aux")
        if info["success"]:
            t_success = t
        done = terminated or truncated
    assert terminated and not truncated and t_partial is not None and t_success == t
    assert t_partial < t_success and total_reward == 1.0
    if name == "PickPlaceThrice":
        assert info["pnp_count"] == 3
    if "PickPlace" in name:
        np.testing.assert_allclose(obs["state"][:3], READY_POSE, atol=0.03)


def test_pick_place_twice_third_transfer_is_not_success() -> None:
    """Overdoing it (three transfers, then ready) must not count for the Twice task."""

    class ThreeTimes:  # the Twice env, as the expert sees it, asks for three transfers
        def __init__(self, env: gym.Env) -> None:
            self._env = env

        @property
        def unwrapped(self) -> "ThreeTimes":
            return self

        def __getattr__(self, name: str):  # noqa: ANN204
            return 3 if name == "n_transfers" else getattr(self._env, name)

    env = make("PickPlaceTwice").unwrapped
    obs, info = env.reset(seed=4)
    expert = make_expert(ThreeTimes(env), seed=4)  # type: ignore[arg-type]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(expert(obs))
        done = terminated or truncated or expert.done
    assert info["pnp_count"] == 3 and not info["success"] and info["partial_success"]
    assert not terminated


@pytest.mark.parametrize("name", list(TASKS))
def test_truncates_at_step_limit(name: str) -> None:
    env = make(name)
    env.reset(seed=0)
    zero = np.zeros(4, dtype=np.float32)
    for t in range(1, STEP_LIMITS[name] + 1):
        _, _, terminated, truncated, info = env.step(zero)
        assert not terminated
        assert truncated == (t == STEP_LIMITS[name])
    assert not info["success"]
    assert env.spec.max_episode_steps == STEP_LIMITS[name]
    short = make(name, step_limit=5)
    short.reset(seed=0)
    assert [short.step(zero)[3] for _ in range(5)] == [False] * 4 + [True]
    long = make(name, step_limit=STEP_LIMITS[name] + 10)
    assert long.spec.max_episode_steps == long.unwrapped.step_limit == STEP_LIMITS[name] + 10


def test_snapshot_restore_round_trip() -> None:
    env = make("CoverAndStack").unwrapped
    obs, _ = env.reset(seed=2)
    expert = make_expert(env, seed=2)
    for _ in range(40):
        obs, *_ = env.step(expert(obs))
    snap = env.get_sim_state()
    a = np.array([0.3, -0.2, 0.1, 1.0], dtype=np.float32)
    first = [env.step(a)[0] for _ in range(10)]
    env.set_sim_state(snap)
    second = [env.step(a)[0] for _ in range(10)]
    for x, y in zip(first, second):
        for k in x:
            assert x[k].tobytes() == y[k].tobytes()


def test_covered_cube_is_invisible_and_gripper_drawn() -> None:
    env = make("CoverAndStack").unwrapped
    obs, _ = env.reset(seed=1)
    blue = lambda img: int(np.sum((img[..., 2] > 150) & (img[..., 0] < 100)))  # noqa: E731
    assert blue(obs["table"]) > 0
    expert = make_expert(env, seed=1)
    info = {"partial_success": False}
    while not info["partial_success"]:
        obs, _, _, _, info = env.step(expert(obs))
    assert blue(obs["table"]) == 0 and blue(obs["wrist"]) == 0
    # the gripper is drawn: moving it changes both views; opening it changes the wrist view
    w = env.world.copy()
    before = (w.render_table(), w.render_wrist())
    w.grip = w.grip + np.array([0.0, 0.0, 0.1])
    assert not np.array_equal(before[0], w.render_table())
    w2 = env.world.copy()
    w2.opening = 0.5
    assert not np.array_equal(before[1], w2.render_wrist())


def test_render_rgb_array() -> None:
    env = make("SwapCubes", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (256, 256 * 2 + 4, 3)


def test_expert_follows_resets() -> None:
    env = make("PickPlaceTwice")
    expert = make_expert(env, seed=0)
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            done = terminated or truncated
        assert info["success"]
    assert hamlet_sim.INSTRUCTIONS["PickPlaceTwice"] == INSTRUCTIONS["PickPlaceTwice"]


def test_scene_state_names_objects_and_sites() -> None:
    """The privileged scene vector: objects (x, y, height) in scene order, then sites (x, y)."""
    assert len(hamlet_sim.SCENE_NAMES) == 15
    env = make("SwapCubes")
    env.reset(seed=4)
    u = env.unwrapped
    s = u.scene_state()
    assert s.dtype == np.float32 and s.shape == (15,)
    blue, green = u.world.objects
    np.testing.assert_allclose(s[0:3], [blue.xy[0], blue.xy[1], 0.0], atol=1e-6)
    np.testing.assert_allclose(s[3:6], [green.xy[0], green.xy[1], 0.0], atol=1e-6)
    np.testing.assert_array_equal(s[6:9], 0.0)  # no third object
    for i, site in enumerate(u.world.sites):
        np.testing.assert_allclose(s[9 + 2 * i : 11 + 2 * i], site.xy, atol=1e-6)
    # Cover-and-Stack: the cups look alike, so the one nearest the cube comes first
    env = make("CoverAndStack")
    env.reset(seed=4)
    u = env.unwrapped
    s = u.scene_state()
    cube = u.world.objects[0].xy
    d1, d2 = (math.dist(cube, s[3:5]), math.dist(cube, s[6:8]))
    assert d1 < d2
    np.testing.assert_array_equal(s[9:], 0.0)  # no sites


@pytest.mark.parametrize("name", ["PickPlaceTwice", "SwapCubes"])
def test_place_jitter_puts_cubes_off_center_and_picks_them_up_there(name: str) -> None:
    """With place_jitter the expert puts every cube down within the jitter of its pad's center
    (not on it), the cube still rests on the pad, the next grasp of that cube is where it lies,
    and the episode succeeds. Without jitter every place is exactly on a pad's center."""
    from hamlet_sim.expert import MAX_PLACE_JITTER

    for jitter in (0.0, 0.05):
        env = make(name)
        env.reset(seed=3)
        w = env.unwrapped.world
        expert = make_expert(env, seed=3, place_jitter=jitter)
        offsets, grasp_errors = [], []
        info: dict = {}
        done = False
        while not done:
            held = w.held
            lying = [o.xy.copy() for o in w.objects]
            _, _, term, trunc, info = env.step(expert())
            done = term or trunc
            if held is not None and w.held is None:  # a release: where did the cube land?
                pad = min(w.sites, key=lambda st: float(np.hypot(*(st.xy - w.objects[held].xy))))
                offsets.append(w.objects[held].xy - pad.xy)
                assert w.in_site(held, pad.name)
            if held is None and w.held is not None:  # a grasp: were the fingers over where it lay?
                grasp_errors.append(float(np.hypot(*(lying[w.held] - w.grip[:2]))))
        assert info["success"]
        offsets = np.abs(np.array(offsets))
        assert len(offsets) >= 2
        if jitter == 0.0:
            assert offsets.max() == 0.0
        else:
            assert offsets.max() <= jitter + GRID and (offsets > 2 * GRID).any()
        assert len(grasp_errors) >= 2 and max(grasp_errors) <= 1e-9  # picked up where it was put
    with pytest.raises(ValueError, match="place_jitter must be in"):
        make_expert(make(name), place_jitter=MAX_PLACE_JITTER + 0.01)


def _cover_and_stack_releases(seed: int, cover_jitter: float) -> tuple[list[np.ndarray], list[list], np.ndarray, bool]:
    """The expert's Cover-and-Stack episode: where each released cup landed, the expert's plan
    (its operations, as planned), the cube's xy and whether it succeeded."""
    env = make("CoverAndStack")
    env.reset(seed=seed)
    w = env.unwrapped.world
    expert = make_expert(env, seed=seed, cover_jitter=cover_jitter)
    releases = []
    plan: list[list] = []
    info: dict = {}
    done = False
    while not done:
        held = w.held
        a = expert()
        if not plan:
            plan = [list(op) for op in expert._ops]  # the waits count down as they run
        _, _, term, trunc, info = env.step(a)
        done = term or trunc
        if held is not None and w.held is None:
            releases.append(w.objects[held].xy.copy())
    return releases, plan, w.objects[0].xy.copy(), bool(info["success"])


def test_cover_jitter_covers_off_centre_and_stacks_on_the_covering_cup() -> None:
    """cover_jitter: the covering cup lands off the cube's centre (within the jitter, and the
    episode still covers and succeeds) and the other cup exactly on the covering cup, not over
    the cube; without it both land on the cube's centre. The jitter has its own random stream:
    the plan's speeds and waits are those of the unjittered episode, only the two places move."""
    from hamlet_sim.expert import MAX_COVER_JITTER
    from hamlet_sim.world import COVER_TOL

    offsets = []
    for seed in range(8):
        (cover, stack), plan, cube, ok = _cover_and_stack_releases(seed, MAX_COVER_JITTER)
        assert ok
        off = np.abs(cover - cube)
        assert off.max() <= MAX_COVER_JITTER + GRID and float(np.hypot(*off)) <= COVER_TOL
        np.testing.assert_allclose(stack, cover, atol=1e-9)
        offsets.append(float(np.hypot(*off)))
        (c0, s0), plan0, cube0, ok0 = _cover_and_stack_releases(seed, 0.0)
        assert ok0
        np.testing.assert_allclose(cube0, cube, atol=1e-9)
        np.testing.assert_allclose(c0, cube, atol=1e-9)
        np.testing.assert_allclose(s0, cube, atol=1e-9)
        assert len(plan) == len(plan0)
        moved = 0
        for op, op0 in zip(plan, plan0):
            assert op[0] == op0[0]
            if op[0] == "move":
                assert op[2:] == op0[2:]  # the same speeds
                moved += not np.array_equal(op[1], op0[1])
            else:
                assert op == op0  # the same closes, opens and waits
        assert moved > 0
    assert max(offsets) > 0.01, offsets  # off-centre covers, not a grid's worth
    with pytest.raises(ValueError, match="cover_jitter must be in"):
        make_expert(make("CoverAndStack"), cover_jitter=MAX_COVER_JITTER + 0.01)


def _standoff_plan(seed: int, standoff: float, **kw: int) -> tuple[list[list], bool, list[tuple[bool, bool]]]:
    """The expert's Cover-and-Stack plan (as planned), whether it succeeded and, at each step that
    starts a stand-off's wait, whether the table and the wrist camera show the place (the cube, or
    the covering cup: the scene rendered again without it differs)."""
    env = make("CoverAndStack")
    env.reset(seed=seed)
    w = env.unwrapped.world
    expert = make_expert(env, seed=seed, standoff=standoff, **kw)
    plan: list[list] = []
    seen = []
    info: dict = {}
    done = False
    while not done:
        if plan and expert.phase < len(plan) and plan[expert.phase][0] == "wait" and plan[expert.phase - 1][0] == "move" \
                and w.held is not None and expert.phase not in {k for k, _ in seen}:
            covering = [i for i, o in enumerate(w.objects) if o.covers is not None]
            place = covering[0] if covering else next(i for i, o in enumerate(w.objects) if o.kind == "cube")
            table, wrist = w.render_table(), w.render_wrist()
            saved = w.objects[place].xy.copy()
            w.objects[place].xy = np.array([-5.0, -5.0])
            shown = (bool((table != w.render_table()).any()), bool((wrist != w.render_wrist()).any()))
            w.objects[place].xy = saved
            seen.append((expert.phase, shown))
        a = expert()
        if not plan:
            plan = [list(op) for op in expert._ops]  # the waits count down as they run
        _, _, term, trunc, info = env.step(a)
        done = term or trunc
    return plan, bool(info["success"]), [s for _, s in seen]


def test_standoff_stops_short_in_view_of_the_place_and_waits() -> None:
    """standoff: each cup's carry gets one more move, to a point the stand-off short of its place's
    hover pose on the line from where the last leg starts, and a wait there of STANDOFF_WAIT
    steps (a transit waypoint nearer the place than that is left out); from there the place
    shows in both cameras, and the episode still succeeds. Its own random stream: every other
    operation is the plain plan's, the same speeds and waits."""
    from hamlet_sim.expert import HOVER_Z, MAX_STANDOFF, MAX_STANDOFF_WAIT, STANDOFF_WAIT, STANDOFF_WAIT_SPREAD

    dropped = 0
    for seed in range(8):
        wait = STANDOFF_WAIT if seed % 2 else 10  # the default wait, and a longer one
        plan, ok, seen = _standoff_plan(seed, 0.15, standoff_wait=wait)
        plan0, ok0, _ = _standoff_plan(seed, 0.0)
        assert ok and ok0
        i = j = stand_offs = 0
        while j < len(plan0):
            op, op0 = plan[i], plan0[j]
            if op[0] == op0[0] and (op[0] != "move" or np.array_equal(op[1], op0[1])):
                assert op[2:] == op0[2:]  # the same speeds, closes, opens and waits
                i, j = i + 1, j + 1
            elif op[0] == "move" and plan[i + 1][0] == "wait":
                # a stand-off: a move, a wait, then the plain plan's move to the hover pose
                assert wait <= plan[i + 1][1] <= wait + STANDOFF_WAIT_SPREAD
                hover = plan[i + 2][1]
                assert plan[i + 2][0] == "move" and hover[2] == op[1][2] and abs(hover[2] - HOVER_Z) <= GRID
                assert abs(float(np.hypot(*(hover[:2] - op[1][:2]))) - 0.15) <= 2 * GRID
                stand_offs += 1
                i += 2
            else:
                # a waypoint left out: within the stand-off of the place, and a stand-off follows
                assert op0[0] == "move" and op0[1][2] >= HOVER_Z - GRID and plan0[j + 1][0] == "move"
                assert float(np.hypot(*(plan0[j + 1][1][:2] - op0[1][:2]))) <= 0.15 + GRID
                dropped += 1
                j += 1
        assert i == len(plan)
        assert stand_offs == 2 and len(seen) == 2 and all(table and wrist for table, wrist in seen), seen
    assert dropped > 0  # the seeds include carries whose waypoint was too near
    with pytest.raises(ValueError, match="standoff must be in"):
        make_expert(make("CoverAndStack"), standoff=MAX_STANDOFF + 0.01)
    with pytest.raises(ValueError, match="standoff_wait must be in"):
        make_expert(make("CoverAndStack"), standoff=0.15, standoff_wait=MAX_STANDOFF_WAIT + 1)


def _carry_detours(name: str, seed: int, **kw: float) -> tuple[list[float], list[np.ndarray], bool]:
    """The expert's episode: per carry (grasp to release), the largest distance of the
    gripper's xy path from the straight line between the grasp and the release points; and
    the actions, and whether it succeeded."""
    env = make(name)
    env.reset(seed=seed)
    w = env.unwrapped.world
    expert = make_expert(env, seed=seed, **kw)
    detours, actions, path = [], [], []
    info: dict = {}
    done = False
    while not done:
        held = w.held
        a = expert()
        actions.append(a)
        _, _, term, trunc, info = env.step(a)
        done = term or trunc
        if w.held is not None:
            path.append(w.grip[:2].copy())
        if held is not None and w.held is None:
            p = np.array(path)
            d = p[-1] - p[0]
            n = float(np.hypot(*d))
            if n > 0.1:  # a transit (the expert makes no waypoint on shorter moves)
                detours.append(float(np.abs((p - p[0]) @ np.array([-d[1], d[0]]) / n).max()))
            path = []
    return detours, actions, bool(info["success"])


@pytest.mark.parametrize("name", ["CoverAndStack", "SwapCubes"])
def test_waypoint_offset_zero_carries_in_a_straight_line_and_changes_nothing_else(name: str) -> None:
    """waypoint_offset=0: every carry goes straight from the grasp to the place (off the line by
    the controller's grid at most), and the episode still succeeds; the default detours, and
    passing the default explicitly is the same episode."""
    from hamlet_sim.expert import MAX_WAYPOINT_OFFSET, WAYPOINT_OFFSET

    straight, _, ok = _carry_detours(name, 3, waypoint_offset=0.0)
    assert ok and len(straight) >= 2
    assert max(straight) <= 2 * GRID, straight
    default, acts, ok = _carry_detours(name, 3)
    assert ok and max(default) > 0.01, default
    _, same, _ = _carry_detours(name, 3, waypoint_offset=WAYPOINT_OFFSET)
    assert len(same) == len(acts) and all(np.array_equal(a, b) for a, b in zip(acts, same))
    with pytest.raises(ValueError, match="waypoint_offset must be in"):
        make_expert(make(name), waypoint_offset=MAX_WAYPOINT_OFFSET + 0.01)
