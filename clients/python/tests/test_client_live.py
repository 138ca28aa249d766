"""``hamlet_client`` against a live ``hamlet serve`` (the ``server`` fixture in conftest.py).

These tests skip with the reason when the server binary cannot be built or exits before serving,
unless ``HAMLET_LIVE=1`` (then they fail). They assume the built-in default model.
"""

from __future__ import annotations

import threading
import urllib.request
from typing import Any

import grpc
import numpy as np
import pytest

from hamlet_client import (
    EpisodeExists,
    EpisodeNotFound,
    InvalidObservation,
    PolicyClient,
    StepConflict,
    encode_image,
    encode_tensor,
)
from hamlet_client._proto.hamlet.v1 import policy_pb2 as pb
from hamlet_client._proto.hamlet.v1 import policy_pb2_grpc as pb_grpc

pytestmark = pytest.mark.live

# the simulator's PickPlaceTwice instruction: the default model's tokenizer knows its words
INSTRUCTION = "pick up the cube and place it on the other side, twice, then return"


def observation(t: int, seed: int = 0) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """A valid observation for the default embodiment, different for every (seed, t)."""
    rng = np.random.default_rng(seed * 10_000 + t)
    images = {c: rng.integers(0, 256, (64, 64, 3), dtype=np.uint8) for c in ("table", "wrist")}
    state = rng.uniform(-1, 1, 4).astype(np.float32)
    return images, state


def instruction(client: PolicyClient) -> str:
    """An instruction the served tokenizer knows (the first one the server lists, if any)."""
    meta = client.metadata()
    return meta.instructions[0] if meta.instructions else INSTRUCTION


def run(client: PolicyClient, episode_id: str, steps: int, *, stream: bool = False, seed: int = 0) -> list[np.ndarray]:
    start = client.stream_episode if stream else client.start_episode
    with start(instruction(client), episode_id=episode_id) as ep:
        return [ep.act(*observation(t, seed)) for t in range(steps)]


def test_health_serving(live_client: PolicyClient) -> None:
    assert live_client.health() == "SERVING"


def test_metadata_is_default_model(live_client: PolicyClient) -> None:
    meta = live_client.metadata()
    assert meta.model_name
    assert [(c.name, c.height, c.width) for c in meta.cameras] == [("table", 64, 64), ("wrist", 64, 64)]
    # the built-in model is served 4 actions per call (its config's action_head.actions_per_call)
    assert (meta.state_dim, meta.action_dim, meta.action_horizon) == (4, 4, 4)
    assert (meta.history_length, meta.moment_tokens, meta.memory_mode) == (8, 4, "hamlet")
    assert len(meta.state_names) in (0, 4) and len(meta.action_names) in (0, 4)


def test_whole_episode(live_client: PolicyClient) -> None:
    ep = live_client.start_episode(instruction(live_client))
    assert ep.id and ep.history_length == 8
    filled = []
    # 4 of 16 actions per call: the history reads every 4th call (16 steps apart, as trained)
    stride = 4
    steps = ep.history_length * stride + 2  # past the point where the window is full
    for t in range(steps):
        actions = ep.act(*observation(t))
        assert actions.shape == (4, 4) and actions.dtype == np.float32
        assert np.all(np.isfinite(actions))
        assert ep.step == t + 1 and ep.last.step == t and ep.last_replayed is False
        assert ep.last_timing.total_ms > 0
        filled.append(ep.last.history_filled)
    assert filled == [min(t // stride + 1, 8) for t in range(steps)]
    assert ep.end() == steps
    with pytest.raises(EpisodeNotFound) as err:
        live_client.end_episode(ep.id)
    assert "ended" in err.value.details.lower()


def test_same_id_is_reproducible(live_client: PolicyClient) -> None:
    a = run(live_client, "live-repro", 3)
    b = run(live_client, "live-repro", 3)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, atol=1e-6, rtol=0)


def test_retry_is_replayed_and_does_not_touch_memory(server: str, live_client: PolicyClient) -> None:
    reference = run(live_client, "live-replay", 3)
    stub = pb_grpc.PolicyServiceStub(grpc.insecure_channel(server))
    stub.StartEpisode(pb.StartEpisodeRequest(instruction=instruction(live_client), episode_id="live-replay"), timeout=60)

    def request(t: int) -> pb.ActRequest:
        images, state = observation(t)
        return pb.ActRequest(
            episode_id="live-replay", step=t,
            observation=pb.Observation(images={k: encode_image(v) for k, v in images.items()}, state=encode_tensor(state)),
        )

    stub.Act(request(0), timeout=60)
    first = stub.Act(request(1), timeout=60)
    retry = stub.Act(request(1), timeout=60)
    assert not first.replayed and retry.replayed
    assert retry.step == 1 and retry.actions == first.actions
    third = stub.Act(request(2), timeout=60)
    assert not third.replayed
    actions = np.frombuffer(third.actions.data, "<f4").reshape(list(third.actions.shape))
    np.testing.assert_allclose(actions, reference[2], atol=1e-6, rtol=0)  # the replay left memory alone
    assert stub.EndEpisode(pb.EndEpisodeRequest(episode_id="live-replay"), timeout=60).steps == 3


def test_step_conflicts(live_client: PolicyClient) -> None:
    with live_client.start_episode(instruction(live_client)) as ep:
        ep.act(*observation(0))
        ep.act(*observation(1))
        ep._step = 1  # resend step 1 with another observation
        with pytest.raises(StepConflict) as err:
            ep.act(*observation(7))
        assert err.value.code == grpc.StatusCode.FAILED_PRECONDITION and err.value.expected_step == 2
        ep._step = 5  # skip ahead
        with pytest.raises(StepConflict) as err:
            ep.act(*observation(5))
        assert err.value.expected_step == 2
        ep._step = 2
        ep.act(*observation(2))


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda im, st: (dict(im, wrist=np.zeros((32, 32, 3), np.uint8)), st), "wrist"),
        (lambda im, st: (dict(im, table=np.zeros((64, 48, 3), np.uint8)), st), "table"),
        (lambda im, st: ({"table": im["table"]}, st), "wrist"),
        (lambda im, st: (dict(im, side=im["table"]), st), "side"),
        (lambda im, st: (im, st[:3]), "state"),
        (lambda im, st: (im, np.array([0, np.nan, 0, 0], np.float32)), "state"),
    ],
    ids=["small-wrist", "narrow-table", "missing-wrist", "extra-camera", "short-state", "nan-state"],
)
def test_invalid_observation_names_the_field(live_client: PolicyClient, mutate: Any, needle: str) -> None:
    with live_client.start_episode(instruction(live_client)) as ep:
        images, state = mutate(*observation(0))
        with pytest.raises(InvalidObservation) as err:
            ep.act(images, state)
        assert err.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert needle in err.value.details
        assert ep.step == 0
        ep.act(*observation(0))  # the episode is still usable


def test_unknown_episode(live_client: PolicyClient) -> None:
    from hamlet_client import Episode

    with pytest.raises(EpisodeNotFound) as err:
        Episode(live_client, "no-such-episode", INSTRUCTION, 4).act(*observation(0))
    assert err.value.code == grpc.StatusCode.NOT_FOUND
    with pytest.raises(EpisodeNotFound):
        live_client.end_episode("no-such-episode")


def test_live_id_reuse_and_empty_instruction(live_client: PolicyClient) -> None:
    with live_client.start_episode(instruction(live_client), episode_id="live-dup"):
        with pytest.raises(EpisodeExists):
            live_client.start_episode(instruction(live_client), episode_id="live-dup")
    with pytest.raises(InvalidObservation, match="instruction"):
        live_client.start_episode("")


def test_streaming_equals_unary(live_client: PolicyClient) -> None:
    unary = run(live_client, "live-stream", 4)
    streamed = run(live_client, "live-stream", 4, stream=True)
    for a, b in zip(unary, streamed):
        np.testing.assert_allclose(a, b, atol=1e-6, rtol=0)


def test_png_equals_raw(server: str, live_client: PolicyClient) -> None:
    raw = run(live_client, "live-png", 2)
    with PolicyClient(server, timeout=60.0, image_format="png") as png_client:
        png = run(png_client, "live-png", 2)
    for a, b in zip(raw, png):
        np.testing.assert_allclose(a, b, atol=1e-6, rtol=0)


def test_concurrent_episodes_match_sequential(server: str, live_client: PolicyClient) -> None:
    ids = [f"live-conc-{i}" for i in range(4)]
    sequential = {eid: run(live_client, eid, 3, seed=i) for i, eid in enumerate(ids)}
    concurrent: dict[str, list[np.ndarray]] = {}
    errors: list[BaseException] = []

    def worker(i: int, eid: str) -> None:
        try:
            with PolicyClient(server, timeout=120.0) as c:
                concurrent[eid] = run(c, eid, 3, seed=i)
        except BaseException as err:  # noqa: BLE001
            errors.append(err)

    threads = [threading.Thread(target=worker, args=(i, eid)) for i, eid in enumerate(ids)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=600)
    assert not errors, errors
    for eid in ids:
        for a, b in zip(sequential[eid], concurrent[eid]):
            np.testing.assert_allclose(a, b, atol=1e-4, rtol=0)  # batching may reorder float sums


def test_metrics_endpoint(live_server: Any, live_client: PolicyClient) -> None:
    run(live_client, "live-metrics", 1)
    with urllib.request.urlopen(f"http://{live_server.metrics_target}/metrics", timeout=10) as resp:
        text = resp.read().decode()
    assert "hamlet_act_duration_seconds" in text
    assert "hamlet_requests_total" in text
