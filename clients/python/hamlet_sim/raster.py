"""Pure-numpy rasterization of axis-aligned rectangles and disks.

A :class:`Canvas` maps a square window of the table plane (``center``, ``half_width``, in table
units) onto an ``size × size`` RGB image. A pixel is painted when its *center* lies inside the
shape, so drawing is exact and deterministic: the same world gives the same bytes, and a shape
that contains another geometrically also contains it in pixels (a cup that covers a cube hides
every pixel of it). Only the pixels of a shape's bounding box are touched, which keeps a frame
at a few dozen microseconds.
"""

from __future__ import annotations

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
        idx = np.arange(size, dtype=np.float64) + 0.5
        self._xs = self.x0 + idx * self.px  # pixel-center x of each column
        self._ys = self.y0 + idx * self.px  # pixel-center y of each row
        self.img = np.zeros((size, size, 3), dtype=np.uint8)

    def fill(self, color: Color) -> None:
        """Paint the whole image."""
        self.img[:, :] = color

    def _span(self, lo: float, hi: float, origin: float) -> tuple[int, int]:
        a = max(0, math.ceil((lo - origin) / self.px - 0.5))
        b = min(self.size, math.floor((hi - origin) / self.px - 0.5) + 1)
        return a, b

    def rect(self, cx: float, cy: float, hx: float, hy: float, color: Color) -> None:
        """Axis-aligned rectangle centered at ``(cx, cy)`` with half sizes ``hx, hy`` (table units)."""
        j0, j1 = self._span(cx - hx, cx + hx, self.x0)
        i0, i1 = self._span(cy - hy, cy + hy, self.y0)
        if j0 >= j1 or i0 >= i1:
            return
        xs = self._xs[j0:j1]
        ys = self._ys[i0:i1]
        mx = np.abs(xs - cx) <= hx
        my = np.abs(ys - cy) <= hy
        mask = my[:, None] & mx[None, :]
        self.img[i0:i1, j0:j1][mask] = color

    def disk(self, cx: float, cy: float, r: float, color: Color) -> None:
        """Filled disk of radius ``r`` centered at ``(cx, cy)`` (table units)."""
        j0, j1 = self._span(cx - r, cx + r, self.x0)
        i0, i1 = self._span(cy - r, cy + r, self.y0)
        if j0 >= j1 or i0 >= i1:
            return
        dx = self._xs[j0:j1] - cx
        dy = self._ys[i0:i1] - cy
        mask = (dy * dy)[:, None] + (dx * dx)[None, :] <= r * r
        self.img[i0:i1, j0:j1][mask] = color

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
        self.img[i0:i1, j0:j1][mask] = color

    def rect_px(self, i0: int, i1: int, j0: int, j1: int, color: Color) -> None:
        """Rectangle in pixel coordinates (rows ``i0:i1``, columns ``j0:j1``), clipped to the image."""
        i0, j0 = max(0, i0), max(0, j0)
        i1, j1 = min(self.size, i1), min(self.size, j1)
        if i0 < i1 and j0 < j1:
            self.img[i0:i1, j0:j1] = color


def shade(color: Color, factor: float) -> Color:
    """Scale a color's brightness by ``factor`` (clipped to 0..255)."""
    return tuple(int(min(255, max(0, round(c * factor)))) for c in color)  # type: ignore[return-value]
