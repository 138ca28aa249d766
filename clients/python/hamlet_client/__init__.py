"""Python client of the HAMLET policy server (``hamlet.v1.PolicyService`` over gRPC).

- :class:`PolicyClient` — a connection: :meth:`~PolicyClient.metadata`,
  :meth:`~PolicyClient.start_episode`, :meth:`~PolicyClient.stream_episode`.
- :class:`Episode` — one robot run: :meth:`~Episode.act` (observation in, ``[k, A]`` float32
  actions out; steps numbered and retried for you), :meth:`~Episode.end`, :meth:`~Episode.stream`.
- Errors: :class:`HamletError` and one subclass per status code.
- ``python -m hamlet_client.eval`` — success-rate evaluation against the ``hamlet_sim`` tasks.
"""

from .client import ActResult, CameraSpec, Episode, EpisodeStream, PolicyClient, PolicyMetadata, Timing
from .codec import decode_image, decode_tensor, encode_image, encode_tensor
from .errors import (
    DeadlineExceeded,
    EpisodeExists,
    EpisodeNotFound,
    HamletError,
    InvalidObservation,
    ProtocolError,
    ServerBusy,
    ServerUnavailable,
    StepConflict,
)

__version__ = "0.1.0"

__all__ = [
    "PolicyClient",
    "Episode",
    "EpisodeStream",
    "PolicyMetadata",
    "CameraSpec",
    "Timing",
    "ActResult",
    "HamletError",
    "InvalidObservation",
    "EpisodeNotFound",
    "EpisodeExists",
    "StepConflict",
    "ServerBusy",
    "ServerUnavailable",
    "DeadlineExceeded",
    "ProtocolError",
    "encode_tensor",
    "decode_tensor",
    "encode_image",
    "decode_image",
]
