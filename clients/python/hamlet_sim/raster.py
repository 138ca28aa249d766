"""Pure-numpy rasterization of axis-aligned rectangles and disks.

A :class:`Canvas` maps a square window of the table plane (``center``, ``half_width``, in table
units) onto an ``size × size`` RGB image (kept as one packed ``uint32`` per pixel while drawing,
which makes every fill a scalar store). A pixel is painted when its *center* lies inside the
shape, so drawing is exact and deterministic: the same world gives the same bytes, and a shape
that contains another geometrically also contains it in pixels (a cup that covers a cube hides
every pixel of it). Only the pixels of a shape's bounding box are touched, which keeps a frame
at a few dozen microseconds. Rectangles are filled as exact index ranges (the pixels whose
centers pass the same inside test), disks and rings through masks over their bounding boxes.
"""

from __future__ import annotations

import functools
import math

import numpy as np

Color = tuple[int, int, int]


class Canvas:
    """An RGB image showing the table-plane window ``center ± half_width`` (x → columns, y → rows)."""

    def __init__(self, size: int, center: tuple[float, float], half_width: float) -> None:
        self.size = size
        self.x0 = center[0] - half_width
        self.y0 = center[1] - half_width
        self.px = 2.0 * half_width / size  # table units per pixel
        idx = _centers(size)
        self._xs = self.x0 + idx * self.px  # pixel-center x of each column
        self._ys = self.y0 + idx * self.px  # pixel-center y of each row
        self.buf = np.zeros((size, size), dtype="<u4")  # byte order R, G, B, 0

    @property
    def img(self) -> np.ndarray:
        """The image as ``(size, size, 3)`` uint8 RGB (a fresh array)."""
        return np.ascontiguousarray(self.buf.view(np.uint8).reshape(self.size, self.size, 4)[:, :, :3])

    def fill(self, color: Color) -> None:
        """Paint the whole image."""
        self.buf[:, :] = pack(color)

    def _span(self, lo: float, hi: float, origin: float) -> tuple[int, int]:
        """Indices ``a:b`` of the pixels whose centers ``origin + (k + 0.5) * px`` lie in ``[lo, hi]``."""
        a = max(0, math.ceil((lo - origin) / self.px - 0.5))
        b = min(self.size, math.floor((hi - origin) / self.px - 0.5) + 1)
        return a, b

    def rect(self, cx: float, cy: float, hx: float, hy: float, color: Color) -> None:
        """Axis-aligned rectangle centered at ``(cx, cy)`` with half sizes ``hx, hy`` (table units)."""
        j0, j1 = self._span(cx - hx, cx + hx, self.x0)
        i0, i1 = self._span(cy - hy, cy + hy, self.y0)
        if j0 < j1 and i0 < i1:
            self.buf[i0:i1, j0:j1] = pack(color)

    def disk(self, cx: float, cy: float, r: float, color: Color) -> None:
        """Filled disk of radius ``r`` centered at ``(cx, cy)`` (table units)."""
        j0, j1 = self._span(cx - r, cx + r, self.x0)
        i0, i1 = self._span(cy - r, cy + r, self.y0)
        if j0 >= j1 or i0 >= i1:
            return
        dx = self._xs[j0:j1] - cx
        dy = self._ys[i0:i1] - cy
        mask = (dy * dy)[:, None] + (dx * dx)[None, :] <= r * r
        self.buf[i0:i1, j0:j1][mask] = pack(color)

    def ring(self, cx: float, cy: float, r_out: float, r_in: float, color: Color) -> None:
        """Annulus between radii ``r_in`` and ``r_out``."""
        j0, j1 = self._span(cx - r_out, cx + r_out, self.x0)
        i0, i1 = self._span(cy - r_out, cy + r_out, self.y0)
        if j0 >= j1 or i0 >= i1:
            return
        dx = self._xs[j0:j1] - cx
        dy = self._ys[i0:i1] - cy
        d2 = (dy * dy)[:, None] + (dx * dx)[None, :]
        mask = (d2 <= r_out * r_out) & (d2 >= r_in * r_in)
        self.buf[i0:i1, j0:j1][mask] = pack(color)

    def rect_px(self, i0: int, i1: int, j0: int, j1: int, color: Color) -> None:
        """Rectangle in pixel coordinates (rows ``i0:i1``, columns ``j0:j1``), clipped to the image."""
        i0, j0 = max(0, i0), max(0, j0)
        i1, j1 = min(self.size, i1), min(self.size, j1)
        if i0 < i1 and j0 < j1:
            self.buf[i0:i1, j0:j1] = pack(color)


@functools.lru_cache(maxsize=8)
def _centers(size: int) -> np.ndarray:
    c = np.arange(size, dtype=np.float64) + 0.5
    c.flags.writeable = False
    return c


@functools.lru_cache(maxsize=4096)
def shade(color: Color, factor: float) -> Color:
    """Scale a color's brightness by ``factor`` (clipped to 0..255)."""
    return tuple(int(min(255, max(0, round(c * factor)))) for c in color)  # type: ignore[return-value]


@functools.lru_cache(maxsize=4096)
def pack(color: Color) -> np.uint32:
    """An RGB color as the little-endian packed ``uint32`` the canvas stores."""
    return np.uint32(color[0] | (color[1] << 8) | (color[2] << 16))
