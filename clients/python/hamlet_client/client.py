"""The gRPC client of the HAMLET policy server (``hamlet.v1.PolicyService``).

A robot run is an :class:`Episode`: the server keeps its moment-token memory, so the client
only numbers the steps. Steps are exactly-once on the server (a retry of the last answered step
returns the same answer with ``replayed = True`` and does not touch the memory), which is what
makes the client's automatic retries on ``UNAVAILABLE`` / ``DEADLINE_EXCEEDED`` safe: a retry
always resends the *same* step number with the *same* observation.

Example::

    with PolicyClient("127.0.0.1:50051") as client:
        meta = client.metadata()
        with client.start_episode("pick the red cube and place it twice") as ep:
            actions = ep.act({"table": table_rgb, "wrist": wrist_rgb}, state)  # [k, A] float32
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence, TypeVar

import grpc
import numpy as np

from ._proto.hamlet.v1 import policy_pb2 as pb
from ._proto.hamlet.v1 import policy_pb2_grpc as pb_grpc
from .codec import ImageFormat, decode_tensor, encode_image, encode_tensor
from .errors import (
    DeadlineExceeded,
    EpisodeExists,
    EpisodeNotFound,
    HamletError,
    ProtocolError,
    ServerUnavailable,
    from_rpc_error,
)

__all__ = [
    "CameraSpec",
    "PolicyMetadata",
    "Timing",
    "ActResult",
    "PolicyClient",
    "Episode",
    "EpisodeStream",
]

T = TypeVar("T")

#: Status codes retried automatically (the request is resent unchanged).
RETRYABLE_CODES = frozenset({grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED})

_HEALTH_STATUS = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


@dataclass(frozen=True)
class CameraSpec:
    """One camera the policy expects: its name (the image key) and its image size."""

    name: str
    height: int
    width: int


@dataclass(frozen=True)
class PolicyMetadata:
    """What the served policy expects and returns (mirrors ``hamlet.v1.PolicyMetadata``)."""

    model_name: str
    cameras: tuple[CameraSpec, ...]
    state_dim: int
    action_dim: int
    action_horizon: int
    history_length: int
    moment_tokens: int
    memory_mode: str
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    instructions: tuple[str, ...]

    @property
    def camera_names(self) -> tuple[str, ...]:
        """The camera names, in the server's order."""
        return tuple(c.name for c in self.cameras)

    @classmethod
    def from_proto(cls, msg: pb.PolicyMetadata) -> "PolicyMetadata":
        """Build from the wire message."""
        return cls(
            model_name=msg.model_name,
            cameras=tuple(CameraSpec(c.name, c.height, c.width) for c in msg.cameras),
            state_dim=msg.state_dim,
            action_dim=msg.action_dim,
            action_horizon=msg.action_horizon,
            history_length=msg.history_length,
            moment_tokens=msg.moment_tokens,
            memory_mode=msg.memory_mode,
            state_names=tuple(msg.state_names),
            action_names=tuple(msg.action_names),
            instructions=tuple(msg.instructions),
        )


@dataclass(frozen=True)
class Timing:
    """Server-measured milliseconds per stage of one step (mirrors ``hamlet.v1.Timing``)."""

    queue_ms: float
    decode_ms: float
    backbone_ms: float
    memory_ms: float
    action_head_ms: float
    total_ms: float

    @classmethod
    def from_proto(cls, msg: pb.Timing) -> "Timing":
        """Build from the wire message."""
        return cls(**{f.name: float(getattr(msg, f.name)) for f in dataclasses.fields(cls)})


@dataclass(frozen=True)
class ActResult:
    """One answered step.

    Attributes:
        episode_id: the episode.
        step: the step number answered.
        actions: the action chunk, ``[action_horizon, action_dim]`` float32.
        history_filled: how many history entries the server's memory holds after this step.
        timing: server-side stage timings.
        replayed: ``True`` when the server answered a retry of an already answered step from
            its replay cache (the memory was not touched again).
    """

    episode_id: str
    step: int
    actions: np.ndarray
    history_filled: int
    timing: Timing
    replayed: bool


class _LocalRpcError(grpc.RpcError):
    """An ``RpcError`` raised by the client itself (stream timeouts), so it flows through the same retry path."""

    def __init__(self, code: grpc.StatusCode, details: str) -> None:
        super().__init__(details)
        self._code = code
        self._details = details

    def code(self) -> grpc.StatusCode:
        return self._code

    def details(self) -> str:
        return self._details


def _encode_varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _health_status(payload: bytes) -> int:
    """Parse ``HealthCheckResponse.status`` (field 1, varint) from raw protobuf bytes."""
    i = 0
    while i < len(payload):
        key = payload[i]
        i += 1
        if key == 0x08:  # field 1, wire type 0
            value, shift = 0, 0
            while True:
                b = payload[i]
                i += 1
                value |= (b & 0x7F) << shift
                shift += 7
                if not b & 0x80:
                    return value
        break  # no other fields exist in HealthCheckResponse
    return 0


class PolicyClient:
    """A connection to a HAMLET policy server.

    Args:
        target: ``host:port`` of the server (any gRPC target string).
        timeout: deadline of each attempt of each call, in seconds.
        retries: how many times a call failing with ``UNAVAILABLE`` or ``DEADLINE_EXCEEDED``
            is retried (so at most ``retries + 1`` attempts).
        backoff: sleep before the first retry, in seconds; doubled before each further retry.
        image_format: how images are sent: ``"raw"`` (``RAW_RGB8``, default), ``"png"`` or ``"jpeg"``.
        options: extra gRPC channel options, e.g. ``[("grpc.max_send_message_length", 64 << 20)]``.

    The client is thread-safe; use one :class:`Episode` per thread.
    """

    def __init__(
        self,
        target: str,
        *,
        timeout: float = 10.0,
        retries: int = 3,
        backoff: float = 0.05,
        image_format: ImageFormat = "raw",
        options: Sequence[tuple[str, Any]] | None = None,
    ) -> None:
        if retries < 0:
            raise ValueError("retries must be >= 0")
        self.target = target
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.backoff = float(backoff)
        self.image_format: ImageFormat = image_format
        self._channel = grpc.insecure_channel(target, options=list(options or []))
        self._stub = pb_grpc.PolicyServiceStub(self._channel)
        self._health = self._channel.unary_unary("/grpc.health.v1.Health/Check")
        self._closed = False

    # -- plumbing -----------------------------------------------------------------------------

    def _with_retries(self, attempt_fn: Callable[[int], T]) -> T:
        """Run ``attempt_fn(attempt)`` retrying retryable codes; map the final error."""
        attempt = 0
        while True:
            try:
                return attempt_fn(attempt)
            except grpc.RpcError as err:
                code = err.code() if hasattr(err, "code") else None
                if code in RETRYABLE_CODES and attempt < self.retries:
                    time.sleep(self.backoff * (2**attempt))
                    attempt += 1
                    continue
                raise from_rpc_error(err) from err

    def _unary(self, method: Callable[..., T], request: Any) -> T:
        return self._with_retries(lambda _attempt: method(request, timeout=self.timeout))

    def _observation(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> pb.Observation:
        return pb.Observation(
            images={name: encode_image(img, self.image_format) for name, img in images.items()},
            state=encode_tensor(np.asarray(state, dtype=np.float32)),
        )

    # -- public API ---------------------------------------------------------------------------

    def metadata(self) -> PolicyMetadata:
        """What the served policy expects (cameras, dims) and returns (action horizon)."""
        return PolicyMetadata.from_proto(self._unary(self._stub.GetMetadata, pb.GetMetadataRequest()))

    def health(self, service: str = "") -> str:
        """One ``grpc.health.v1.Health/Check``: ``"SERVING"``, ``"NOT_SERVING"``, ``"SERVICE_UNKNOWN"``...

        No retries; raises the mapped :class:`HamletError` on failure.
        """
        data = service.encode()
        request = (b"\x0a" + _encode_varint(len(data)) + data) if data else b""
        try:
            payload = self._health(request, timeout=self.timeout)
        except grpc.RpcError as err:
            raise from_rpc_error(err) from err
        return _HEALTH_STATUS.get(_health_status(payload), "UNKNOWN")

    def wait_ready(self, timeout: float = 30.0, poll: float = 0.1) -> PolicyMetadata:
        """Block until the server reports SERVING (or, without a health service, answers
        ``GetMetadata``); return its metadata. Raises :class:`ServerUnavailable` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        last: str = "no answer"
        while True:
            try:
                status = self.health()
                if status == "SERVING":
                    return self.metadata()
                last = f"health status {status}"
            except HamletError as err:
                if err.code == grpc.StatusCode.UNIMPLEMENTED:
                    try:
                        return self.metadata()
                    except HamletError as err2:
                        last = str(err2)
                else:
                    last = str(err)
            if time.monotonic() + poll > deadline:
                raise ServerUnavailable(f"server at {self.target} not ready after {timeout:.1f}s ({last})")
            time.sleep(poll)

    def start_episode(self, instruction: str, episode_id: str | None = None) -> "Episode":
        """Open an episode with its language instruction; its memory starts empty.

        Args:
            instruction: the task instruction.
            episode_id: the id to use; ``None`` makes a fresh random one on the client (so that a
                retried ``StartEpisode`` cannot open two episodes). Ids of ended episodes may be
                reused; noise is seeded from (episode id, step), so a fixed id gives reproducible actions.

        If a retry (after ``UNAVAILABLE`` / ``DEADLINE_EXCEEDED``) is answered ``ALREADY_EXISTS``,
        the first attempt is taken to have succeeded. Raises :class:`EpisodeExists` if the id is
        already live, :class:`InvalidObservation` for an empty or unknown instruction.
        """
        return self._start(instruction, episode_id, streaming=False)

    def stream_episode(self, instruction: str, episode_id: str | None = None) -> "Episode":
        """Like :meth:`start_episode`, but the episode's :meth:`Episode.act` calls go over one
        bidirectional ``StreamAct`` stream (opened on the first call, closed by :meth:`Episode.end`)."""
        return self._start(instruction, episode_id, streaming=True)

    def _start(self, instruction: str, episode_id: str | None, streaming: bool) -> "Episode":
        eid = episode_id if episode_id is not None else uuid.uuid4().hex
        request = pb.StartEpisodeRequest(instruction=instruction, episode_id=eid)

        def attempt(n: int) -> int | None:
            try:
                resp = self._stub.StartEpisode(request, timeout=self.timeout)
            except grpc.RpcError as err:
                if n > 0 and err.code() == grpc.StatusCode.ALREADY_EXISTS:
                    return None  # our earlier attempt went through; its answer was lost
                raise
            if resp.episode_id and resp.episode_id != eid:
                raise ProtocolError(f"StartEpisode answered episode id {resp.episode_id!r}, asked for {eid!r}")
            return int(resp.history_length)

        history_length = self._with_retries(attempt)
        if history_length is None:
            history_length = self.metadata().history_length
        return Episode(self, eid, instruction, history_length, streaming=streaming)

    def end_episode(self, episode_id: str) -> int:
        """End an episode by id and return how many steps it answered (replays not counted)."""
        return int(self._unary(self._stub.EndEpisode, pb.EndEpisodeRequest(episode_id=episode_id)).steps)

    def close(self) -> None:
        """Close the channel. Open episodes stay on the server until they expire."""
        if not self._closed:
            self._closed = True
            self._channel.close()

    def __enter__(self) -> "PolicyClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"PolicyClient({self.target!r}, timeout={self.timeout}, retries={self.retries})"


class Episode:
    """One robot run on the server. Create with :meth:`PolicyClient.start_episode`.

    The episode numbers the steps (0, 1, 2, ...) for the caller: :attr:`step` is the number the
    next :meth:`act` sends, and it advances only when a step is answered. Use as a context manager
    to end the episode on exit. Not thread-safe: one episode belongs to one control loop.
    """

    def __init__(
        self,
        client: PolicyClient,
        episode_id: str,
        instruction: str,
        history_length: int,
        *,
        streaming: bool = False,
    ) -> None:
        self._client = client
        self._id = episode_id
        self.instruction = instruction
        #: The server's history length T for this episode.
        self.history_length = history_length
        self._step = 0
        self._last: ActResult | None = None
        self._ended_steps: int | None = None
        self._stream: EpisodeStream | None = EpisodeStream(self) if streaming else None

    @property
    def id(self) -> str:
        """The episode id."""
        return self._id

    @property
    def step(self) -> int:
        """The step number the next :meth:`act` sends (= steps answered so far)."""
        return self._step

    @property
    def last(self) -> ActResult | None:
        """The last answered step, or ``None`` before the first."""
        return self._last

    @property
    def last_timing(self) -> Timing | None:
        """Server-side timings of the last answered step (ms)."""
        return self._last.timing if self._last else None

    @property
    def last_replayed(self) -> bool | None:
        """Whether the last answer was a replay of an already answered step (after a retry)."""
        return self._last.replayed if self._last else None

    @property
    def ended(self) -> bool:
        """Whether :meth:`end` has been called successfully."""
        return self._ended_steps is not None

    def _request(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> pb.ActRequest:
        if self._ended_steps is not None:
            raise EpisodeNotFound(f"episode {self._id!r} was ended by this client")
        return pb.ActRequest(
            episode_id=self._id, step=self._step, observation=self._client._observation(images, state)
        )

    def _accept(self, request: pb.ActRequest, resp: pb.ActResponse) -> ActResult:
        if resp.step != request.step:
            raise ProtocolError(f"server answered step {resp.step} to a request for step {request.step}")
        if resp.episode_id and resp.episode_id != self._id:
            raise ProtocolError(f"server answered episode {resp.episode_id!r} to a request for {self._id!r}")
        actions = decode_tensor(resp.actions).astype(np.float32, copy=False)
        if actions.ndim != 2:
            raise ProtocolError(f"actions must be [action_horizon, action_dim], got shape {list(actions.shape)}")
        result = ActResult(
            episode_id=self._id,
            step=int(resp.step),
            actions=actions,
            history_filled=int(resp.history_filled),
            timing=Timing.from_proto(resp.timing),
            replayed=bool(resp.replayed),
        )
        self._last = result
        self._step = int(request.step) + 1
        return result

    def act_result(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> ActResult:
        """Like :meth:`act` but returns the whole :class:`ActResult`."""
        if self._stream is not None:
            return self._stream.act_result(images, state)
        request = self._request(images, state)
        resp = self._client._unary(self._client._stub.Act, request)
        return self._accept(request, resp)

    def act(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> np.ndarray:
        """Send the observation of the current step; return the action chunk.

        Args:
            images: camera name -> (H, W, 3) uint8 RGB image, one per camera of the policy.
            state: proprioceptive state, ``[state_dim]`` (sent as float32).

        Returns:
            ``[action_horizon, action_dim]`` float32 actions to execute before the next call.

        Raises :class:`InvalidObservation` (the message names the camera or field),
        :class:`EpisodeNotFound`, :class:`StepConflict`, :class:`ServerBusy`,
        :class:`ServerUnavailable` / :class:`DeadlineExceeded` (after retries).
        """
        return self.act_result(images, state).actions

    def stream(self) -> "EpisodeStream":
        """Open a ``StreamAct`` stream for this episode (a context manager; closing the stream
        does not end the episode). Its ``act`` shares this episode's step numbering."""
        return EpisodeStream(self)

    def end(self) -> int:
        """End the episode on the server; return how many steps it answered (replays not counted).

        Calling it again returns the same number without another call. If a retried
        ``EndEpisode`` is answered ``NOT_FOUND`` (the first attempt went through), the client's
        own count is returned.
        """
        if self._ended_steps is not None:
            return self._ended_steps
        if self._stream is not None:
            self._stream.close()
        request = pb.EndEpisodeRequest(episode_id=self._id)
        client = self._client

        def attempt(n: int) -> int:
            try:
                return int(client._stub.EndEpisode(request, timeout=client.timeout).steps)
            except grpc.RpcError as err:
                if n > 0 and err.code() == grpc.StatusCode.NOT_FOUND:
                    return self._step
                raise

        self._ended_steps = client._with_retries(attempt)
        return self._ended_steps

    def __enter__(self) -> "Episode":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> None:
        try:
            self.end()
        except EpisodeNotFound:
            pass  # expired, evicted or already ended elsewhere: nothing left to free
        except HamletError:
            if exc_type is None:
                raise  # otherwise keep the original exception, not the cleanup failure

    def __repr__(self) -> str:
        return f"Episode(id={self._id!r}, step={self._step}, streaming={self._stream is not None})"


_EOF = object()


class EpisodeStream:
    """A bidirectional ``StreamAct`` stream for one :class:`Episode`.

    Each :meth:`act` sends one ``ActRequest`` and waits (at most the client's ``timeout``) for its
    ``ActResponse``. If the stream breaks (``UNAVAILABLE``, the server closing it, or a timeout),
    a new stream is opened and the *same* step is resent, up to the client's ``retries``. Any other
    error ends the stream on the server; the next :meth:`act` opens a fresh one.
    """

    def __init__(self, episode: Episode) -> None:
        self._episode = episode
        self._client = episode._client
        self._requests: queue.Queue[Any] | None = None
        self._responses: queue.Queue[Any] | None = None
        self._call: Any = None
        self._reader: threading.Thread | None = None

    def _open(self) -> None:
        requests: queue.Queue[Any] = queue.Queue()
        responses: queue.Queue[Any] = queue.Queue()

        def request_iter() -> Any:
            while True:
                item = requests.get()
                if item is None:
                    return
                yield item

        call = self._client._stub.StreamAct(request_iter())

        def read() -> None:
            try:
                for resp in call:
                    responses.put(resp)
                responses.put(_EOF)
            except grpc.RpcError as err:
                responses.put(err)

        reader = threading.Thread(target=read, name=f"hamlet-stream-{self._episode.id}", daemon=True)
        reader.start()
        self._requests, self._responses, self._call, self._reader = requests, responses, call, reader

    def _teardown(self, *, graceful: bool) -> None:
        if self._call is None:
            return
        assert self._requests is not None and self._reader is not None
        self._requests.put(None)  # half-close
        if graceful:
            self._reader.join(timeout=self._client.timeout)
        if not graceful or self._reader.is_alive():
            self._call.cancel()
            self._reader.join(timeout=1.0)
        self._requests = self._responses = self._call = self._reader = None

    def _exchange(self, request: pb.ActRequest) -> pb.ActResponse:
        if self._call is None:
            self._open()
        assert self._requests is not None and self._responses is not None
        self._requests.put(request)
        try:
            item = self._responses.get(timeout=self._client.timeout)
        except queue.Empty:
            self._teardown(graceful=False)
            raise _LocalRpcError(
                grpc.StatusCode.DEADLINE_EXCEEDED,
                f"no StreamAct answer for step {request.step} within {self._client.timeout}s",
            ) from None
        if isinstance(item, grpc.RpcError):
            self._teardown(graceful=False)
            raise item
        if item is _EOF:
            self._teardown(graceful=False)
            raise _LocalRpcError(grpc.StatusCode.UNAVAILABLE, "server closed the StreamAct stream")
        return item

    def act_result(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> ActResult:
        """Like :meth:`act` but returns the whole :class:`ActResult`."""
        request = self._episode._request(images, state)
        resp = self._client._with_retries(lambda _attempt: self._exchange(request))
        return self._episode._accept(request, resp)

    def act(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> np.ndarray:
        """Same contract as :meth:`Episode.act`, over the stream."""
        return self.act_result(images, state).actions

    def close(self) -> None:
        """Half-close the stream and wait (bounded) for the server to finish it."""
        self._teardown(graceful=True)

    def __enter__(self) -> "EpisodeStream":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
