"""Image-processing primitives that behave like MATLAB's, for ``reference`` mode.

The authors' label generator is a MATLAB demo.  Reproducing its labels pixel for
pixel needs the same bicubic resize (with antialiasing), Canny detector, Hough
transform, line-segment extraction, ``bwarea``, ``mapminmax`` and zero-padded
median filter.  Each function here is written from the documented behaviour of
the MATLAB function of the same name, vectorised with numpy/OpenCV.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import scipy.sparse as sp

from ..masks import bounding_slices
from ..kernels import (  # (round_half_away: MATLAB's round, shared with the kernels' numpy twins)
    canny_maxima, hough_votes, lab_f, label_lookup, level_counts, round_half_away, row_minmax, sparse_rows, window_sums,
)

__all__ = [
    "round_half_away",
    "imresize_bicubic",
    "canny",
    "hough",
    "houghpeak",
    "houghlines",
    "HoughSegment",
    "bwarea_by_label",
    "mapminmax_rows",
    "medfilt2_binary",
    "rgb2lab",
]


# --------------------------------------------------------------------------- imresize
def _cubic(x: np.ndarray) -> np.ndarray:
    ax = np.abs(x)
    ax2 = ax * ax
    ax3 = ax2 * ax
    return (1.5 * ax3 - 2.5 * ax2 + 1.0) * (ax <= 1) + (-0.5 * ax3 + 2.5 * ax2 - 4.0 * ax + 2.0) * ((ax > 1) & (ax <= 2))


def _contributions(in_len: int, out_len: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights and (0-based) source indices of MATLAB's bicubic, antialiased resize."""
    scale = out_len / in_len
    width = 4.0
    if scale < 1:
        kernel = lambda x: scale * _cubic(scale * x)  # noqa: E731 - local kernel
        width = width / scale
    else:
        kernel = _cubic
    x = np.arange(1, out_len + 1, dtype=np.float64)[:, None]
    u = x / scale + 0.5 * (1 - 1 / scale)
    left = np.floor(u - width / 2)
    taps = int(np.ceil(width)) + 2
    idx = left + np.arange(taps)[None, :]
    w = kernel(u - idx)
    w = w / w.sum(axis=1, keepdims=True)
    aux = np.concatenate([np.arange(in_len), np.arange(in_len)[::-1]])
    idx = aux[np.mod(idx.astype(np.int64) - 1, 2 * in_len)]
    keep = np.any(w != 0, axis=0)
    return w[:, keep], idx[:, keep]


@lru_cache(maxsize=16)
def _resize_matrix(in_len: int, out_len: int) -> sp.csr_matrix:
    """The resize along one axis as a sparse ``out_len x in_len`` matrix.

    Zero weights inside a tap window are stored explicitly, so that an infinite
    input meets them as ``0 * inf = NaN``, as in MATLAB's weighted sums.
    """
    w, idx = _contributions(in_len, out_len)
    rows = np.repeat(np.arange(out_len), w.shape[1])
    m = sp.coo_matrix((w.ravel(), (rows, idx.ravel())), shape=(out_len, in_len)).tocsr()
    m.sort_indices()
    return m


@lru_cache(maxsize=16)
def _typed_resize_matrix(in_len: int, out_len: int, dtype: str) -> sp.csr_matrix:
    return _resize_matrix(in_len, out_len).astype(dtype)


def _resize_axis0(a: np.ndarray, out_len: int, dtype: type) -> np.ndarray:
    """The resize along the rows, in ``dtype``; a uint8 image is read as it is and
    comes back rounded half up and saturated, as MATLAB rounds after each pass."""
    m = _typed_resize_matrix(a.shape[0], out_len, np.dtype(dtype).str)
    out = sparse_rows(m.indptr, m.indices, m.data, a.reshape(a.shape[0], -1), out_len, to_uint8=a.dtype == np.uint8)
    return out.reshape((out_len,) + a.shape[1:])


def imresize_bicubic(image: np.ndarray, out_shape: tuple[int, int]) -> np.ndarray:
    """MATLAB ``imresize(image, out_shape)`` (bicubic, antialiasing on shrink).

    Rows are resized first, then columns (MATLAB resizes the dimension that
    shrinks most first; for equal factors, rows first).  Arithmetic is IEEE, so
    an infinite input spreads to its neighbourhood as +-inf or NaN exactly as in
    MATLAB.  uint8 input is rounded half up and saturated after each pass
    (computed in float32, which changes a handful of pixels by one grey level);
    other input is computed in float64.
    """
    dtype = np.float32 if image.dtype == np.uint8 else np.float64
    a = image if image.dtype == np.uint8 else image.astype(dtype, copy=False)
    if out_shape[1] / image.shape[1] < out_shape[0] / image.shape[0]:  # columns first
        return _resize_axis0(_resize_axis1(a, out_shape[1], dtype), out_shape[0], dtype)
    return _resize_axis1(_resize_axis0(a, out_shape[0], dtype), out_shape[1], dtype)


@lru_cache(maxsize=16)
def _interleaved_matrix(in_len: int, out_len: int, channels: int, dtype: str) -> sp.csr_matrix:
    """The resize along the columns of an image whose ``channels`` are interleaved
    (``H x W*channels``): ``kron(M, I)``, each output's taps in ``M``'s order, its
    stored zeros kept (as :func:`_resize_matrix`'s)."""
    m = _resize_matrix(in_len, out_len).astype(dtype)
    if channels == 1:
        return m
    k = sp.kron(m, sp.identity(channels, dtype=dtype, format="csr"), format="csr")
    k.sort_indices()
    assert k.nnz == m.nnz * channels
    return k


def _resize_axis1(a: np.ndarray, out_len: int, dtype: type) -> np.ndarray:
    """The resize along the columns, every channel at once: the image's columns
    become rows (OpenCV's transposition, in cache-sized blocks), the row pass runs
    over them with the interleaved matrix (the same sums, in the same order, as
    channel by channel; uint8 rounded as there), and the result is transposed back."""
    h, channels = a.shape[0], 1 if a.ndim == 2 else a.shape[2]
    k = _interleaved_matrix(a.shape[1], out_len, channels, np.dtype(dtype).str)
    columns = cv2.transpose(np.ascontiguousarray(a).reshape(h, -1))
    out = sparse_rows(k.indptr, k.indices, k.data, columns, out_len * channels, to_uint8=a.dtype == np.uint8)
    return cv2.transpose(out).reshape((h, out_len) + a.shape[2:])


# --------------------------------------------------------------------------- Canny
@lru_cache(maxsize=8)
def _canny_kernels(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    extent = int(np.ceil(4 * sigma))
    x = np.arange(-extent, extent + 1, dtype=np.float64)
    g = np.exp(-(x**2) / (2 * sigma**2)) / (np.sqrt(2 * np.pi) * sigma)
    g /= g.sum()
    dg = np.gradient(g)
    pos, neg = dg > 0, dg < 0
    dg[pos] /= dg[pos].sum()
    dg[neg] /= abs(dg[neg].sum())
    g.flags.writeable = dg.flags.writeable = False  # (cached: shared by every call)
    return g, dg


def _conv_replicate(image: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    """Separable *convolution* (kernels flipped) with replicated borders."""
    return cv2.sepFilter2D(
        image, cv2.CV_64F, kx[::-1].copy(), ky[::-1].copy(), borderType=cv2.BORDER_REPLICATE
    )


def canny(image: np.ndarray, sigma: float = np.sqrt(2.0), percent_not_edges: float = 0.7, threshold_ratio: float = 0.4) -> np.ndarray:
    """MATLAB ``edge(image, 'canny')`` with automatic thresholds.

    Derivative-of-Gaussian gradients, thresholds from the 64-bin histogram of the
    normalised gradient magnitude (70 % of pixels are not edges, low = 0.4 *
    high), non-maximum suppression by interpolation along the gradient, and
    hysteresis by 8-connected selection of weak edges that touch a strong one.
    """
    a = np.asarray(image, np.float64)
    m, n = a.shape
    g, dg = _canny_kernels(sigma)
    one = np.ones(1)
    dx = _conv_replicate(_conv_replicate(a, one, g), dg, one)
    dy = _conv_replicate(_conv_replicate(a, g, one), one, dg)
    mag = np.hypot(dx, dy)
    magmax = mag.max()
    if magmax > 0:
        mag = mag / magmax
    counts = level_counts(mag, 63)
    high = (np.argmax(np.cumsum(counts) > percent_not_edges * m * n) + 1) / 64.0
    low = threshold_ratio * high
    weak, strong = canny_maxima(dx, dy, mag, low, high)
    if not strong.any():
        return np.zeros((m, n), bool)
    n_labels, labels = cv2.connectedComponents(weak.view(np.uint8), connectivity=8)
    keep = np.zeros(n_labels, bool)
    keep[labels[strong]] = True
    keep[0] = False
    return label_lookup(keep, labels)


# --------------------------------------------------------------------------- Hough
@dataclass(frozen=True)
class HoughSegment:
    """A line segment in image coordinates (x = column, y = row, 0-based)."""

    x1: float
    y1: float
    x2: float
    y2: float
    theta_deg: float
    rho: float
    votes: int

    @property
    def length_sq(self) -> float:
        return (self.x2 - self.x1) ** 2 + (self.y2 - self.y1) ** 2


def _theta_rho(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    m, n = shape
    theta = np.arange(-90.0, 90.0)
    q = int(np.ceil(np.hypot(m - 1, n - 1)))
    rho = np.linspace(-q, q, 2 * q + 1)
    return theta, rho


def hough(bw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MATLAB ``hough(bw)``: theta -90..89 deg in 1 deg steps, rho resolution 1.

    Returns ``(H, theta_deg, rho)`` with ``H[rho_index, theta_index]``.
    """
    theta, rho = _theta_rho(bw.shape)
    y, x = np.nonzero(bw)
    return hough_votes(x, y, np.deg2rad(theta), rho[0], rho.size), theta, rho


def houghpeak(H: np.ndarray) -> tuple[int, int] | None:
    """The single strongest cell of MATLAB ``houghpeaks(H, 1)`` (column-major tie order)."""
    if H.size == 0 or H.max() <= 0:
        return None
    flat_cm = np.argmax(H.T.ravel())
    t_idx, r_idx = divmod(int(flat_cm), H.shape[0])
    return r_idx, t_idx


def houghlines(
    bw: np.ndarray,
    theta: np.ndarray,
    rho: np.ndarray,
    peak: tuple[int, int],
    fill_gap: float = 20.0,
    min_length: float = 40.0,
) -> list[HoughSegment]:
    """MATLAB ``houghlines`` for one peak: segments of the pixels of that Hough cell.

    Pixels are ordered along the line, split where consecutive pixels are more
    than ``fill_gap`` apart, and segments shorter than ``min_length`` dropped.
    """
    r_idx, t_idx = peak
    cols_major = np.nonzero(bw.T)  # MATLAB's find() is column-major
    x, y = cols_major[0].astype(np.float64), cols_major[1].astype(np.float64)
    t = np.deg2rad(theta[t_idx])
    rb = round_half_away(x * np.cos(t) + y * np.sin(t) - rho[0]).astype(np.int64)
    sel = rb == r_idx
    xs, ys = x[sel], y[sel]
    if xs.size == 0:
        return []
    if ys.max() - ys.min() > xs.max() - xs.min():
        order = np.lexsort((xs, ys))
    else:
        order = np.lexsort((ys, xs))
    xs, ys = xs[order], ys[order]
    gaps = np.nonzero(np.diff(xs) ** 2 + np.diff(ys) ** 2 > fill_gap**2)[0]
    bounds = np.concatenate([[-1], gaps, [xs.size - 1]])
    segments = []
    for a, b in zip(bounds[:-1] + 1, bounds[1:]):
        if (xs[b] - xs[a]) ** 2 + (ys[b] - ys[a]) ** 2 >= min_length**2:
            segments.append(
                HoughSegment(xs[a], ys[a], xs[b], ys[b], float(theta[t_idx]), float(rho[r_idx]), int(b - a + 1))
            )
    return segments


# --------------------------------------------------------------------------- bwarea
# Weight of each 2x2 pattern (bits: top-left 1, top-right 2, bottom-left 4, bottom-right 8).
_BWAREA_LUT = np.zeros(16)
for _p in range(16):
    _bits = [(_p >> k) & 1 for k in range(4)]
    _s = sum(_bits)
    if _s == 1:
        _BWAREA_LUT[_p] = 0.25
    elif _s == 2:
        diagonal = (_bits[0] and _bits[3]) or (_bits[1] and _bits[2])
        _BWAREA_LUT[_p] = 0.75 if diagonal else 0.5
    elif _s == 3:
        _BWAREA_LUT[_p] = 0.875
    elif _s == 4:
        _BWAREA_LUT[_p] = 1.0


def bwarea_by_label(labels: np.ndarray, n_labels: int) -> np.ndarray:
    """MATLAB ``bwarea`` of each labelled set, all at once.

    ``labels`` holds 0 for background and 1..n_labels for disjoint sets that are
    never 8-adjacent to each other (so every 2x2 window sees at most one set).
    """
    return window_sums(labels, n_labels, _BWAREA_LUT)


# --------------------------------------------------------------------------- misc
def mapminmax_rows(x: np.ndarray, inside: np.ndarray | None = None) -> np.ndarray:
    """MATLAB ``mapminmax(x, 0, 1)``: every row min-max normalised on its own,
    of ``x`` set to 0 outside the mask ``inside`` where one is given.

    Rows whose values are all equal map to 0 (MATLAB's treatment of a zero range).
    """
    if x.dtype == np.float32 and x.ndim == 2 and x.shape[1] and not np.isnan(x).any():
        return row_minmax(x, inside)  # (R_o: one compiled pass)
    if inside is not None:
        x = np.where(inside, x, np.zeros((), x.dtype))
    lo = x.min(axis=1, keepdims=True)
    rng = x.max(axis=1, keepdims=True) - lo
    out = np.zeros_like(x, dtype=np.float64)
    np.divide(x - lo, rng, out=out, where=rng > 0)
    return out


def medfilt2_binary(mask: np.ndarray, size: int = 5) -> np.ndarray:
    """MATLAB ``medfilt2(mask, [size size])`` for a 0/1 mask (zero-padded borders).

    Counted only around the True pixels (their bounding box, widened by the
    window): farther away a window holds none, and the median is 0."""
    out = np.zeros(mask.shape, bool)
    roi = bounding_slices(mask, margin=size // 2)  # (a sparse anomaly mask: a fraction of the image)
    if roi is None:
        return out
    small = size * size <= 255  # (the count fits in 8 bits: four times less to add up than in float)
    src = np.ascontiguousarray(mask[roi], bool).view(np.uint8) if small else mask[roi].astype(np.float32)
    count = cv2.boxFilter(src, -1, (size, size), normalize=False, borderType=cv2.BORDER_CONSTANT)
    # (a whole count exceeds half the window where it exceeds its whole part: an integer
    # comparison, ten times faster than one of uint8 counts with a float)
    out[roi] = count > (size * size) // 2 if small else count > (size * size) / 2.0
    return out


_SRGB_LINEAR_LUT = np.where(
    np.arange(256) / 255.0 <= 0.04045,
    np.arange(256) / 255.0 / 12.92,
    ((np.arange(256) / 255.0 + 0.055) / 1.055) ** 2.4,
)
_SRGB_TO_XYZ = np.array(
    [[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750], [0.0193339, 0.1191920, 0.9503041]]
)
_D65 = np.array([0.9504, 1.0, 1.0888])
_SRGB_LINEAR_LUT_F32 = _SRGB_LINEAR_LUT.astype(np.float32).reshape(256, 1)
_XYZ_OVER_WHITE = (_SRGB_TO_XYZ / _D65[:, None]).astype(np.float32)
_F_DIFFERENCES = np.array([[0, 1, 0], [1, -1, 0], [0, 1, -1]], np.float32)
_LAB_SCALES = np.array([[116, 0, 0, -16], [0, 500, 0, 0], [0, 0, 200, 0]], np.float32)
"""L = 116 f_y - 16, a = 500 (f_x - f_y), b = 200 (f_y - f_z)."""


def rgb2lab(rgb: np.ndarray) -> np.ndarray:
    """MATLAB ``rgb2lab`` of a uint8 sRGB image (D65 white), float32 H x W x 3:
    linear RGB by table lookup, XYZ / white by a 3x3 matrix, the cube root (or
    its linear toe below ``(6/29)^3``), and Lab from its differences.

    >>> lab = rgb2lab(np.array([[[255, 255, 255], [0, 0, 0], [255, 0, 0]]], np.uint8))
    >>> [[round(float(v), 1) + 0.0 for v in px] for px in lab[0]]
    [[100.0, 0.0, 0.0], [0.0, 0.0, 0.0], [53.2, 80.1, 67.2]]
    """
    if rgb.dtype != np.uint8:
        raise TypeError(f"rgb2lab expects uint8 RGB, got {rgb.dtype}")
    lin = cv2.LUT(rgb, _SRGB_LINEAR_LUT_F32)
    xyz = cv2.transform(lin, _XYZ_OVER_WHITE)
    f = lab_f(xyz, (6 / 29) ** 3, 1 / (3 * (6 / 29) ** 2), 4 / 29)  # (the cube root rounded from float64)
    return cv2.transform(cv2.transform(f, _F_DIFFERENCES), _LAB_SCALES)  # (differences first, as MATLAB: grey has a = b = 0)
