"""Unit tests of ``hamlet_client`` against the in-process fake ``PolicyService`` (no real server)."""

from __future__ import annotations

from concurrent import futures
from typing import Any

import grpc
import numpy as np
import pytest

from conftest import FakePolicyService, FakeServer, _free_port
from hamlet_client import (
    DeadlineExceeded,
    Episode,
    EpisodeExists,
    EpisodeNotFound,
    HamletError,
    InvalidObservation,
    PolicyClient,
    PolicyMetadata,
    ProtocolError,
    ServerBusy,
    ServerUnavailable,
    StepConflict,
    Timing,
    decode_image,
    decode_tensor,
    encode_image,
    encode_tensor,
)
from hamlet_client._proto.hamlet.v1 import policy_pb2 as pb
from hamlet_client._proto.hamlet.v1 import policy_pb2_grpc as pb_grpc

INSTRUCTION = "pick up the red cube and place it in the bowl twice"


@pytest.fixture
def client(fake_server: FakeServer):
    with PolicyClient(fake_server.target, timeout=5.0, retries=3, backoff=0.01) as c:
        yield c


def expected(ep: Episode | str, step: int) -> np.ndarray:
    return FakePolicyService.expected_actions(ep if isinstance(ep, str) else ep.id, step)


# -- metadata, episodes ------------------------------------------------------------------------


def test_metadata(client: PolicyClient) -> None:
    meta = client.metadata()
    assert isinstance(meta, PolicyMetadata)
    assert meta.camera_names == ("table", "wrist")
    assert [(c.height, c.width) for c in meta.cameras] == [(64, 64), (64, 64)]
    assert (meta.state_dim, meta.action_dim, meta.action_horizon, meta.history_length) == (4, 4, 16, 4)
    assert meta.moment_tokens == 4 and meta.memory_mode == "hamlet"
    assert meta.state_names == ("x", "y", "z", "gripper")
    assert meta.action_names == ("dx", "dy", "dz", "gripper")


def test_whole_episode(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    assert ep.id and ep.step == 0 and ep.history_length == 4
    assert ep.last is None and ep.last_timing is None and ep.last_replayed is None
    for t in range(3):
        actions = ep.act(obs["images"], obs["state"])
        assert actions.dtype == np.float32 and actions.shape == (16, 4)
        np.testing.assert_array_equal(actions, expected(ep, t))
        assert ep.step == t + 1
        assert ep.last_replayed is False
        assert ep.last.history_filled == min(t + 1, 4)
        assert isinstance(ep.last_timing, Timing) and ep.last_timing.total_ms == pytest.approx(3.6)
    assert ep.end() == 3
    assert ep.ended and ep.end() == 3  # idempotent, no second call
    assert [m for m, _ in fake_server.service.calls].count("EndEpisode") == 1
    assert fake_server.service.steps_seen(ep.id) == [0, 1, 2]
    with pytest.raises(EpisodeNotFound):
        ep.act(obs["images"], obs["state"])


def test_explicit_episode_id_and_exists(client: PolicyClient) -> None:
    ep = client.start_episode(INSTRUCTION, episode_id="ep-1")
    assert ep.id == "ep-1"
    with pytest.raises(EpisodeExists) as err:
        client.start_episode(INSTRUCTION, episode_id="ep-1")
    assert err.value.code == grpc.StatusCode.ALREADY_EXISTS and "ep-1" in err.value.details
    ep.end()
    client.start_episode(INSTRUCTION, episode_id="ep-1").end()  # ended ids may be reused


def test_empty_instruction_is_invalid(client: PolicyClient) -> None:
    with pytest.raises(InvalidObservation, match="instruction"):
        client.start_episode("")


def test_start_episode_retry_after_lost_answer(client: PolicyClient, fake_server: FakeServer) -> None:
    fake_server.service.inject("StartEpisode", grpc.StatusCode.UNAVAILABLE, phase="after")
    ep = client.start_episode(INSTRUCTION, episode_id="lost")
    assert ep.id == "lost" and ep.history_length == 4
    starts = [r for m, r in fake_server.service.calls if m == "StartEpisode"]
    assert [r.episode_id for r in starts] == ["lost", "lost"]
    assert list(fake_server.service.episodes) == ["lost"]


# -- retries: the same step number is resent ---------------------------------------------------


def test_retry_on_unavailable_reuses_step(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    ep.act(obs["images"], obs["state"])
    fake_server.service.inject("Act", grpc.StatusCode.UNAVAILABLE, "draining")
    actions = ep.act(obs["images"], obs["state"])
    assert fake_server.service.steps_seen(ep.id) == [0, 1, 1]
    np.testing.assert_array_equal(actions, expected(ep, 1))
    assert ep.step == 2 and ep.last_replayed is False


def test_retry_after_lost_answer_is_replayed(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    fake_server.service.inject("Act", grpc.StatusCode.UNAVAILABLE, phase="after")
    actions = ep.act(obs["images"], obs["state"])
    assert fake_server.service.steps_seen(ep.id) == [0, 0]
    assert ep.last_replayed is True and ep.step == 1
    np.testing.assert_array_equal(actions, expected(ep, 0))
    assert fake_server.service.episodes[ep.id].next_step == 1  # memory advanced once
    ep.act(obs["images"], obs["state"])
    assert fake_server.service.steps_seen(ep.id) == [0, 0, 1]
    assert ep.end() == 2


def test_retry_on_deadline_exceeded(fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with PolicyClient(fake_server.target, timeout=0.3, retries=2, backoff=0.01) as client:
        ep = client.start_episode(INSTRUCTION)
        fake_server.service.inject("Act", None, phase="after", delay=1.0)  # answer comes too late
        actions = ep.act(obs["images"], obs["state"])
        assert fake_server.service.steps_seen(ep.id) == [0, 0]
        assert ep.last_replayed is True
        np.testing.assert_array_equal(actions, expected(ep, 0))


def test_retries_exhausted(fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with PolicyClient(fake_server.target, retries=2, backoff=0.001) as client:
        ep = client.start_episode(INSTRUCTION)
        fake_server.service.inject("Act", grpc.StatusCode.UNAVAILABLE, "shutting down", times=3)
        with pytest.raises(ServerUnavailable) as err:
            ep.act(obs["images"], obs["state"])
        assert err.value.code == grpc.StatusCode.UNAVAILABLE and err.value.details == "shutting down"
        assert fake_server.service.steps_seen(ep.id) == [0, 0, 0]
        assert ep.step == 0  # not advanced; the next call resends step 0
        ep.act(obs["images"], obs["state"])
        assert ep.step == 1


def test_unreachable_server() -> None:
    with PolicyClient(f"127.0.0.1:{_free_port()}", timeout=1.0, retries=1, backoff=0.001) as client:
        with pytest.raises(ServerUnavailable):
            client.metadata()


# -- error mapping -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("code", "exc"),
    [
        (grpc.StatusCode.INVALID_ARGUMENT, InvalidObservation),
        (grpc.StatusCode.NOT_FOUND, EpisodeNotFound),
        (grpc.StatusCode.ALREADY_EXISTS, EpisodeExists),
        (grpc.StatusCode.FAILED_PRECONDITION, StepConflict),
        (grpc.StatusCode.RESOURCE_EXHAUSTED, ServerBusy),
        (grpc.StatusCode.UNAVAILABLE, ServerUnavailable),
        (grpc.StatusCode.DEADLINE_EXCEEDED, DeadlineExceeded),
        (grpc.StatusCode.INTERNAL, HamletError),
        (grpc.StatusCode.UNIMPLEMENTED, HamletError),
        (grpc.StatusCode.PERMISSION_DENIED, HamletError),
    ],
)
def test_status_codes_map_to_exceptions(fake_server: FakeServer, obs: dict[str, Any], code: grpc.StatusCode, exc: type) -> None:
    with PolicyClient(fake_server.target, retries=0) as client:
        ep = client.start_episode(INSTRUCTION)
        fake_server.service.inject("Act", code, f"injected {code.name}")
        with pytest.raises(exc) as err:
            ep.act(obs["images"], obs["state"])
        assert type(err.value) is exc and isinstance(err.value, HamletError)
        assert err.value.code == code and err.value.details == f"injected {code.name}"
        assert code.name in str(err.value)


def test_deadline_is_a_server_unavailable() -> None:
    assert issubclass(DeadlineExceeded, ServerUnavailable)


@pytest.mark.parametrize(
    ("message", "step"),
    [
        ("step 5 out of order; expected step 3", 3),
        ("observation.step: expected 7, got 9", 7),
        ("episode e1 expects step 12 (got 4)", 12),
        ("Expected next step: 2", 2),
        ("episode e9: the next step is 4, got 6", 4),
        ("expected_step=8", 8),
        # the server's own messages (src/session/store.rs)
        ('step 5 of episode "ep-3" is out of order; expected step 2 (or 1 to retry)', 2),
        ('step 1 of episode "e7" was already answered for a different observation; '
         "expected step 2 (or a retry of step 1 with the same observation)", 2),
        ("step 0 was already answered with another observation", None),
    ],
)
def test_step_conflict_parses_expected_step(message: str, step: int | None) -> None:
    assert StepConflict(message, grpc.StatusCode.FAILED_PRECONDITION).expected_step == step


def test_step_conflict_from_server(client: PolicyClient, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    ep.act(obs["images"], obs["state"])
    ep._step = 5  # a client that lost track of the step
    with pytest.raises(StepConflict) as err:
        ep.act(obs["images"], obs["state"])
    assert err.value.expected_step == 1
    ep._step = 0  # same step, different observation
    with pytest.raises(StepConflict) as err:
        ep.act(obs["images"], obs["state"] + 1.0)
    assert err.value.expected_step == 1


def test_unknown_episode(client: PolicyClient, obs: dict[str, Any]) -> None:
    ghost = Episode(client, "ghost", INSTRUCTION, 4)
    with pytest.raises(EpisodeNotFound, match="ghost"):
        ghost.act(obs["images"], obs["state"])
    with pytest.raises(EpisodeNotFound):
        client.end_episode("ghost")


def test_wrong_size_image_names_camera(client: PolicyClient, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    images = dict(obs["images"], wrist=np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(InvalidObservation, match="wrist") as err:
        ep.act(images, obs["state"])
    assert err.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert ep.step == 0


# -- encoding ----------------------------------------------------------------------------------


def test_observation_encoding(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    ep.act(obs["images"], obs["state"].astype(np.float64))  # converted to float32
    (_, request), = [c for c in fake_server.service.calls if c[0] == "Act"]
    assert request.episode_id == ep.id and request.step == 0
    for name, img in obs["images"].items():
        msg = request.observation.images[name]
        assert msg.encoding == pb.RAW_RGB8 and (msg.height, msg.width) == (64, 64)
        assert msg.data == img.tobytes()
    state = request.observation.state
    assert state.dtype == pb.FLOAT32 and list(state.shape) == [4]
    assert state.data == obs["state"].astype("<f4").tobytes()


@pytest.mark.parametrize("fmt", ["png", "jpeg"])
def test_compressed_images(fake_server: FakeServer, obs: dict[str, Any], fmt: str) -> None:
    with PolicyClient(fake_server.target, image_format=fmt) as client:
        ep = client.start_episode(INSTRUCTION)
        ep.act(obs["images"], obs["state"])
        (_, request), = [c for c in fake_server.service.calls if c[0] == "Act"]
        msg = request.observation.images["table"]
        assert msg.encoding == {"png": pb.PNG, "jpeg": pb.JPEG}[fmt]
        decoded = decode_image(msg)
        assert decoded.shape == (64, 64, 3)
        if fmt == "png":
            np.testing.assert_array_equal(decoded, obs["images"]["table"])


@pytest.mark.parametrize("dtype", [pb.FLOAT32, pb.FLOAT64, pb.FLOAT16, pb.BFLOAT16])
def test_actions_decoding_honors_dtype(fake_server: FakeServer, obs: dict[str, Any], dtype: int) -> None:
    fake_server.service.actions_dtype = dtype
    with PolicyClient(fake_server.target) as client:
        ep = client.start_episode(INSTRUCTION)
        actions = ep.act(obs["images"], obs["state"])
    assert actions.dtype == np.float32 and actions.shape == (16, 4)
    tol = {pb.FLOAT32: 0, pb.FLOAT64: 1e-7, pb.FLOAT16: 1e-3, pb.BFLOAT16: 8e-3}[dtype]
    np.testing.assert_allclose(actions, expected(ep, 0), atol=tol, rtol=0)


def test_tensor_roundtrip() -> None:
    for arr in [
        np.arange(12, dtype=np.float32).reshape(3, 4),
        np.array([[1.5, -2.25]], dtype=np.float64),
        np.arange(6, dtype=np.int64).reshape(2, 3),
        np.arange(5, dtype=np.int32),
        np.arange(10, dtype=np.uint8).reshape(2, 5),
        np.array([0.5, 1.0], dtype=np.float16),
    ]:
        msg = encode_tensor(arr)
        assert list(msg.shape) == list(arr.shape)
        out = decode_tensor(msg)
        assert out.dtype == arr.dtype.newbyteorder("=") and out.shape == arr.shape
        np.testing.assert_array_equal(out, arr)
    big_endian = np.array([1.0, 2.0], dtype=">f4")
    assert encode_tensor(big_endian, pb.FLOAT32).data == np.array([1.0, 2.0], "<f4").tobytes()
    bf = decode_tensor(encode_tensor(np.array([1.0, -0.5, 3.0]), pb.BFLOAT16))
    np.testing.assert_array_equal(bf, [1.0, -0.5, 3.0])
    scalar = decode_tensor(pb.Tensor(dtype=pb.FLOAT32, shape=[], data=np.float32(2).tobytes()))
    assert scalar.shape == () and scalar == 2


def test_bad_tensors_are_protocol_errors() -> None:
    with pytest.raises(ProtocolError, match="expected 64"):
        decode_tensor(pb.Tensor(dtype=pb.FLOAT32, shape=[4, 4], data=b"\0" * 60))
    with pytest.raises(ProtocolError, match="dtype"):
        decode_tensor(pb.Tensor(dtype=pb.DTYPE_UNSPECIFIED, shape=[1], data=b"\0" * 4))
    with pytest.raises(ProtocolError, match="negative"):
        decode_tensor(pb.Tensor(dtype=pb.FLOAT32, shape=[-1], data=b""))


def test_image_must_be_hwc_uint8() -> None:
    with pytest.raises(ValueError, match="uint8"):
        encode_image(np.zeros((64, 64, 3), np.float32))
    with pytest.raises(ValueError, match="shape"):
        encode_image(np.zeros((64, 64), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        encode_image(np.zeros((64, 64, 4), np.uint8))
    img = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = encode_image(img[:, ::-1])  # non-contiguous input
    assert (msg.height, msg.width) == (2, 3)
    np.testing.assert_array_equal(decode_image(msg), img[:, ::-1])


# -- context managers --------------------------------------------------------------------------


def test_context_manager_ends_episode(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with client.start_episode(INSTRUCTION) as ep:
        ep.act(obs["images"], obs["state"])
        ep.act(obs["images"], obs["state"])
    assert ep.ended and ep.end() == 2
    assert ep.id in fake_server.service.ended and not fake_server.service.episodes


def test_context_manager_ignores_not_found(client: PolicyClient, fake_server: FakeServer) -> None:
    with client.start_episode(INSTRUCTION) as ep:
        client.end_episode(ep.id)  # ended (or expired) behind the episode's back
    assert not fake_server.service.episodes


def test_context_manager_keeps_original_exception(fake_server: FakeServer) -> None:
    with PolicyClient(fake_server.target, retries=0) as client:
        with pytest.raises(KeyError):
            with client.start_episode(INSTRUCTION):
                fake_server.service.inject("EndEpisode", grpc.StatusCode.UNAVAILABLE)
                raise KeyError("boom")
        fake_server.service.inject("EndEpisode", grpc.StatusCode.INTERNAL, "disk on fire")
        with pytest.raises(HamletError, match="disk on fire"):
            with client.start_episode(INSTRUCTION):
                pass


def test_end_retry_after_lost_answer(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    ep = client.start_episode(INSTRUCTION)
    ep.act(obs["images"], obs["state"])
    fake_server.service.inject("EndEpisode", grpc.StatusCode.UNAVAILABLE, phase="after")
    assert ep.end() == 1


def test_client_context_manager_closes(fake_server: FakeServer) -> None:
    with PolicyClient(fake_server.target) as client:
        client.metadata()
    with pytest.raises(Exception):
        client.metadata()


# -- streaming ---------------------------------------------------------------------------------


def test_stream_equals_unary(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with client.start_episode(INSTRUCTION, episode_id="same") as ep:
        unary = [ep.act(obs["images"], obs["state"]) for _ in range(3)]
    with client.stream_episode(INSTRUCTION, episode_id="same") as ep:
        streamed = [ep.act(obs["images"], obs["state"]) for _ in range(3)]
        assert ep.step == 3 and ep.last_replayed is False and ep.last.history_filled == 3
    assert ep.ended and ep.end() == 3
    for a, b in zip(unary, streamed):
        np.testing.assert_array_equal(a, b)
    assert fake_server.service.steps_seen("same") == [0, 1, 2, 0, 1, 2]
    assert [m for m, r in fake_server.service.calls if m in ("Act", "StreamAct")] == ["Act"] * 3 + ["StreamAct"] * 3


def test_episode_stream_shares_step_numbering(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with client.start_episode(INSTRUCTION) as ep:
        ep.act(obs["images"], obs["state"])
        with ep.stream() as stream:
            a1 = stream.act(obs["images"], obs["state"])
            a2 = stream.act(obs["images"], obs["state"])
        ep.act(obs["images"], obs["state"])
        np.testing.assert_array_equal(a1, expected(ep, 1))
        np.testing.assert_array_equal(a2, expected(ep, 2))
        assert ep.step == 4
    assert fake_server.service.steps_seen(ep.id) == [0, 1, 2, 3]


def test_stream_retry_reopens_and_replays(client: PolicyClient, fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with client.stream_episode(INSTRUCTION) as ep:
        ep.act(obs["images"], obs["state"])
        fake_server.service.inject("StreamAct", grpc.StatusCode.UNAVAILABLE, phase="after")
        actions = ep.act(obs["images"], obs["state"])
        assert ep.last_replayed is True and ep.step == 2
        np.testing.assert_array_equal(actions, expected(ep, 1))
        ep.act(obs["images"], obs["state"])
    assert fake_server.service.steps_seen(ep.id) == [0, 1, 1, 2]


def test_stream_timeout_is_retried(fake_server: FakeServer, obs: dict[str, Any]) -> None:
    with PolicyClient(fake_server.target, timeout=0.3, retries=2, backoff=0.01) as client:
        with client.stream_episode(INSTRUCTION) as ep:
            fake_server.service.inject("StreamAct", None, phase="after", delay=1.0)
            actions = ep.act(obs["images"], obs["state"])
            assert ep.last_replayed is True
            np.testing.assert_array_equal(actions, expected(ep, 0))


def test_stream_error_then_recovers(client: PolicyClient, obs: dict[str, Any]) -> None:
    with client.stream_episode(INSTRUCTION) as ep:
        with pytest.raises(InvalidObservation, match="table"):
            ep.act({"wrist": obs["images"]["wrist"]}, obs["state"])
        assert ep.step == 0
        ep.act(obs["images"], obs["state"])  # a fresh stream
        assert ep.step == 1


def test_stream_unknown_episode(client: PolicyClient, obs: dict[str, Any]) -> None:
    with Episode(client, "ghost", INSTRUCTION, 4).stream() as stream:
        with pytest.raises(EpisodeNotFound):
            stream.act(obs["images"], obs["state"])


# -- health ------------------------------------------------------------------------------------


def _health_server(statuses: list[bytes]) -> tuple[grpc.Server, str]:
    def check(request: bytes, context: grpc.ServicerContext) -> bytes:
        assert request in (b"", b"\x0a\x17hamlet.v1.PolicyService")
        return statuses.pop(0) if len(statuses) > 1 else statuses[0]

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2))
    server.add_generic_rpc_handlers(
        [grpc.method_handlers_generic_handler("grpc.health.v1.Health", {"Check": grpc.unary_unary_rpc_method_handler(check)})]
    )
    pb_grpc.add_PolicyServiceServicer_to_server(FakePolicyService(), server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    return server, f"127.0.0.1:{port}"


def test_health_and_wait_ready() -> None:
    server, target = _health_server([b"\x08\x02", b"\x08\x02", b"\x08\x01"])
    try:
        with PolicyClient(target) as client:
            assert client.health() == "NOT_SERVING"
            assert client.health("hamlet.v1.PolicyService") == "NOT_SERVING"
            assert client.wait_ready(timeout=5.0, poll=0.01).model_name == "fake-tiny"
            assert client.health() == "SERVING"
    finally:
        server.stop(None)


def test_wait_ready_without_health_service(client: PolicyClient) -> None:
    with pytest.raises(HamletError) as err:
        client.health()
    assert err.value.code == grpc.StatusCode.UNIMPLEMENTED
    assert client.wait_ready(timeout=5.0).state_dim == 4


def test_wait_ready_times_out() -> None:
    with PolicyClient(f"127.0.0.1:{_free_port()}", timeout=0.2) as client:
        with pytest.raises(ServerUnavailable, match="not ready"):
            client.wait_ready(timeout=0.5, poll=0.05)
