"""Conversions between numpy arrays and the contract's ``Tensor`` and ``Image`` messages.

Tensors are little-endian and row-major; ``RAW_RGB8`` images are height x width x 3 bytes.
"""

from __future__ import annotations

import io
from typing import Literal

import numpy as np

from ._proto.hamlet.v1 import policy_pb2 as pb
from .errors import ProtocolError

__all__ = ["ImageFormat", "encode_tensor", "decode_tensor", "encode_image", "decode_image"]

#: Image encodings the client can send: raw HWC bytes (default, no CPU cost), PNG or JPEG.
ImageFormat = Literal["raw", "png", "jpeg"]

# numpy dtype (explicit little-endian) for each wire dtype; BFLOAT16 is handled by hand.
_NP_BY_DTYPE: dict[int, np.dtype] = {
    pb.FLOAT32: np.dtype("<f4"),
    pb.FLOAT64: np.dtype("<f8"),
    pb.FLOAT16: np.dtype("<f2"),
    pb.UINT8: np.dtype("u1"),
    pb.INT32: np.dtype("<i4"),
    pb.INT64: np.dtype("<i8"),
}
_DTYPE_BY_KIND: dict[str, int] = {
    "float32": pb.FLOAT32,
    "float64": pb.FLOAT64,
    "float16": pb.FLOAT16,
    "uint8": pb.UINT8,
    "int32": pb.INT32,
    "int64": pb.INT64,
}


def encode_tensor(array: np.ndarray, dtype: int | None = None) -> pb.Tensor:
    """Encode ``array`` as a ``Tensor`` (shape kept, little-endian, row-major).

    Args:
        array: any array-like.
        dtype: the wire dtype (``policy_pb2.FLOAT32``...). ``None`` keeps the array's dtype,
            which must be one of float32/64/16, uint8, int32, int64.
    """
    arr = np.asarray(array)
    if dtype is None:
        if arr.dtype.name not in _DTYPE_BY_KIND:
            raise TypeError(f"cannot encode a tensor of dtype {arr.dtype}; convert it first")
        dtype = _DTYPE_BY_KIND[arr.dtype.name]
    if dtype == pb.BFLOAT16:
        bits = np.ascontiguousarray(arr, dtype="<f4").view("<u4")
        # round to nearest even, as torch does (NaN payloads are not preserved)
        rounded = (bits + 0x7FFF + ((bits >> 16) & 1)) >> 16
        data = rounded.astype("<u2").tobytes()
    elif dtype in _NP_BY_DTYPE:
        data = np.ascontiguousarray(arr, dtype=_NP_BY_DTYPE[dtype]).tobytes()
    else:
        raise ValueError(f"unknown tensor dtype {dtype}")
    return pb.Tensor(dtype=dtype, shape=list(arr.shape), data=data)  # type: ignore[arg-type]


def decode_tensor(tensor: pb.Tensor) -> np.ndarray:
    """Decode a ``Tensor`` into a numpy array of its dtype and shape (BFLOAT16 -> float32).

    Raises :class:`~hamlet_client.errors.ProtocolError` on an unknown dtype, a negative dimension
    or a data length that does not match the shape.
    """
    shape = tuple(int(d) for d in tensor.shape)
    if any(d < 0 for d in shape):
        raise ProtocolError(f"tensor has a negative dimension: shape {list(shape)}")
    count = int(np.prod(shape, dtype=np.int64))
    if tensor.dtype == pb.BFLOAT16:
        itemsize = 2
    elif tensor.dtype in _NP_BY_DTYPE:
        itemsize = _NP_BY_DTYPE[tensor.dtype].itemsize
    else:
        raise ProtocolError(f"tensor has unknown dtype {pb.DType.Name(tensor.dtype) if tensor.dtype in pb.DType.values() else tensor.dtype}")
    if len(tensor.data) != count * itemsize:
        raise ProtocolError(
            f"tensor data is {len(tensor.data)} bytes, expected {count * itemsize} "
            f"for shape {list(shape)} of {pb.DType.Name(tensor.dtype)}"
        )
    if tensor.dtype == pb.BFLOAT16:
        bits = np.frombuffer(tensor.data, dtype="<u2").astype("<u4") << 16
        return bits.view("<f4").astype(np.float32).reshape(shape)
    return np.frombuffer(tensor.data, dtype=_NP_BY_DTYPE[tensor.dtype]).reshape(shape).copy()


def encode_image(image: np.ndarray, fmt: ImageFormat = "raw") -> pb.Image:
    """Encode an (H, W, 3) uint8 RGB image as an ``Image`` message.

    Args:
        image: array of shape (height, width, 3) and dtype uint8.
        fmt: ``"raw"`` (``RAW_RGB8``), ``"png"`` or ``"jpeg"`` (lossy; needs pillow).

    Raises ``ValueError`` if the array is not (H, W, 3) uint8: such an array has no RGB8 encoding.
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"image must have shape (height, width, 3), got {arr.shape}")
    h, w = int(arr.shape[0]), int(arr.shape[1])
    if fmt == "raw":
        return pb.Image(encoding=pb.RAW_RGB8, height=h, width=w, data=np.ascontiguousarray(arr).tobytes())
    from PIL import Image as PILImage

    buf = io.BytesIO()
    if fmt == "png":
        PILImage.fromarray(arr, "RGB").save(buf, format="PNG")
        return pb.Image(encoding=pb.PNG, height=h, width=w, data=buf.getvalue())
    if fmt == "jpeg":
        PILImage.fromarray(arr, "RGB").save(buf, format="JPEG", quality=95)
        return pb.Image(encoding=pb.JPEG, height=h, width=w, data=buf.getvalue())
    raise ValueError(f"unknown image format {fmt!r}; expected 'raw', 'png' or 'jpeg'")


def decode_image(image: pb.Image) -> np.ndarray:
    """Decode an ``Image`` message into an (H, W, 3) uint8 array (the inverse of :func:`encode_image`)."""
    if image.encoding == pb.RAW_RGB8:
        expected = image.height * image.width * 3
        if len(image.data) != expected:
            raise ValueError(f"RAW_RGB8 image is {len(image.data)} bytes, expected {expected}")
        return np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.width, 3).copy()
    if image.encoding in (pb.PNG, pb.JPEG):
        from PIL import Image as PILImage

        return np.asarray(PILImage.open(io.BytesIO(image.data)).convert("RGB"), dtype=np.uint8)
    raise ValueError(f"unknown image encoding {image.encoding}")
