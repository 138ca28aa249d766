"""Shared pytest fixtures for the ``hamlet_client`` tests.

Two kinds of servers:

* ``fake_server`` — an in-process ``grpc.server`` running :class:`FakePolicyService`, a small
  re-implementation of the contract's semantics (exactly-once steps, replay of the last step,
  the error codes) with fault injection. Fast; needs nothing but grpcio.
* ``server`` — a live ``hamlet serve`` subprocess (session scope) on free local ports; yields its
  ``host:port``. The binary is ``$HAMLET_BIN`` or ``<repo>/target/debug/hamlet``; if it does not
  exist (or ``HAMLET_BUILD=1``) ``cargo build --bin hamlet`` runs in the repo root first.

``HAMLET_LIVE`` chooses what happens when the live server cannot be had:

* ``auto`` (default): skip the live tests, with the reason, if the binary cannot be built or
  exits before serving (e.g. while the server is still being written). A server that starts but
  never becomes ready within ``HAMLET_READY_TIMEOUT`` seconds (default 180) is a failure.
* ``1``: every such case is a failure (use this in CI).
* ``0``: skip the live tests.
"""

from __future__ import annotations

import collections
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
import warnings
import zlib
from concurrent import futures
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import grpc
import numpy as np
import pytest

DIST_DIR = Path(__file__).resolve().parents[1]
# Test the working tree, even if an older copy of the distribution is pip-installed.
sys.path.insert(0, str(DIST_DIR))


def _find_repo_root() -> Path:
    for parent in DIST_DIR.parents:
        if (parent / "Cargo.toml").exists():
            return parent
    return DIST_DIR.parents[1]


REPO_ROOT = _find_repo_root()

from hamlet_client._proto.hamlet.v1 import policy_pb2 as pb  # noqa: E402
from hamlet_client._proto.hamlet.v1 import policy_pb2_grpc as pb_grpc  # noqa: E402
from hamlet_client.codec import decode_image, decode_tensor, encode_tensor  # noqa: E402

# ------------------------------------------------------------------------------------------------
# In-process fake server
# ------------------------------------------------------------------------------------------------


@dataclass
class Fault:
    """An injected failure for one call of ``method``.

    ``phase="before"`` aborts before the call does anything; ``phase="after"`` does the work
    (advancing the episode) and then aborts, as if the answer were lost on the way back;
    ``delay`` sleeps that many seconds after the work and then answers normally (into a
    client deadline, if the delay is longer).
    """

    code: grpc.StatusCode | None
    details: str = "injected fault"
    phase: str = "before"
    delay: float = 0.0


@dataclass
class _FakeEpisode:
    instruction: str
    next_step: int = 0
    last_request: bytes | None = None  # serialized observation of the last answered step
    last_response: pb.ActResponse | None = None


@dataclass
class FakePolicyService(pb_grpc.PolicyServiceServicer):
    """The contract's semantics for the default model's embodiment, without a model.

    Actions are deterministic in (episode id, step): ``uniform(-1, 1)`` from a seeded generator.
    """

    cameras: dict[str, tuple[int, int]] = field(default_factory=lambda: {"table": (64, 64), "wrist": (64, 64)})
    state_dim: int = 4
    action_dim: int = 4
    action_horizon: int = 16
    history_length: int = 4
    actions_dtype: int = pb.FLOAT32
    faults: dict[str, list[Fault]] = field(default_factory=lambda: collections.defaultdict(list))
    calls: list[tuple[str, Any]] = field(default_factory=list)
    episodes: dict[str, _FakeEpisode] = field(default_factory=dict)
    ended: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        self.lock = threading.Lock()

    # -- helpers --------------------------------------------------------------------------------

    def inject(self, method: str, code: grpc.StatusCode | None, details: str = "injected fault", *,
               phase: str = "before", delay: float = 0.0, times: int = 1) -> None:
        """Make the next ``times`` calls of ``method`` fail (see :class:`Fault`)."""
        self.faults[method].extend(Fault(code, details, phase, delay) for _ in range(times))

    def _take_fault(self, method: str) -> Fault | None:
        with self.lock:
            return self.faults[method].pop(0) if self.faults[method] else None

    def steps_seen(self, episode_id: str | None = None) -> list[int]:
        """Step numbers of every Act/StreamAct request received, in order."""
        return [r.step for m, r in self.calls if m in ("Act", "StreamAct") and episode_id in (None, r.episode_id)]

    @staticmethod
    def expected_actions(episode_id: str, step: int, horizon: int = 16, dim: int = 4) -> np.ndarray:
        rng = np.random.default_rng(zlib.crc32(f"{episode_id}:{step}".encode()))
        return rng.uniform(-1.0, 1.0, size=(horizon, dim)).astype(np.float32)

    def _validate(self, obs: pb.Observation, context: grpc.ServicerContext) -> None:
        names = set(obs.images)
        for name in sorted(set(self.cameras) - names):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, f'observation.images: missing camera "{name}"')
        for name in sorted(names - set(self.cameras)):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, f'observation.images: unknown camera "{name}"')
        for name, (h, w) in self.cameras.items():
            img = obs.images[name]
            if (img.height, img.width) != (h, w):
                context.abort(
                    grpc.StatusCode.INVALID_ARGUMENT,
                    f'observation.images["{name}"]: expected {h}x{w}, got {img.height}x{img.width}',
                )
            try:
                decode_image(img)
            except Exception as err:  # noqa: BLE001
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, f'observation.images["{name}"]: {err}')
        if obs.state.dtype != pb.FLOAT32 or list(obs.state.shape) != [self.state_dim]:
            context.abort(
                grpc.StatusCode.INVALID_ARGUMENT,
                f"observation.state: expected FLOAT32 [{self.state_dim}], got "
                f"{pb.DType.Name(obs.state.dtype)} {list(obs.state.shape)}",
            )
        if not np.all(np.isfinite(decode_tensor(obs.state))):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "observation.state: NaN or Inf")

    def _act(self, method: str, request: pb.ActRequest, context: grpc.ServicerContext) -> pb.ActResponse:
        with self.lock:
            self.calls.append((method, request))
        fault = self._take_fault(method)
        if fault is not None and fault.phase == "before" and fault.code is not None:
            context.abort(fault.code, fault.details)
        with self.lock:
            ep = self.episodes.get(request.episode_id)
            if ep is None:
                why = "ended" if request.episode_id in self.ended else "unknown"
                context.abort(grpc.StatusCode.NOT_FOUND, f"episode {request.episode_id!r} is {why}")
            obs_bytes = request.observation.SerializeToString(deterministic=True)
            if ep.last_response is not None and request.step == ep.next_step - 1:
                if obs_bytes != ep.last_request:
                    context.abort(
                        grpc.StatusCode.FAILED_PRECONDITION,
                        f"step {request.step} was already answered with another observation; "
                        f"expected step {ep.next_step}",
                    )
                resp = pb.ActResponse()
                resp.CopyFrom(ep.last_response)
                resp.replayed = True
            elif request.step != ep.next_step:
                context.abort(
                    grpc.StatusCode.FAILED_PRECONDITION,
                    f"step {request.step} out of order; expected step {ep.next_step}",
                )
            else:
                self._validate(request.observation, context)
                actions = self.expected_actions(request.episode_id, request.step, self.action_horizon, self.action_dim)
                resp = pb.ActResponse(
                    episode_id=request.episode_id,
                    step=request.step,
                    actions=encode_tensor(actions, self.actions_dtype),
                    history_filled=min(request.step + 1, self.history_length),
                    timing=pb.Timing(queue_ms=0.1, decode_ms=0.2, backbone_ms=1.0, memory_ms=0.3,
                                     action_head_ms=2.0, total_ms=3.6),
                )
                ep.last_request = obs_bytes
                ep.last_response = resp
                ep.next_step += 1
        if fault is not None and fault.delay:
            time.sleep(fault.delay)
        if fault is not None and fault.phase == "after" and fault.code is not None:
            context.abort(fault.code, fault.details)
        return resp

    # -- PolicyService --------------------------------------------------------------------------

    def GetMetadata(self, request: pb.GetMetadataRequest, context: grpc.ServicerContext) -> pb.PolicyMetadata:
        self.calls.append(("GetMetadata", request))
        fault = self._take_fault("GetMetadata")
        if fault is not None and fault.code is not None:
            context.abort(fault.code, fault.details)
        return pb.PolicyMetadata(
            model_name="fake-tiny",
            cameras=[pb.CameraSpec(name=n, height=h, width=w) for n, (h, w) in self.cameras.items()],
            state_dim=self.state_dim,
            action_dim=self.action_dim,
            action_horizon=self.action_horizon,
            history_length=self.history_length,
            moment_tokens=4,
            memory_mode="hamlet",
            state_names=["x", "y", "z", "gripper"],
            action_names=["dx", "dy", "dz", "gripper"],
            instructions=["pick the cube"],
        )

    def StartEpisode(self, request: pb.StartEpisodeRequest, context: grpc.ServicerContext) -> pb.StartEpisodeResponse:
        self.calls.append(("StartEpisode", request))
        fault = self._take_fault("StartEpisode")
        if fault is not None and fault.phase == "before" and fault.code is not None:
            context.abort(fault.code, fault.details)
        if not request.instruction.strip():
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "instruction: must not be empty")
        eid = request.episode_id or uuid.uuid4().hex
        with self.lock:
            if eid in self.episodes:
                context.abort(grpc.StatusCode.ALREADY_EXISTS, f"episode {eid!r} is live")
            self.episodes[eid] = _FakeEpisode(request.instruction)
            self.ended.discard(eid)
        if fault is not None and fault.phase == "after" and fault.code is not None:
            context.abort(fault.code, fault.details)
        return pb.StartEpisodeResponse(episode_id=eid, history_length=self.history_length)

    def Act(self, request: pb.ActRequest, context: grpc.ServicerContext) -> pb.ActResponse:
        return self._act("Act", request, context)

    def StreamAct(self, request_iterator: Iterator[pb.ActRequest], context: grpc.ServicerContext) -> Iterator[pb.ActResponse]:
        for request in request_iterator:
            yield self._act("StreamAct", request, context)

    def EndEpisode(self, request: pb.EndEpisodeRequest, context: grpc.ServicerContext) -> pb.EndEpisodeResponse:
        self.calls.append(("EndEpisode", request))
        fault = self._take_fault("EndEpisode")
        if fault is not None and fault.phase == "before" and fault.code is not None:
            context.abort(fault.code, fault.details)
        with self.lock:
            ep = self.episodes.pop(request.episode_id, None)
            if ep is None:
                why = "ended" if request.episode_id in self.ended else "unknown"
                context.abort(grpc.StatusCode.NOT_FOUND, f"episode {request.episode_id!r} is {why}")
            self.ended.add(request.episode_id)
        if fault is not None and fault.phase == "after" and fault.code is not None:
            context.abort(fault.code, fault.details)
        return pb.EndEpisodeResponse(steps=ep.next_step)


@dataclass
class FakeServer:
    """A running in-process fake: its ``target`` and its ``service`` (for injection and inspection)."""

    target: str
    service: FakePolicyService
    grpc_server: grpc.Server


@pytest.fixture(scope="session")
def diagnostic():
    """Loads a script of ``docs/results/diagnostics/`` as a module: ``diagnostic("scene_probe")``.
    That directory goes on ``sys.path`` first, since the scripts import one another."""
    import importlib.util

    directory = REPO_ROOT / "docs" / "results" / "diagnostics"
    if str(directory) not in sys.path:
        sys.path.insert(0, str(directory))

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, directory / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture
def fake_server() -> Iterator[FakeServer]:
    """An in-process fake ``PolicyService`` on a free local port."""
    service = FakePolicyService()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
    pb_grpc.add_PolicyServiceServicer_to_server(service, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        yield FakeServer(f"127.0.0.1:{port}", service, server)
    finally:
        server.stop(grace=None)


@pytest.fixture
def obs() -> dict[str, Any]:
    """A valid observation for the default embodiment: ``{"images": {...}, "state": ...}``."""
    rng = np.random.default_rng(0)
    return {
        "images": {
            "table": rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8),
            "wrist": rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8),
        },
        "state": np.array([0.1, -0.2, 0.3, 1.0], dtype=np.float32),
    }


# ------------------------------------------------------------------------------------------------
# Live `hamlet serve`
# ------------------------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tail(text: str, lines: int = 60) -> str:
    return "\n".join(text.splitlines()[-lines:])


@dataclass
class LiveServer:
    """A running ``hamlet serve`` subprocess."""

    target: str
    metrics_target: str
    process: subprocess.Popen[bytes]
    log_path: Path

    def log(self) -> str:
        """Everything the server wrote to stdout and stderr so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""


_LIVE: LiveServer | None = None


def _live_mode() -> str:
    mode = os.environ.get("HAMLET_LIVE", "auto").strip().lower()
    return {"true": "1", "yes": "1", "false": "0", "no": "0"}.get(mode, mode)


def _unavailable(reason: str) -> None:
    """Skip (auto mode) or fail (HAMLET_LIVE=1) the live tests with ``reason``."""
    if _live_mode() == "1":
        pytest.fail(f"live server required (HAMLET_LIVE=1): {reason}", pytrace=False)
    pytest.skip(f"live server not available: {reason} (set HAMLET_LIVE=1 to make this a failure)")


def _hamlet_binary() -> Path:
    env_bin = os.environ.get("HAMLET_BIN")
    binary = Path(env_bin) if env_bin else REPO_ROOT / "target" / "debug" / "hamlet"
    if env_bin and not binary.exists():
        _unavailable(f"HAMLET_BIN={env_bin} does not exist")
    if env_bin or (binary.exists() and os.environ.get("HAMLET_BUILD") != "1"):
        return binary
    cmd = ["cargo", "build", "--bin", "hamlet"]
    timeout = float(os.environ.get("HAMLET_BUILD_TIMEOUT", "3600"))
    try:
        proc = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError:
        _unavailable("cargo is not installed and the hamlet binary does not exist")
    except subprocess.TimeoutExpired:
        _unavailable(f"`{' '.join(cmd)}` did not finish within {timeout:.0f}s")
    if proc.returncode != 0:
        _unavailable(f"`{' '.join(cmd)}` failed (exit {proc.returncode}):\n{_tail(proc.stderr, 40)}")
    if not binary.exists():
        _unavailable(f"`{' '.join(cmd)}` succeeded but {binary} does not exist")
    return binary


@pytest.fixture(scope="session")
def live_server() -> Iterator[LiveServer]:
    """A live ``hamlet serve`` for the whole session (see the module docstring)."""
    global _LIVE
    if _live_mode() == "0":
        pytest.skip("live server tests disabled (HAMLET_LIVE=0)")
    binary = _hamlet_binary()
    from hamlet_client import HamletError, PolicyClient

    port, metrics_port = _free_port(), _free_port()
    log_file = tempfile.NamedTemporaryFile(prefix="hamlet-serve-", suffix=".log", delete=False)
    cmd = [str(binary), "serve", "--listen", f"127.0.0.1:{port}", "--metrics-listen", f"127.0.0.1:{metrics_port}"]
    proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=log_file, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    log_file.close()
    live = LiveServer(f"127.0.0.1:{port}", f"127.0.0.1:{metrics_port}", proc, Path(log_file.name))
    ready_timeout = float(os.environ.get("HAMLET_READY_TIMEOUT", "180"))
    deadline = time.monotonic() + ready_timeout
    try:
        with PolicyClient(live.target, timeout=2.0, retries=0) as client:
            while True:
                if proc.poll() is not None:
                    _unavailable(
                        f"`{' '.join(cmd)}` exited with code {proc.returncode} before serving; "
                        f"its output:\n{_tail(live.log(), 40)}"
                    )
                try:
                    status = client.health()
                    if status == "SERVING":
                        break
                except HamletError as err:
                    if err.code == grpc.StatusCode.UNIMPLEMENTED:  # no health service: try the API
                        try:
                            client.metadata()
                            break
                        except HamletError:
                            pass
                if time.monotonic() > deadline:
                    pytest.fail(
                        f"`{' '.join(cmd)}` did not become ready (health SERVING) within {ready_timeout:.0f}s; "
                        f"its output:\n{_tail(live.log(), 60)}",
                        pytrace=False,
                    )
                time.sleep(0.2)
    except BaseException:
        _stop(proc)
        raise
    _LIVE = live
    try:
        yield live
    finally:
        _LIVE = None
        _stop(proc)
        try:
            os.unlink(live.log_path)
        except OSError:
            pass


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL after ``HAMLET_STOP_TIMEOUT`` seconds (default 15)."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=float(os.environ.get("HAMLET_STOP_TIMEOUT", "15")))
    except subprocess.TimeoutExpired:
        warnings.warn("hamlet serve did not exit after SIGTERM; killing it", stacklevel=2)
        proc.kill()
        proc.wait(timeout=10)


@pytest.fixture(scope="session")
def server(live_server: LiveServer) -> str:
    """The ``host:port`` of a live ``hamlet serve`` (session scope)."""
    return live_server.target


@pytest.fixture
def live_client(server: str) -> Iterator[Any]:
    """A :class:`hamlet_client.PolicyClient` connected to the live server (generous timeout)."""
    from hamlet_client import PolicyClient

    with PolicyClient(server, timeout=60.0) as client:
        yield client


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """Attach the live server's recent output to the report of every failing live test."""
    outcome = yield
    report = outcome.get_result()
    if report.failed and _LIVE is not None and "live_server" in getattr(item, "fixturenames", ()):
        report.sections.append(("hamlet serve output (last 60 lines)", _tail(_LIVE.log(), 60)))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test that uses the live server with ``live`` (select with ``-m live`` / ``-m 'not live'``)."""
    for item in items:
        if "live_server" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.live)
