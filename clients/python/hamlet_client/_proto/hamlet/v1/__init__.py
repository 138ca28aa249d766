"""Generated stubs: the ``hamlet.v1`` proto package (``policy_pb2``, ``policy_pb2_grpc``)."""
