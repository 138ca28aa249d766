"""Exceptions raised by :mod:`hamlet_client`, one per gRPC status code the server uses.

Every exception is a :class:`HamletError` carrying the gRPC ``code`` and the server's
``details`` message (which names the offending field and the expected value).
"""

from __future__ import annotations

import re

import grpc

__all__ = [
    "HamletError",
    "InvalidObservation",
    "EpisodeNotFound",
    "EpisodeExists",
    "StepConflict",
    "ServerBusy",
    "ServerUnavailable",
    "DeadlineExceeded",
    "ProtocolError",
    "from_rpc_error",
]


class HamletError(Exception):
    """Base class of every error raised by the client.

    Attributes:
        code: the gRPC status code, or ``None`` for errors detected by the client itself.
        details: the server's (or client's) message.
    """

    def __init__(self, details: str, code: grpc.StatusCode | None = None) -> None:
        super().__init__(f"{code.name}: {details}" if code is not None else details)
        self.code: grpc.StatusCode | None = code
        self.details: str = details


class InvalidObservation(HamletError):
    """``INVALID_ARGUMENT``: a missing/extra camera, wrong image size, bad state, empty instruction..."""


class EpisodeNotFound(HamletError):
    """``NOT_FOUND``: the episode is unknown, ended, expired or evicted (the message says which)."""


class EpisodeExists(HamletError):
    """``ALREADY_EXISTS``: a live episode already uses this id."""


class StepConflict(HamletError):
    """``FAILED_PRECONDITION``: the step number (or the observation of a retried step) does not match.

    Attributes:
        expected_step: the step number the server expects next, parsed from the message,
            or ``None`` if the message does not contain one.
    """

    _EXPECTED = (
        re.compile(r"expect\w*\W+(?:next\W+)?(?:step\W*)?(\d+)", re.IGNORECASE),  # "expected step 3"
        re.compile(r"next\W+step\W+(?:is\W+)?(\d+)", re.IGNORECASE),  # "next step is 3"
    )

    def __init__(self, details: str, code: grpc.StatusCode | None = None) -> None:
        super().__init__(details, code)
        self.expected_step: int | None = None
        for pattern in self._EXPECTED:
            m = pattern.search(details)
            if m:
                self.expected_step = int(m.group(1))
                break


class ServerBusy(HamletError):
    """``RESOURCE_EXHAUSTED``: queue or session capacity is full, or the message is too large."""


class ServerUnavailable(HamletError):
    """``UNAVAILABLE`` after all retries: the server is down, unreachable or draining."""


class DeadlineExceeded(ServerUnavailable):
    """``DEADLINE_EXCEEDED`` after all retries: no answer within the client's timeout."""


class ProtocolError(HamletError):
    """The server's answer does not follow the contract (bad tensor, wrong step...)."""


_BY_CODE: dict[grpc.StatusCode, type[HamletError]] = {
    grpc.StatusCode.INVALID_ARGUMENT: InvalidObservation,
    grpc.StatusCode.NOT_FOUND: EpisodeNotFound,
    grpc.StatusCode.ALREADY_EXISTS: EpisodeExists,
    grpc.StatusCode.FAILED_PRECONDITION: StepConflict,
    grpc.StatusCode.RESOURCE_EXHAUSTED: ServerBusy,
    grpc.StatusCode.UNAVAILABLE: ServerUnavailable,
    grpc.StatusCode.DEADLINE_EXCEEDED: DeadlineExceeded,
}


def from_rpc_error(err: grpc.RpcError) -> HamletError:
    """Map a ``grpc.RpcError`` to the matching :class:`HamletError` subclass.

    Codes without a dedicated class (``INTERNAL``, ``UNIMPLEMENTED``...) map to
    :class:`HamletError` itself.
    """
    code = err.code() if hasattr(err, "code") else grpc.StatusCode.UNKNOWN
    details = (err.details() if hasattr(err, "details") else None) or str(err)
    return _BY_CODE.get(code, HamletError)(details, code)
