"""Figure helpers shared by the run figures (:mod:`fomav.scenario.plots`) and ``fomav log plot``.

A figure cannot show more than its pixels: a line of 12,500 samples on an axes
700 px wide draws ~18 samples into each pixel column. :func:`envelope` keeps,
per pixel column, the first, lowest, highest and last sample (the "M4"
reduction), which rasterises to the same pixels as the full line; paths keep
the points that bend them by more than a tenth of a pixel (:func:`thin_path`).
Figures are plain :class:`~matplotlib.figure.Figure` objects on the Agg canvas
(no pyplot state), written as RGB PNG with light compression (:func:`png_rgb`).

numpy only at import: matplotlib loads with the first figure.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

DPI = 100
# zlib level 1: measured 3-4x faster to encode than the default 6, files ~15 % larger.
PNG_LEVEL = 1
PATH_TOLERANCE = 2.5e-4  # of the largest axis span: ~0.1 px on the path figures


@dataclass(frozen=True)
class Margins:
    """A fixed layout in inches: the space for tick labels, axis labels and titles.

    ``tight_layout`` measured a third of a figure's drawing time (it lays out every
    text once more); fixed margins sized for the labels these figures carry cost nothing.
    """

    left: float = 0.95
    right: float = 0.15
    top: float = 0.6  # a suptitle
    bottom: float = 0.5  # tick labels and the x label
    hgap: float = 0.45  # between rows: x tick labels
    wgap: float = 0.3  # between columns


STACKED = Margins()  # time series stacked in rows, a suptitle
VIEWS = Margins(left=0.75, top=0.45, bottom=0.55, wgap=0.8)  # side by side, a title each
BOX_3D = Margins(left=0.1, right=0.3, top=0.45, bottom=0.1)  # one 3D axes, a title


def new_figure(width: float, height: float) -> Any:
    """A :class:`~matplotlib.figure.Figure` (inches; Agg canvas when saved)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=DPI)


def save(fig: Any, path: Path, margins: Margins = STACKED) -> Path:
    """Lay the figure out with ``margins`` and write it as PNG."""
    w, h = fig.get_size_inches()
    rows, cols = _grid_shape(fig)
    axes_h = max(0.1, (h - margins.top - margins.bottom - (rows - 1) * margins.hgap) / rows)
    axes_w = max(0.1, (w - margins.left - margins.right - (cols - 1) * margins.wgap) / cols)
    fig.subplots_adjust(left=margins.left / w, right=1 - margins.right / w,
                        bottom=margins.bottom / h, top=1 - margins.top / h,
                        hspace=margins.hgap / axes_h, wspace=margins.wgap / axes_w)
    for ax in fig.axes:
        pin_ticks(ax)
    write_png(fig, path)
    return path


def pin_ticks(ax: Any) -> None:
    """Fix the ticks of a 2D axes to those its locator puts inside the view.

    The locator also places one beyond each end, and each tick, drawn or not, is a
    :class:`~matplotlib.axis.Tick` of three lines and two texts built at the draw (a
    quarter of a figure's drawing). Call it with the data and the layout final; an
    equal aspect moves the limits at the draw, so it is applied here first (the draw
    applies it again, to the same limits). 3D axes tick their own way.
    """
    from matplotlib.ticker import FixedLocator

    if ax.name != "rectilinear":
        return
    if ax.get_aspect() != "auto":
        ax.apply_aspect()
    for axis in (ax.xaxis, ax.yaxis):
        lo, hi = sorted(axis.get_view_interval())
        slack = (hi - lo) * 1e-10  # as the axis itself keeps a tick at the edge
        locs = [x for x in axis.get_major_locator()() if lo - slack <= x <= hi + slack]
        axis.set_major_locator(FixedLocator(locs))


# Glyphs unhinted: FreeType's TrueType hinting program ran for every glyph of every text
# drawn, 6 % of the drawing's instructions (position + path2d: 1.31 G hinted, 1.17 G not);
# the text reads the same, its edges a little softer.
TEXT_STYLE = {"text.hinting": "no_hinting"}


def write_png(fig: Any, path: str | Path | BinaryIO) -> None:
    """Draw ``fig`` on an Agg canvas (:data:`TEXT_STYLE`) and write its pixels as an RGB
    PNG (:func:`png_rgb`)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    with matplotlib.rc_context(TEXT_STYLE):
        canvas.draw()
    data = png_rgb(np.asarray(canvas.buffer_rgba()))
    if hasattr(path, "write"):
        path.write(data)
    else:
        Path(path).write_bytes(data)


def png_rgb(pixels: np.ndarray) -> bytes:
    """The RGB of an image ``(h, w, 3 or 4)`` of uint8 as a PNG: rows unfiltered, zlib
    level 1 (an alpha channel is left out).

    The figures are opaque (alpha 255 throughout: dropped), and their white ground and
    flat colours compress as well unfiltered as with the per-row filter search of
    PIL's encoder (``savefig``'s), which was half of the encoding time: measured on the
    nominal run's 7 figures 41 ms against 94 ms, 938 kB against 932 kB.
    """
    h, w, _ = pixels.shape
    raw = np.zeros((h, 1 + 3 * w), np.uint8)  # each row: its filter type, 0 (none), then pixels
    for c in range(3):  # a channel at a time: ~8x faster than copying the (h, w, 3) view
        raw[:, 1 + c::3] = pixels[:, :, c]
    per_metre = round(DPI / 0.0254)
    return b"".join([b"\x89PNG\r\n\x1a\n",
                     _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)),
                     _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
                     _chunk(b"IDAT", zlib.compress(raw, PNG_LEVEL)),
                     _chunk(b"IEND", b"")])


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _grid_shape(fig: Any) -> tuple[int, int]:
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is not None:
            rows, cols = spec.get_geometry()[:2]
            return rows, cols
    return 1, 1


def columns(ax: Any) -> int:
    """Pixel columns the figure of ``ax`` spans (an upper bound for the axes' own)."""
    fig = ax.get_figure()
    return max(1, int(fig.get_figwidth() * DPI))


def envelope(t: np.ndarray, y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to first, min, max, last of each of ``n`` runs of samples.

    Drawn as a line across ``n`` or fewer pixel columns it covers the same pixels
    as the full series; a run of NaN stays NaN (a gap in the line).
    """
    t, y = np.asarray(t), np.asarray(y, dtype=float)
    size = len(y)
    k = -(-size // max(1, n))  # samples per run
    if size <= 4 * n or k < 5:
        return t, y
    runs = size // k
    body = y[: runs * k].reshape(runs, k)
    nan = np.isnan(body)
    lo = np.where(nan, np.inf, body).argmin(axis=1)
    hi = np.where(nan, -np.inf, body).argmax(axis=1)
    idx = np.column_stack([np.zeros(runs, dtype=np.int64), lo, hi, np.full(runs, k - 1)])
    idx.sort(axis=1)
    idx = (idx + (np.arange(runs) * k)[:, None]).ravel()
    idx = np.concatenate([idx, np.arange(runs * k, size)])
    return t[idx], y[idx]


def line(ax: Any, t: np.ndarray, y: np.ndarray, *fmt: str, **kw: Any) -> Any:
    """``ax.plot(t, y, ...)`` of the series reduced to what the figure can show."""
    td, yd = envelope(t, y, columns(ax))
    return ax.plot(td, yd, *fmt, **kw)


def thin_path(p: np.ndarray, tol: float | None = None) -> np.ndarray:
    """Indices of the points of a path ``(N, d)`` needed to draw it within ``tol``.

    Ramer-Douglas-Peucker on each finite stretch (NaN rows are kept: gaps);
    ``tol`` defaults to :data:`PATH_TOLERANCE` of the largest axis span.
    """
    p = np.asarray(p, dtype=float)
    finite = np.isfinite(p).all(axis=1)
    if tol is None:
        span = np.ptp(p[finite], axis=0).max() if finite.any() else 0.0
        tol = PATH_TOLERANCE * span
    tol2 = tol * tol
    keep = ~finite
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        keep[a] = keep[b - 1] = True
        stack = [(a, b - 1)]
        while stack:
            i, j = stack.pop()
            if j - i < 2:
                continue
            d2 = _segment_distance2(p[i + 1:j], p[i], p[j])
            m = int(d2.argmax())
            if d2[m] > tol2:
                keep[i + 1 + m] = True
                stack += [(i, i + 1 + m), (i + 1 + m, j)]
    return np.flatnonzero(keep)


def _segment_distance2(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances of the points ``q`` to the segment ``a``-``b``: |w|² - 2st + s²|v|²
    with the projection s clipped to the segment (no square roots: ~25 % less time)."""
    v = b - a
    w = q - a
    ww = np.einsum("ij,ij->i", w, w)
    vv = float(v @ v)
    if vv <= 0:
        return ww
    t = w @ v
    s = np.clip(t / vv, 0.0, 1.0)
    return ww - s * (2.0 * t - s * vv)


def equal_axes_3d(ax: Any) -> None:
    """Equal data scale on x, y and z (centimetres stay centimetres), limits widened."""
    ax.set_aspect("equal", adjustable="datalim")
