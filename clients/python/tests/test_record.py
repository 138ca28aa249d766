"""hamlet_sim.record writes the LeRobot v2.1 layout; read it back with pyarrow."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from hamlet_sim import INSTRUCTIONS, SCENE_NAMES, make, make_expert
from hamlet_sim.record import MISS_RADIUS, NOISE_FRACTION, main

TASK = "CoverAndStack"  # the shortest expert episodes


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "cover"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet"]) == 0
    return out


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_info_json(dataset: Path) -> None:
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v2.1"
    assert info["fps"] == 10
    assert info["total_episodes"] == 2 and info["total_tasks"] == 1
    assert info["chunks_size"] == 1000 and info["total_chunks"] == 1
    assert info["data_path"] == "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
    assert info["splits"] == {"train": "0:2"}
    f = info["features"]
    for cam in ("table", "wrist"):
        assert f[f"observation.images.{cam}"] == {
            "dtype": "image",
            "shape": [64, 64, 3],
            "names": ["height", "width", "channel"],
        }
    assert f["observation.state"] == {"dtype": "float32", "shape": [4], "names": ["x", "y", "z", "gripper"]}
    assert f["action"] == {"dtype": "float32", "shape": [4], "names": ["dx", "dy", "dz", "gripper"]}
    assert f["observation.environment_state"] == {"dtype": "float32", "shape": [15], "names": list(SCENE_NAMES)}
    assert f["timestamp"]["dtype"] == "float32"
    for k in ("frame_index", "episode_index", "index", "task_index"):
        assert f[k]["dtype"] == "int64" and f[k]["shape"] == [1]
    episodes = _jsonl(dataset / "meta" / "episodes.jsonl")
    assert info["total_frames"] == sum(e["length"] for e in episodes)


def test_tasks_and_episodes(dataset: Path) -> None:
    assert _jsonl(dataset / "meta" / "tasks.jsonl") == [{"task_index": 0, "task": INSTRUCTIONS[TASK]}]
    episodes = _jsonl(dataset / "meta" / "episodes.jsonl")
    assert [e["episode_index"] for e in episodes] == [0, 1]
    for e in episodes:
        assert e["tasks"] == [INSTRUCTIONS[TASK]] and e["length"] > 50


def test_parquet_columns_and_values(dataset: Path) -> None:
    episodes = _jsonl(dataset / "meta" / "episodes.jsonl")
    offset = 0
    for e in episodes:
        path = dataset / "data" / "chunk-000" / f"episode_{e['episode_index']:06d}.parquet"
        table = pq.read_table(path)
        schema = table.schema
        image_type = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
        assert schema.field("observation.images.table").type == image_type
        assert schema.field("observation.images.wrist").type == image_type
        assert schema.field("observation.state").type == pa.list_(pa.float32())
        assert schema.field("action").type == pa.list_(pa.float32())
        assert schema.field("timestamp").type == pa.float32()
        for k in ("frame_index", "episode_index", "index", "task_index"):
            assert schema.field(k).type == pa.int64()
        assert b"huggingface" in schema.metadata
        n = table.num_rows
        assert n == e["length"]
        d = table.to_pydict()
        assert d["frame_index"] == list(range(n))
        assert d["episode_index"] == [e["episode_index"]] * n
        assert d["index"] == list(range(offset, offset + n))
        assert d["task_index"] == [0] * n
        np.testing.assert_allclose(d["timestamp"], np.arange(n) / 10, atol=1e-5)
        assert all(len(s) == 4 for s in d["observation.state"]) and all(len(a) == 4 for a in d["action"])
        # the first frame is the seeded reset observation, and the first action is the expert's
        env = make(TASK)
        obs, _ = env.reset(seed=7 + e["episode_index"])
        expert = make_expert(env, seed=7 + e["episode_index"])
        for cam in ("table", "wrist"):
            img = np.asarray(Image.open(io.BytesIO(d[f"observation.images.{cam}"][0]["bytes"])))
            assert img.dtype == np.uint8 and img.shape == (64, 64, 3)
            np.testing.assert_array_equal(img, obs[cam])
            assert d[f"observation.images.{cam}"][0]["path"].endswith(".png")
        np.testing.assert_array_equal(np.asarray(d["observation.state"][0], dtype=np.float32), obs["state"])
        np.testing.assert_array_equal(np.asarray(d["action"][0], dtype=np.float32), expert(obs))
        assert schema.field("observation.environment_state").type == pa.list_(pa.float32())
        np.testing.assert_array_equal(
            np.asarray(d["observation.environment_state"][0], dtype=np.float32), env.unwrapped.scene_state()
        )
        # the scene vector follows the episode: the nearest cup (object 1) ends over the cube
        # (object 0), the other cup (object 2) stacked on it, off the table
        last = np.asarray(d["observation.environment_state"][-1])
        np.testing.assert_allclose(last[3:5], last[0:2], atol=0.04)
        np.testing.assert_allclose(last[6:8], last[3:5], atol=0.04)
        assert last[8] > 0.0 and last[2] == 0.0
        offset += n


def test_episode_stats(dataset: Path) -> None:
    rows = _jsonl(dataset / "meta" / "episodes_stats.jsonl")
    episodes = _jsonl(dataset / "meta" / "episodes.jsonl")
    assert [r["episode_index"] for r in rows] == [0, 1]
    for r, e in zip(rows, episodes):
        st = r["stats"]
        for cam in ("table", "wrist"):
            s = st[f"observation.images.{cam}"]
            for k in ("min", "max", "mean", "std"):
                a = np.asarray(s[k])
                assert a.shape == (3, 1, 1) and np.all((0.0 <= a) & (a <= 1.0)), k
            assert s["count"] == [e["length"]]
        for key in ("observation.state", "action"):
            s = st[key]
            assert all(np.asarray(s[k]).shape == (4,) for k in ("min", "max", "mean", "std"))
            assert np.all(np.asarray(s["min"]) <= np.asarray(s["mean"]))
            assert np.all(np.asarray(s["mean"]) <= np.asarray(s["max"]))
        assert st["frame_index"]["min"] == [0] and st["frame_index"]["max"] == [e["length"] - 1]
    stats = json.loads((dataset / "meta" / "stats.json").read_text())
    assert stats["observation.state"]["count"] == [sum(e["length"] for e in episodes)]


def test_refuses_to_overwrite(dataset: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--task", TASK, "--episodes", "1", "--out", str(dataset), "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err


def test_first_frames_keeps_each_demonstration_s_opening(dataset: Path, tmp_path: Path) -> None:
    """--first-frames N: the same demonstrations as a full recording, cut after N frames."""
    out = tmp_path / "approach"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet", "--first-frames", "5"]) == 0
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["total_frames"] == 10
    assert [e["length"] for e in _jsonl(out / "meta" / "episodes.jsonl")] == [5, 5]
    for k in range(2):
        name = f"data/chunk-000/episode_{k:06d}.parquet"
        cut, full = pq.read_table(out / name).to_pydict(), pq.read_table(dataset / name).to_pydict()
        assert cut["action"] == full["action"][:5]
        assert cut["observation.state"] == full["observation.state"][:5]


def test_first_frames_must_be_positive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--first-frames", "0"])
    assert "--first-frames must be at least 1" in capsys.readouterr().err


def test_action_noise_records_the_expert_s_corrections(dataset: Path, tmp_path: Path) -> None:
    """--action-noise σ: the states come from executing the expert's command plus noise, the
    recorded actions are the expert's own at those states, and every demonstration succeeds."""
    out = tmp_path / "dart"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet", "--action-noise", "0.3"]) == 0
    for k in range(2):
        name = f"data/chunk-000/episode_{k:06d}.parquet"
        noisy, clean = pq.read_table(out / name).to_pydict(), pq.read_table(dataset / name).to_pydict()
        assert noisy["observation.state"] != clean["observation.state"]  # another trajectory
        # Replay: the same noise stream on the recorded actions reproduces the recorded states,
        # and a fresh expert answers each of those states with the recorded action.
        env = make(TASK)
        obs, _ = env.reset(seed=7 + k)
        expert = make_expert(env, seed=7 + k)
        rng = np.random.default_rng([7 + k, 0xDA27])
        differs = 0
        for state, action in zip(noisy["observation.state"], noisy["action"]):
            np.testing.assert_array_equal(obs["state"], np.asarray(state, dtype=np.float32))
            label = np.asarray(action, dtype=np.float32)
            np.testing.assert_array_equal(expert(obs), label)
            executed = label.copy()
            # grasps and releases are not perturbed, moves half of the time
            if np.any(label[:3] != 0.0) and rng.random() < NOISE_FRACTION:
                executed[:3] = np.clip(label[:3] + rng.normal(0.0, 0.3, 3), -1.0, 1.0)
            differs += int(not np.array_equal(executed, label))
            obs, _, terminated, truncated, info = env.step(executed)
        assert terminated and info["success"] and differs > 0


def test_miss_rate_records_recoveries_from_missed_grasps(dataset: Path, tmp_path: Path) -> None:
    """--miss-rate 1: every grasp is first missed on purpose (the fingers close on nothing, away
    from the object), the recorded actions there already lead back (open, move towards the
    object), the expert then grasps from there, and the demonstrations succeed."""
    out = tmp_path / "miss"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet", "--miss-rate", "1"]) == 0
    assert json.loads((out / "meta" / "info.json").read_text())["total_episodes"] == 2  # only successes are kept
    for k in range(2):
        name = f"data/chunk-000/episode_{k:06d}.parquet"
        clean = np.asarray(pq.read_table(dataset / name).to_pydict()["observation.state"])
        assert not np.any(clean[:, 3] == 0.0)  # a nominal demonstration never closes on nothing
        t = pq.read_table(out / name).to_pydict()
        state, action = np.asarray(t["observation.state"]), np.asarray(t["action"])
        closed_on_nothing = np.flatnonzero(state[:, 3] == 0.0)
        starts = [int(i) for i in closed_on_nothing if i - 1 not in closed_on_nothing]
        assert len(starts) == 2  # Cover-and-Stack grasps two cups: two misses
        for i in starts:
            # the next close starts at the real grasp pose: fully open, commanding a close
            j = next(j for j in range(i, len(state)) if state[j, 3] == 1.0 and action[j, 3] > 0)
            miss = state[j, :2] - state[i, :2]
            assert MISS_RADIUS[0] - 1e-3 <= np.hypot(*miss) <= MISS_RADIUS[1] + 1e-3
            assert state[i, 2] < 0.15  # low, where the grasp should have been
            assert action[i, 3] < 0  # the label opens the fingers ...
            assert np.dot(action[i, :2], miss) > 0  # ... and heads for the object


def test_miss_open_records_recoveries_from_open_descents_beside_the_object(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--miss-rate 1 --miss-open: every grasp first descends open beside its cup (never closing on
    nothing), down to MISS_OPEN_DROP below the grasp pose; the labels there head for the cup, the
    expert grasps from there, and the demonstrations succeed. Without --miss-rate it is refused."""
    from hamlet_sim.record import MISS_OPEN_DROP
    from hamlet_sim.world import GRASP_Z

    out = tmp_path / "miss-open"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet", "--miss-rate", "1", "--miss-open"]) == 0
    for k in range(2):
        t = pq.read_table(out / f"data/chunk-000/episode_{k:06d}.parquet").to_pydict()
        state, action = np.asarray(t["observation.state"]), np.asarray(t["action"])
        scene = np.asarray(t["observation.environment_state"])
        assert not np.any(state[:, 3] == 0.0)  # never closed on nothing
        beside = []  # frames open, low and 0.035-0.065 from a cup on the table
        for i, (st, e) in enumerate(zip(state, scene)):
            for c in (1, 2):
                d = float(np.hypot(*(e[3 * c:3 * c + 2] - st[:2])))
                if st[3] == 1.0 and st[2] <= GRASP_Z["cup"] + 1e-6 and MISS_RADIUS[0] - 1e-3 <= d <= MISS_RADIUS[1] + 1e-3:
                    beside.append((i, c))
        cups = {c for _, c in beside}
        assert cups == {1, 2}, beside  # both grasps staged
        assert min(state[i, 2] for i, _ in beside) >= GRASP_Z["cup"] - MISS_OPEN_DROP - 1e-6
        for i, c in beside:
            to_cup = scene[i, 3 * c:3 * c + 2] - state[i, :2]
            assert np.dot(action[i, :2], to_cup) > 0  # the label heads for the cup
    assert main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--quiet", "--miss-open"]) == 2
    assert "miss_open shapes the staged grasp misses; it needs miss_rate > 0" in capsys.readouterr().err


def _carried(state: np.ndarray, scene: np.ndarray) -> np.ndarray:
    """Per frame, the index of the object the gripper carries (off the table, at the fingers), or -1."""
    carried = np.full(len(state), -1)
    for i, (s, e) in enumerate(zip(state, scene)):
        for c in range(3):
            o = e[3 * c:3 * c + 3]
            if o[2] > 0.005 and np.hypot(*(o[:2] - s[:2])) < 1e-3:
                carried[i] = c
    return carried


def _low_carries_beside_the_cube(t: dict) -> list[int]:
    """Frames of a Cover-and-Stack episode where a carried cup is low (gripper below 0.2) and
    more than 0.035 from the cube in x/y, i.e. short of both places (the stack goes on the cup
    that covers the cube, within COVER_TOL of it)."""
    state, scene = np.asarray(t["observation.state"]), np.asarray(t["observation.environment_state"])
    carried = _carried(state, scene)
    return [i for i, (s, e) in enumerate(zip(state, scene))
            if carried[i] in (1, 2)  # the cups; object 0 is the cube
            and s[2] < 0.2 and 0.035 < np.hypot(*(e[3 * carried[i]:3 * carried[i] + 2] - e[0:2])) < 0.12]


def test_place_miss_rate_records_corrections_short_of_the_places(dataset: Path, tmp_path: Path) -> None:
    """--place-miss-rate 1: every cup place first descends short of its place (where a served
    policy lets go), the recorded actions there keep the cup and head for the place, and the
    demonstrations still succeed. A nominal demonstration never carries a cup low beside it."""
    out = tmp_path / "place-miss"
    assert main(["--task", TASK, "--episodes", "2", "--seed", "7", "--out", str(out), "--quiet",
                 "--place-miss-rate", "1"]) == 0
    assert json.loads((out / "meta" / "info.json").read_text())["total_episodes"] == 2  # only successes are kept
    for k in range(2):
        name = f"data/chunk-000/episode_{k:06d}.parquet"
        assert _low_carries_beside_the_cube(pq.read_table(dataset / name).to_pydict()) == []
        t = pq.read_table(out / name).to_pydict()
        low = _low_carries_beside_the_cube(t)
        assert len(low) >= 2
        state, scene, action = (np.asarray(t[c]) for c in ("observation.state", "observation.environment_state", "action"))
        for i in low:
            assert action[i, 3] > 0  # the label keeps the cup ...
            to_cube = scene[i, 0:2] - state[i, :2]
            assert np.dot(action[i, :2], to_cube) > 0.7 * np.hypot(*action[i, :2]) * np.hypot(*to_cube)  # ... and heads for the place


def _low_carries_short_of_their_release(t: dict) -> tuple[int, list[tuple[int, np.ndarray]]]:
    """For any task: the number of places in an episode (a carried object let go), and the frames
    where an object is carried low (gripper below 0.2) 0.015-0.12 in x/y from where it is let go
    (the feedback expert lets go within 0.01 of the place, the scripted expert on it),
    each with that release point."""
    state, scene = np.asarray(t["observation.state"]), np.asarray(t["observation.environment_state"])
    carried = _carried(state, scene)
    releases = [i for i in range(1, len(state)) if carried[i - 1] >= 0 and carried[i] != carried[i - 1]]
    frames = []
    for i in range(len(state)):
        if carried[i] < 0 or state[i, 2] >= 0.2:
            continue
        r = next((r for r in releases if r > i), None)
        if r is None:
            continue  # still carried when the episode ended
        point = state[r - 1, :2]  # where the fingers opened
        if 0.015 < np.hypot(*(point - state[i, :2])) < 0.12:
            frames.append((i, point))
    return len(releases), frames


def test_place_miss_rate_stages_cube_places_short_too(tmp_path: Path) -> None:
    """--place-miss-rate applies to every place, cubes as well as cups: each of Swap Cubes' three
    cube places first comes down short of its place, and the labels there keep the cube and head
    for the place; the nominal demonstration never carries a cube low beside its place."""
    runs = {}
    for rate in ("0", "1"):
        out = tmp_path / f"swap-{rate}"
        assert main(["--task", "SwapCubes", "--episodes", "1", "--seed", "7", "--out", str(out), "--quiet",
                     "--place-miss-rate", rate]) == 0
        runs[rate] = pq.read_table(out / "data/chunk-000/episode_000000.parquet").to_pydict()
    places, frames = _low_carries_short_of_their_release(runs["0"])
    assert places == 3 and frames == []
    places, frames = _low_carries_short_of_their_release(runs["1"])
    assert places == 3
    state, action = np.asarray(runs["1"]["observation.state"]), np.asarray(runs["1"]["action"])
    assert len({next(r for r in range(i, len(state)) if action[r, 3] < 0) for i, _ in frames}) == 3  # every place
    for i, point in frames:
        assert action[i, 3] > 0  # the label keeps the cube ...
        to_place = point - state[i, :2]
        assert np.dot(action[i, :2], to_place) > 0.7 * np.hypot(*action[i, :2]) * np.hypot(*to_place)  # ... and heads for the place


def test_cover_jitter_records_off_centre_covers_with_the_stack_on_the_cup(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--cover-jitter: in the recorded scene the covering cup ends off the cube's centre (still
    within COVER_TOL) and the other cup is put down exactly over it; settings the expert cannot
    demonstrate are refused by name."""
    from hamlet_sim.world import COVER_TOL

    out = tmp_path / "cj"
    assert main(["--task", TASK, "--episodes", "3", "--seed", "7", "--out", str(out), "--quiet", "--cover-jitter", "0.02"]) == 0
    offsets = []
    for k in range(3):
        t = pq.read_table(out / f"data/chunk-000/episode_{k:06d}.parquet").to_pydict()
        last = np.asarray(t["observation.environment_state"][-1])  # before the stack's release
        cube, cups = last[0:2], (last[3:5], last[6:8])
        cover, stack = sorted(cups, key=lambda c: float(np.hypot(*(c - cube))))
        offsets.append(float(np.hypot(*(cover - cube))))
        assert offsets[-1] <= COVER_TOL
        np.testing.assert_allclose(stack, cover, atol=1e-6)
    assert max(offsets) > 0.005, offsets
    for flags, message in (
        (["--cover-jitter", "0.03"], "cover_jitter must be in [0, 0.02]"),
        (["--cover-jitter", "0.01", "--place-miss-rate", "1"], "cannot be combined with place_miss_rate"),
    ):
        assert main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--quiet", *flags]) == 2
        assert message in capsys.readouterr().err
    assert main(["--task", "SwapCubes", "--episodes", "1", "--out", str(tmp_path / "y"), "--quiet", "--cover-jitter", "0.01"]) == 2
    assert "cover_jitter applies only to CoverAndStack, not 'SwapCubes'" in capsys.readouterr().err


def test_standoff_records_a_wait_short_of_each_cup_place(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--standoff: the recorded carries stop and wait (zero x/y/z actions with a cup held) about
    the stand-off from where the cup is then put down; the plain recording has no such wait;
    other tasks and out-of-range distances are refused by name."""
    waits = {}
    for flags in ([], ["--standoff", "0.15"]):
        out = tmp_path / f"so{len(flags)}"
        assert main(["--task", TASK, "--episodes", "2", "--seed", "3", "--out", str(out), "--quiet", *flags]) == 0
        found = []
        for k in range(2):
            t = pq.read_table(out / f"data/chunk-000/episode_{k:06d}.parquet").to_pydict()
            state, action = np.asarray(t["observation.state"]), np.asarray(t["action"])
            scene = np.asarray(t["observation.environment_state"])
            for i in range(len(action)):
                held_still = action[i, 3] > 0 and not action[i, :3].any() and state[i, 3] < 1.0
                release = next((r for r in range(i, len(action)) if action[r, 3] < 0), None)
                if held_still and release is not None and state[i, 2] > 0.25:  # high: not a grasp's wait
                    found.append(float(np.hypot(*(state[release, :2] - state[i, :2]))))
        waits[len(flags)] = found
    assert not waits[0]
    assert waits[2] and all(abs(d - 0.15) < 0.01 for d in waits[2]), waits[2]
    for flags, message in (
        (["--standoff", "0.3"], "standoff must be in [0, 0.2]"),
        (["--standoff", "0.1", "--standoff-wait", "17"], "standoff_wait must be in [0, 16]"),
        (["--standoff-wait", "8"], "standoff_wait is the wait at a stand-off; it needs standoff > 0"),
    ):
        assert main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--quiet", *flags]) == 2
        assert message in capsys.readouterr().err
    assert main(["--task", "SwapCubes", "--episodes", "1", "--out", str(tmp_path / "y"), "--quiet", "--standoff", "0.1"]) == 2
    assert "standoff applies only to CoverAndStack (its two cup places), not 'SwapCubes'" in capsys.readouterr().err


def test_action_noise_must_be_a_fraction(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--action-noise", "-0.1"])
    assert "--action-noise must be in [0, 1]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--miss-rate", "1.5"])
    assert "--miss-rate must be in [0, 1]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--place-jitter", "0.2"])
    assert "--place-jitter must be in [0, 0.06]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--place-miss-rate", "2"])
    assert "--place-miss-rate must be in [0, 1]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--waypoint-offset", "-0.01"])
    assert "--waypoint-offset must be in [0, 0.2]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", TASK, "--episodes", "1", "--out", str(tmp_path / "x"), "--settle", "-1"])
    assert "--settle must be at least 0" in capsys.readouterr().err


def test_gives_up_when_the_expert_keeps_failing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Settings under which no demonstration succeeds end with an error, not an endless loop."""
    import hamlet_sim.record as rec

    calls = []

    def failing(env, seed, action_noise=0.0, miss_rate=0.0, place_jitter=0.0, place_miss_rate=0.0, waypoint_offset=0.06, settle=0, cover_jitter=0.0, miss_open=False, standoff=0.0, standoff_wait=2):  # type: ignore[no-untyped-def]
        calls.append(seed)
        return [], [], {"success": False}, []

    monkeypatch.setattr(rec, "rollout_expert", failing)
    assert main(["--task", TASK, "--episodes", "3", "--seed", "5", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert calls == list(range(5, 15))  # max(10, episodes) seeds tried
    assert "the expert failed on 10 of 10 seeds from 5" in capsys.readouterr().err


def test_settle_goes_on_to_the_exact_ready_pose_and_holds() -> None:
    """--settle N: the same episode, then N more recorded steps that end on the ready pose itself
    (the task counts it reached 0.03 away) with the gripper still; the success stays."""
    from hamlet_sim.record import rollout_expert
    from hamlet_sim.world import READY_POSE, snap

    env = make("PickPlaceTwice")
    obs0, act0, info0, _ = rollout_expert(env, 3)
    obs1, act1, info1, scenes1 = rollout_expert(env, 3, settle=20)
    n = len(act0)
    assert info0["success"] and info1["success"]
    assert len(act1) == len(obs1) == len(scenes1) == n + 20
    assert all(np.array_equal(a, b) for a, b in zip(act0, act1[:n]))
    # the success step still moves (why the option exists); the settled steps end still, at the pose
    assert np.any(act0[-1][:3] != 0.0)
    assert np.array_equal(env.unwrapped.world.grip, snap(READY_POSE))  # the pose on the sim's grid
    assert np.all(np.stack(act1[-5:])[:, :3] == 0.0)
    assert not np.array_equal(obs1[n]["state"][:3], snap(READY_POSE))  # the first settled frame is short of it
    env.close()
