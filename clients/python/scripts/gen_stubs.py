#!/usr/bin/env python3
"""Generate the committed Python gRPC stubs for ``proto/hamlet/v1/policy.proto``.

The stubs live under ``hamlet_client/_proto/hamlet/v1/`` and are committed, so that
``pip install ./clients/python`` needs neither ``protoc`` nor ``grpcio-tools``.
``tests/test_stubs.py`` regenerates them into a temporary directory and checks that they
match the committed files byte for byte, so run this script after every change to the proto::

    pip install './clients/python[test]'      # brings the pinned grpcio-tools
    python3 clients/python/scripts/gen_stubs.py

protoc writes absolute imports (``from hamlet.v1 import policy_pb2``) into the gRPC module,
which would need a top-level ``hamlet`` package on ``sys.path``. This script rewrites that one
import into a relative one, so the stubs work from inside ``hamlet_client._proto.hamlet.v1``
while the descriptor keeps its canonical file name ``hamlet/v1/policy.proto`` (the name the
server's reflection service reports).
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tempfile
from pathlib import Path

#: Directory of this distribution (``clients/python``).
DIST_DIR = Path(__file__).resolve().parents[1]
#: The repository's proto root (``proto/``), containing ``hamlet/v1/policy.proto``.
PROTO_ROOT = DIST_DIR.parents[1] / "proto"
#: Proto files to compile, relative to :data:`PROTO_ROOT`.
PROTO_FILES = ("hamlet/v1/policy.proto",)
#: Where the committed stubs live.
STUB_DIR = DIST_DIR / "hamlet_client" / "_proto" / "hamlet" / "v1"
#: The generated files, relative to the stub directory.
GENERATED = ("policy_pb2.py", "policy_pb2.pyi", "policy_pb2_grpc.py")

_ABS_IMPORT = re.compile(rb"^from hamlet\.v1 import (\w+_pb2) as (\w+)$", re.MULTILINE)


def _fix_imports(source: bytes) -> bytes:
    """Turn ``from hamlet.v1 import x_pb2 as y`` into ``from . import x_pb2 as y``."""
    return _ABS_IMPORT.sub(rb"from . import \1 as \2", source)


def generate(out_dir: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Compile the protos with grpcio-tools and write the stub files into ``out_dir``.

    Returns the written paths (``out_dir / name`` for each name in :data:`GENERATED`).
    Raises ``ImportError`` if grpcio-tools is not installed and ``RuntimeError`` if protoc fails.
    """
    from grpc_tools import protoc  # imported here so the module imports without grpcio-tools

    import grpc_tools

    well_known = Path(grpc_tools.__file__).parent / "_proto"
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        args = [
            "grpc_tools.protoc",
            f"-I{proto_root}",
            f"-I{well_known}",
            f"--python_out={tmp}",
            f"--pyi_out={tmp}",
            f"--grpc_python_out={tmp}",
            *PROTO_FILES,
        ]
        rc = protoc.main(args)
        if rc != 0:
            raise RuntimeError(f"protoc failed with exit code {rc}: {' '.join(args)}")
        written = []
        for name in GENERATED:
            src = Path(tmp) / "hamlet" / "v1" / name
            dst = out_dir / name
            dst.write_bytes(_fix_imports(src.read_bytes()))
            written.append(dst)
    return written


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: regenerate the stubs (default) or check them (``--check``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=STUB_DIR, help="output directory")
    parser.add_argument(
        "--check",
        action="store_true",
        help="do not write; exit 1 if the committed stubs differ from freshly generated ones",
    )
    args = parser.parse_args(argv)
    if args.check:
        with tempfile.TemporaryDirectory() as tmp:
            stale = [
                p.name
                for p in generate(Path(tmp))
                if not (STUB_DIR / p.name).exists() or (STUB_DIR / p.name).read_bytes() != p.read_bytes()
            ]
        if stale:
            print(f"stale stubs in {STUB_DIR}: {', '.join(stale)}; run {__file__}", file=sys.stderr)
            return 1
        print("stubs are up to date")
        return 0
    for path in generate(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
