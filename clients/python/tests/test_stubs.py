"""The committed gRPC stubs are exactly what ``scripts/gen_stubs.py`` makes from the proto."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

DIST_DIR = Path(__file__).resolve().parents[1]


def _load_gen_stubs():
    spec = importlib.util.spec_from_file_location("gen_stubs", DIST_DIR / "scripts" / "gen_stubs.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_committed_stubs_match_regenerated(tmp_path: Path) -> None:
    pytest.importorskip("grpc_tools", reason="grpcio-tools is not installed (pip install '.[test]')")
    gen = _load_gen_stubs()
    written = gen.generate(tmp_path)
    assert [p.name for p in written] == list(gen.GENERATED)
    for path in written:
        committed = gen.STUB_DIR / path.name
        assert committed.exists(), f"{committed} is missing; run scripts/gen_stubs.py"
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} differs from what scripts/gen_stubs.py generates from "
            f"{gen.PROTO_ROOT}; regenerate with `python3 scripts/gen_stubs.py` (grpcio-tools pinned in pyproject)"
        )


def test_stubs_import_and_match_contract() -> None:
    from hamlet_client._proto.hamlet.v1 import policy_pb2 as pb
    from hamlet_client._proto.hamlet.v1 import policy_pb2_grpc as pb_grpc

    assert pb.DESCRIPTOR.name == "hamlet/v1/policy.proto"
    assert pb.DESCRIPTOR.package == "hamlet.v1"
    service = pb.DESCRIPTOR.services_by_name["PolicyService"]
    assert [m.name for m in service.methods] == ["GetMetadata", "StartEpisode", "Act", "EndEpisode", "StreamAct"]
    stream = service.methods_by_name["StreamAct"]
    assert stream.client_streaming and stream.server_streaming
    assert hasattr(pb_grpc, "PolicyServiceStub") and hasattr(pb_grpc, "add_PolicyServiceServicer_to_server")
    assert pb.DType.Value("FLOAT32") == 1 and pb.ImageEncoding.Value("RAW_RGB8") == 1


def test_no_absolute_proto_imports() -> None:
    """The grpc module imports its messages relatively, so no top-level ``hamlet`` package is needed."""
    source = (DIST_DIR / "hamlet_client" / "_proto" / "hamlet" / "v1" / "policy_pb2_grpc.py").read_text()
    assert "from hamlet.v1" not in source
    assert "from . import policy_pb2" in source
