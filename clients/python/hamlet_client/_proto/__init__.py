"""Generated protobuf/gRPC stubs for ``hamlet.v1`` (see ``scripts/gen_stubs.py``; do not edit)."""
