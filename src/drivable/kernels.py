"""The label generator's hot path in compiled kernels, numba where it is installed
(``pip install 'drivable[fast]'``), numpy otherwise.

Each kernel is a pair: a loop, written for numba, that does in one pass over the
pixels (or points) what its numpy twin does in several, and the numpy twin
itself.  The two give the same numbers (the tests hold every pair to
it): float32 operations in the same order, the same truncations.  numba is
imported on the first call, not with the package; ``DRIVABLE_NUMBA=0`` in the
environment keeps the numpy twins (for comparison, or where numba misbehaves).
Compiled kernels are cached on disk (numba's ``cache=True``), release the GIL
(``nogil``) so that decoding threads run beside them, and use no threads of
their own.  ``median`` (one partition) and ``round_half_away`` (MATLAB's round) are
the plain helpers the twins, the fits and the MATLAB ports share.
"""

from __future__ import annotations

import functools
import os
import signal
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import cv2
import numpy as np

__all__ = ["numba_enabled", "numba_switched", "warm_up", "ground_and_height", "lookup_depth", "row_histograms",
    "robust_plane_fit", "hough_votes", "clipped_inside", "median", "round_half_away", "ground_within", "closure_and_reach",
    "label_lookup", "rounded_disparity", "window_sums", "row_minmax", "squared_distance", "lab_f",
    "lookup_u16", "canny_maxima", "level_counts", "within_row_bands", "sparse_rows", "profile_walk", "ring_counts", "without_last_runs",
    "png_unfilter", "png_unfilter_compiled", "contact_walk", "alike_components", "rectangles_min"]


@functools.cache
def numba_enabled() -> bool:
    """Whether the compiled kernels are used: numba imports and ``DRIVABLE_NUMBA`` is not ``0``."""
    if os.environ.get("DRIVABLE_NUMBA", "1").strip() == "0":
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


@contextmanager
def numba_switched(on: bool) -> Iterator[None]:
    """The compiled kernels (``on``) or their numpy twins inside the block, whatever
    ``DRIVABLE_NUMBA`` said before (for comparisons in one process)."""
    saved = os.environ.get("DRIVABLE_NUMBA")
    os.environ["DRIVABLE_NUMBA"] = "1" if on else "0"
    numba_enabled.cache_clear()
    try:
        yield
    finally:
        if saved is None:
            del os.environ["DRIVABLE_NUMBA"]
        else:
            os.environ["DRIVABLE_NUMBA"] = saved
        numba_enabled.cache_clear()


@functools.cache
def _compiled(loop: Callable) -> Callable:
    import numba

    # error_model="numpy": a division by zero gives inf or NaN as in numpy, never an exception
    try:
        return numba.njit(loop, cache=True, nogil=True, error_model="numpy")
    except RuntimeError:  # (no writable cache folder: compiled in every process instead)
        return numba.njit(loop, nogil=True, error_model="numpy")


_NOT_COMPILED: dict[str, str] = {}
"""Kernels numba failed to compile here (name -> why): their numpy twins serve instead."""


_CALLED: set[str] = set()
"""Kernels called in this process already (compiled, or loaded from the cache)."""


@contextmanager
def _signals_held() -> Iterator[None]:
    """numba compiles a kernel, and loads it from its cache, inside C callbacks,
    where an exception that a signal handler raises (Ctrl-C's KeyboardInterrupt,
    SIGTERM's) is printed and dropped, and the program runs on.  SIGINT and SIGTERM
    that arrive meanwhile are held, and raised again once the call is back."""
    if threading.current_thread() is not threading.main_thread():
        yield  # (signal handlers run in the main thread only)
        return
    held: list[int] = []
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    swapped = {s: h for s, h in previous.items() if callable(h)}  # (ignored and default actions stay)
    for s in swapped:
        signal.signal(s, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for s, h in swapped.items():
            signal.signal(s, h)
        for s in held[:1]:
            signal.raise_signal(s)


def _run(loop: Callable, twin: Callable, *args):
    """``loop`` compiled, called on ``args``; its ``twin`` where numba is off or cannot compile it."""
    if numba_enabled() and loop.__name__ not in _NOT_COMPILED:
        try:
            if loop.__name__ in _CALLED:
                return _compiled(loop)(*args)
            with _signals_held():
                out = _compiled(loop)(*args)
            _CALLED.add(loop.__name__)
            return out
        except Exception as exc:  # (a numba that cannot compile a kernel here: its twin gives the same numbers)
            from numba.core.errors import NumbaError

            if not isinstance(exc, NumbaError):
                raise
            _NOT_COMPILED[loop.__name__] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            warnings.warn(f"numba could not compile {loop.__name__} ({_NOT_COMPILED[loop.__name__]}); "
                          "its numpy twin is used", RuntimeWarning, stacklevel=3)
    return twin(*args)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, on tiny inputs of the
    types the label generator passes, so that a stream's first frame is not late
    by the compilation (seconds the first time, a fraction of one from the cache).
    Nothing happens without numba."""
    if not numba_enabled():
        return
    image, mask = np.ones((4, 4), np.float32), np.ones((4, 4), bool)
    tables = np.ones(65536, np.float32), np.ones(65536, np.int32)
    for table in tables:
        table.flags.writeable = False  # (as prepare's tables are: numba types read-only arrays apart)
    points = np.arange(12, dtype=np.float64)
    ground_and_height(image, (0.0, 0.1, 1.0), 500.0, np.zeros(3, np.float32), 0.02)
    indices = np.zeros(2, np.int32)
    indices.flags.writeable = False  # (as prepare's nearest-pixel indices are)
    for depth in (np.zeros((4, 4), np.uint16), np.zeros((4, 4), np.uint16)[:, 1:]):  # (a whole frame, a crop of one)
        lookup_depth(depth, *tables, indices, indices)
    row_histograms(np.zeros((4, 4), np.int32), 3, 2)
    robust_plane_fit(points, points % 3, points)
    profile_walk(image, image, reach=120.0, max_depth=6000.0, bin_mm=200.0, offset=121, units=64, band=100.0, step=26.0, min_pixels=1)
    hough_votes(points, points, np.zeros(3), -20.0, 60)
    clipped_inside(image, mask, 0.02, 0.5)
    ground_within(image, image, 50.0, 8.0)
    closure_and_reach(mask, image, image, image, 8.0, 50.0)
    label_lookup(np.zeros(2, bool), np.zeros((4, 4), np.int32))
    without_last_runs(mask)
    for dilated in (np.zeros((4, 4), np.uint16), np.zeros((4, 4), np.float32)):  # (labels as touching_counts dilates them)
        ring_counts(dilated, np.zeros((4, 4), np.int32), 2, mask, mask)
    rounded_disparity(np.ones((4, 4)))
    window_sums(np.zeros((4, 4), np.int32), 1, np.zeros(16))
    row_minmax(image)
    row_minmax(image, mask)
    squared_distance(np.ones((4, 4, 3), np.float32), np.ones((4, 4, 3), np.float32))
    lab_f(np.ones((4, 4, 3), np.float32), 0.01, 7.8, 0.14)
    canny_maxima(np.ones((4, 4)), np.ones((4, 4)), np.ones((4, 4)), 0.1, 0.2)
    level_counts(np.ones((4, 4)), 63)
    within_row_bands(np.ones((4, 4), np.int32), np.zeros(4), np.ones(4))
    pointers, columns = np.array([0, 1], np.int32), np.zeros(1, np.int32)
    for rows, weights, to_uint8 in ((np.ones((2, 6), np.uint8), np.ones(1, np.float32), True), (np.ones((2, 6)), np.ones(1), False)):
        sparse_rows(pointers, columns, weights, rows, 1, to_uint8)  # (the resize's passes over colour and over disparity)
        sparse_rows(pointers, columns, weights, rows[:, 1:], 1, to_uint8)  # (over a crop: rows where they lie)
    float_table = np.ones(65536)
    float_table.flags.writeable = False
    for depth in (np.zeros((4, 4), np.uint16), np.zeros((4, 4), np.uint16)[:, 1:]):  # (a whole frame, a crop of one)
        lookup_u16(float_table, depth)
    contact_walk(np.zeros(1, np.int64), np.zeros(1, np.int64), np.ones(1), np.ones(1), image, image, np.zeros((4, 4), bool))
    alike_components(mask, image, 0.1)
    starts = np.zeros(2, np.int32)
    rectangles_min(np.zeros(4, np.uint16), starts, starts, starts, np.zeros(2, np.uint16), 2)  # (bags' depth registered to colour)
    for bpp in (1, 2, 3, 4):  # (a label, depth, colour, colour with alpha)
        png_unfilter(np.zeros((2, 1 + 2 * bpp), np.uint8), bpp)


# --- the ground's disparity under every pixel and the height above it -------------------------


def _ground_and_height_loop(disparity, along, down, lift, lift_scale, camera_height_mm):
    h, w = disparity.shape
    ground = np.empty((h, w), np.float32)
    height = np.empty((h, w), np.float32)
    last = lift.size - 1
    one, top, zero = np.float32(1.0), np.float32(last), np.float32(0.0)
    index, lifted = np.empty(w, np.int64), np.empty(w, np.float32)
    for i in range(h):  # (row by row in three loops: the table read apart, the arithmetic vectorises)
        row, ground_row, height_row, below = disparity[i], ground[i], height[i], down[i]
        for j in range(w):
            t = row[j] * lift_scale
            k = 0  # (NaN and negative disparities: no correction)
            if t >= top:
                k = last
            elif t >= zero:
                k = int(t)
            index[j] = k
        for j in range(w):
            lifted[j] = lift[index[j]]
        for j in range(w):
            g = (along[j] + below) + lifted[j]
            ground_row[j] = g
            d = row[j]
            height_row[j] = camera_height_mm * (one - g / d) if d > 0 else np.float32(np.nan)
    return ground, height


def _ground_and_height_numpy(disparity, along, down, lift, lift_scale, camera_height_mm):
    ground = along[None, :] + down[:, None]
    scaled = cv2.multiply(disparity, float(lift_scale))
    np.clip(scaled, 0, lift.size - 1, out=scaled)  # (infinite: the last entry)
    with np.errstate(invalid="ignore"):
        index = scaled.astype(np.intp)
    np.maximum(index, 0, out=index)  # (NaN: whatever the cast makes of it, then 0)
    ground += np.take(lift, index)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = camera_height_mm * (np.float32(1.0) - ground / disparity)
    height[~(disparity > 0)] = np.nan
    return ground, height


def ground_and_height(
    disparity: np.ndarray,
    plane: tuple[float, float, float],
    camera_height_mm: float,
    lift: np.ndarray | None = None,
    lift_step: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The ground's disparity under every pixel and every pixel's height above it (mm).

    The ground is the disparity plane ``a u + b v + c`` (``plane = (a, b, c)``),
    raised where it bends by ``lift[int(d / lift_step)]`` (a table indexed by the
    pixel's own disparity ``d``; index 0 where ``d`` is NaN, the last entry beyond
    the table).  The height is :func:`~drivable.sslg.ground.height_above_ground`'s
    ``h (1 - d_ground / d)``, NaN where ``d`` is not positive.

    >>> g, h = ground_and_height(np.array([[20.0, 10.0, np.nan]], np.float32), (0.0, 0.0, 10.0), 400.0)
    >>> g.tolist(), h.tolist()
    ([[10.0, 10.0, 10.0]], [[200.0, 0.0, nan]])
    """
    disparity = np.ascontiguousarray(disparity, dtype=np.float32)
    rows, cols = disparity.shape
    a, b, c = (np.float32(x) for x in plane)
    along = a * np.arange(cols, dtype=np.float32) + c
    down = b * np.arange(rows, dtype=np.float32)
    lift = np.zeros(1, np.float32) if lift is None else np.ascontiguousarray(lift, dtype=np.float32)
    return _run(_ground_and_height_loop, _ground_and_height_numpy, disparity, along, down, lift,
                np.float32(1.0 / lift_step), np.float32(camera_height_mm))


# --- depth to disparity by table ----------------------------------------------------------------


def _lookup_depth_loop(depth, disparity_table, rounded_table, rows, cols):
    h, w = rows.size, cols.size
    disparity = np.empty((h, w), np.float32)
    rounded = np.empty((h, w), np.int32)
    top = -1
    for i in range(h):
        line = depth[rows[i]]
        for j in range(w):
            z = line[cols[j]]
            disparity[i, j] = disparity_table[z]
            r = rounded_table[z]
            rounded[i, j] = r
            top = max(top, r)
    return disparity, rounded, top


def _lookup_depth_numpy(depth, disparity_table, rounded_table, rows, cols):
    index = depth[rows[:, None], cols[None, :]].astype(np.intp)  # (once: np.take converts any other index type on every call)
    rounded = np.take(rounded_table, index)
    return np.take(disparity_table, index), rounded, int(rounded.max(initial=-1))


def lookup_depth(depth: np.ndarray, disparity_table: np.ndarray, rounded_table: np.ndarray,
                 rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """The disparity and rounded disparity of every pixel of a uint16 depth image,
    read from tables of all 65536 depths, and the largest rounded disparity;
    ``rows`` and ``cols`` (int32 indices) sample the image at their crossings
    first (a nearest-neighbour resize in the same pass; all of it by default).

    >>> disparity = np.full(65536, np.nan, np.float32); disparity[2] = 2.5
    >>> rounded = np.full(65536, -1, np.int32); rounded[2] = 3
    >>> lookup_depth(np.array([[0, 2]], np.uint16), disparity, rounded)
    (array([[nan, 2.5]], dtype=float32), array([[-1,  3]], dtype=int32), 3)
    >>> lookup_depth(np.array([[0, 2]], np.uint16), disparity, rounded, cols=np.array([1, 1, 0], np.int32))[1]
    array([[ 3,  3, -1]], dtype=int32)
    """
    if depth.dtype != np.uint16 or depth.ndim != 2 or disparity_table.shape != (65536,) or rounded_table.shape != (65536,):
        raise ValueError("lookup_depth takes 2-D uint16 depth and tables of all 65536 depths")
    rows, cols = (np.arange(n, dtype=np.int32) if ix is None else np.ascontiguousarray(ix, np.int32)
                  for ix, n in ((rows, depth.shape[0]), (cols, depth.shape[1])))
    if (rows.size and not 0 <= rows.min() <= rows.max() < depth.shape[0]) or (cols.size and not 0 <= cols.min() <= cols.max() < depth.shape[1]):
        raise ValueError("lookup_depth: rows and cols must index the depth image")
    if depth.strides[1] != depth.itemsize:
        depth = np.ascontiguousarray(depth)  # (rows each contiguous, as a crop's are, are read where they lie)
    disparity, rounded, top = _run(_lookup_depth_loop, _lookup_depth_numpy, depth, disparity_table, rounded_table, rows, cols)
    return disparity, rounded, int(top)


# --- the ground's height profile along the view -------------------------------------------------


def _profile_walk_loop(height, depth, reach, max_depth, bin_mm, offset, units, band, step, min_pixels):
    hf, zf = height.ravel(), depth.ravel()
    ht, zt = height.dtype.type, depth.dtype.type  # (the thresholds in the maps' own type, as numpy compares them)
    reach_t, max_t, bin_t, offset_t, units_t = ht(reach), zt(max_depth), zt(bin_mm), ht(offset), ht(units)
    bins, heights = np.empty(hf.size, np.int64), np.empty(hf.size, np.int64)
    n, lo, hi = 0, np.int64(2**62), np.int64(-(2**62))
    for i in range(hf.size):
        h, z = hf[i], zf[i]
        if abs(h) < reach_t and z > 0 and z < max_t:
            b = np.int64(np.floor(z / bin_t))
            bins[n], heights[n] = b, np.int64(np.rint((h + offset_t) * units_t))  # (the height in 1/units mm, offset)
            lo, hi = min(lo, b), max(hi, b)
            n += 1
    if n == 0:
        return np.int64(0), np.zeros(0, np.int64), np.zeros(0)
    n_bins = hi - lo + 1
    starts = np.zeros(n_bins + 1, np.int64)
    for i in range(n):
        starts[bins[i] - lo + 1] += 1
    for k in range(n_bins):
        starts[k + 1] += starts[k]
    by_bin, filled = np.empty(n, np.int64), starts[:-1].copy()
    for i in range(n):
        k = bins[i] - lo
        by_bin[filled[k]] = heights[i]
        filled[k] += 1
    base = offset * units
    found, profile, level, count = np.empty(n_bins, np.int64), np.empty(n_bins), 0.0, 0
    within = np.empty(n, np.int64)
    for k in range(n_bins):
        low, high, m = base + (level - band) * units, base + (level + band) * units, 0
        for v in by_bin[starts[k] : starts[k + 1]]:
            if low < v < high:  # (strictly within the band)
                within[m] = v
                m += 1
        if m < min_pixels:
            continue
        part = np.partition(within[:m], m // 2)  # (the median by selection: the order statistics a sort gives)
        upper = float(part[m // 2])
        median = (upper if m % 2 else 0.5 * (float(part[: m // 2].max()) + upper)) - base
        if abs(median / units - level) <= step:
            level = median / units
        found[count], profile[count] = k, level
        count += 1
    return lo, found[:count], profile[:count]


def _profile_walk_numpy(height, depth, reach, max_depth, bin_mm, offset, units, band, step, min_pixels):
    with np.errstate(invalid="ignore"):
        near = (np.abs(height) < reach) & (depth > 0) & (depth < max_depth)
    z, h = depth[near], height[near]
    if z.size == 0:
        return 0, np.zeros(0, np.int64), np.zeros(0)
    bins = np.floor(z / bin_mm).astype(np.int64)
    lo = int(bins.min())
    n_bins = int(bins.max()) - lo + 1
    stride = 2 * offset * units  # (one sort of one key, by bin and then height: a median is an index)
    key = np.sort(((bins - lo) * stride + np.rint((h + offset) * units).astype(np.int64)).astype(np.int32 if n_bins * stride < 2**31 else np.int64))
    edges = np.searchsorted(key, np.arange(n_bins + 1) * stride)
    found, profile, level = [], [], 0.0
    for k in range(n_bins):
        base = k * stride + offset * units  # (key - base: the height in key units)
        part = key[edges[k] : edges[k + 1]]
        a = np.searchsorted(part, base + (level - band) * units, side="right")
        b = np.searchsorted(part, base + (level + band) * units, side="left")
        if b - a < min_pixels:
            continue
        mid = (a + b) // 2
        m = ((float(part[mid]) if (b - a) % 2 else 0.5 * (float(part[mid - 1]) + float(part[mid]))) - base) / units
        if abs(m - level) <= step:
            level = m
        found.append(k)
        profile.append(level)
    return lo, np.array(found, np.int64), np.array(profile, np.float64)


def profile_walk(height: np.ndarray, depth: np.ndarray, *, reach: float, max_depth: float, bin_mm: float, offset: int,
                 units: int, band: float, step: float, min_pixels: int) -> tuple[int, np.ndarray, np.ndarray]:
    """The walk of :func:`drivable.sslg.ground.ground_profile` over depth bins from
    near to far: of the pixels with ``|height| < reach`` and ``0 < depth < max_depth``,
    binned by ``floor(depth / bin_mm)``, each bin's median of the heights (in
    ``1/units`` mm, ``offset`` mm up, rounded) strictly within ``band`` of the profile
    so far, taken where at least ``min_pixels`` are and followed where it moves by at
    most ``step``.  Returns the first bin's number and, of the bins taken, their index
    from it and the profile there (mm).  Heights and depths in their own float type.

    Three rows of pixels at 1.0, 1.3 and 1.5 m, 20, 40 and 90 mm up: the profile
    follows the first two bins and not the jump to the third.

    >>> height = np.repeat([[20.0], [40.0], [90.0]], 40, axis=1); depth = np.repeat([[1000.0], [1300.0], [1500.0]], 40, axis=1)
    >>> lo, found, level = profile_walk(height, depth, reach=120.0, max_depth=6000.0, bin_mm=200.0, offset=121, units=64,
    ...                                 band=100.0, step=26.0, min_pixels=10)
    >>> int(lo), found.tolist(), level.tolist()
    (5, [0, 1, 2], [20.0, 40.0, 40.0])
    """
    if height.shape != depth.shape or height.ndim != 2 or min_pixels < 1 or offset <= reach:
        raise ValueError("profile_walk: a height and a depth map of one shape, min_pixels >= 1 and offset above reach")
    height, depth = np.ascontiguousarray(height), np.ascontiguousarray(depth)
    lo, found, profile = _run(_profile_walk_loop, _profile_walk_numpy, height, depth, float(reach), float(max_depth), float(bin_mm),
                              int(offset), int(units), float(band), float(step), int(min_pixels))
    return int(lo), found, profile


# --- the histogram of every row (the v-disparity map) -------------------------------------------


def _row_histograms_loop(values, n_bins, column_step):
    h, w = values.shape
    counts = np.zeros((h, n_bins), np.float32)
    for i in range(h):
        row, c = values[i], counts[i]
        previous, run = -1, 0  # (neighbours mostly share a disparity: a run is counted at once, not bin by bin)
        for j in range(0, w, column_step):
            v = row[j]
            if v == previous:
                run += 1
                continue
            if 0 <= previous < n_bins:
                c[previous] += run
            previous, run = v, 1
        if 0 <= previous < n_bins:
            c[previous] += run
    return counts


def _row_histograms_numpy(values, n_bins, column_step):
    d = values[:, ::column_step]
    if d.size and d.max() >= n_bins:
        d = np.where(d < n_bins, d, -1)
    # one bin more per row for what is not counted (negative: -1 + 1 = 0), then dropped
    rows = np.arange(d.shape[0], dtype=np.intp)[:, None] * (n_bins + 1)
    flat = d + (rows + 1)  # (np.intp: bincount takes it without a conversion)
    np.maximum(flat, rows, out=flat)
    counts = np.bincount(flat.ravel(), minlength=d.shape[0] * (n_bins + 1))
    return counts.reshape(d.shape[0], n_bins + 1)[:, 1:].astype(np.float32)


def row_histograms(values: np.ndarray, n_bins: int, column_step: int = 1) -> np.ndarray:
    """``counts[v, k]``: how many of row ``v``'s every ``column_step``-th int32
    values equal ``k`` (values outside ``[0, n_bins)`` are not counted); float32.

    >>> row_histograms(np.array([[1, 1, 2], [0, -1, 5]], np.int32), 3).tolist()
    [[0.0, 2.0, 1.0], [1.0, 0.0, 0.0]]
    """
    values = np.ascontiguousarray(values, dtype=np.int32)
    return _run(_row_histograms_loop, _row_histograms_numpy, values, int(n_bins), int(column_step))


# --- the robust least-squares plane through (u, v, d) points -------------------------------------

MAD_TO_SIGMA = 1.4826
"""Median absolute deviation to standard deviation for Gaussian residuals."""
INLIER_SIGMAS = 3.0
"""Residuals within this many robust standard deviations are inliers of the next fit."""


def _robust_plane_fit_loop(u, v, d, iterations, min_inlier, mad_to_sigma, inlier_sigmas):
    n = d.size
    keep = np.ones(n, np.bool_)
    res = np.empty(n, np.float64)
    kept = np.empty(n, np.float64)
    coef = np.zeros(3)
    sigma = np.nan
    for _ in range(max(iterations, 1)):
        suu = suv = su = svv = sv = sud = svd = sd = 0.0  # the weighted normal equations' sums
        count = 0
        for i in range(n):
            if keep[i]:
                a, b, z = u[i], v[i], d[i]
                suu += a * a
                suv += a * b
                su += a
                svv += b * b
                sv += b
                sud += a * z
                svd += b * z
                sd += z
                count += 1
        if count < 3:
            break
        m = np.array([[suu, suv, su], [suv, svv, sv], [su, sv, float(count)]])
        if np.linalg.det(m) == 0.0:
            return coef, sigma, -1
        coef = np.linalg.solve(m, np.array([sud, svd, sd]))
        k = 0
        for i in range(n):
            res[i] = abs(d[i] - (u[i] * coef[0] + v[i] * coef[1] + coef[2]))
            if keep[i]:
                kept[k] = res[i]
                k += 1
        sigma = mad_to_sigma * np.median(kept[:k])
        limit = max(inlier_sigmas * sigma, min_inlier)
        for i in range(n):
            keep[i] = res[i] < limit
    return coef, sigma, keep.sum()


def _robust_plane_fit_numpy(u, v, d, iterations, min_inlier, mad_to_sigma, inlier_sigmas):
    A = np.stack([u, v, np.ones(u.size)], axis=1)
    keep = np.ones(d.size, bool)
    coef = np.zeros(3)
    sigma = float("nan")
    for _ in range(max(iterations, 1)):
        if keep.sum() < 3:
            break
        Aw = A.T * keep  # weighted normal equations: a 3x3 solve, no copies of the points
        try:
            coef = np.linalg.solve(Aw @ A, Aw @ d)
        except np.linalg.LinAlgError:
            return coef, sigma, -1
        res = np.abs(d - A @ coef)
        sigma = mad_to_sigma * median(res[keep])
        keep = res < max(inlier_sigmas * sigma, min_inlier)
    return coef, sigma, int(keep.sum())


def median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array without its overhead (one partition; the
    profile and the robust fits take many medians of small arrays).

    >>> median(np.array([3.0, 1.0, 2.0])), median(np.array([4.0, 1.0, 3.0, 2.0]))
    (2.0, 2.5)
    """
    n = values.size
    if n == 0:
        return float("nan")
    k = n // 2
    if n % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, (k - 1, k))
    return 0.5 * (float(part[k - 1]) + float(part[k]))


def round_half_away(x: np.ndarray | float) -> np.ndarray:
    """MATLAB ``round``: halves go away from zero (numpy rounds them to even):
    ``copysign(floor(|x| + 0.5), x)``, in one new array (NaN stays NaN)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.abs(x, out=np.empty_like(x))
    out += 0.5
    np.floor(out, out=out)
    return np.copysign(out, x, out=out)


def robust_plane_fit(
    u: np.ndarray, v: np.ndarray, d: np.ndarray, *, iterations: int = 4, min_inlier: float = 0.3
) -> tuple[np.ndarray, float, int] | None:
    """Iteratively reweighted least squares of ``d = a u + b v + c`` (float64):
    the first fit through every point, each next one through the points within
    ``max(INLIER_SIGMAS * sigma, min_inlier)`` of the last plane, ``sigma`` the
    MAD spread of the last inliers' residuals.  Returns ``(a, b, c)``, ``sigma``
    and the number of inliers of the last plane; None for a singular system.
    The compiled and the numpy fits sum in different orders: the same plane to
    about 1e-12 of its coefficients.

    >>> v, u = np.mgrid[0:20, 0:30].reshape(2, -1).astype(np.float64)
    >>> coef, sigma, n = robust_plane_fit(u, v, 0.5 * u - 0.25 * v + 3.0)
    >>> np.round(coef, 6).tolist(), n
    ([0.5, -0.25, 3.0], 600)
    """
    u, v, d = (np.ascontiguousarray(x, dtype=np.float64) for x in (u, v, d))
    if not (np.isfinite(u).all() and np.isfinite(v).all() and np.isfinite(d).all()):
        raise ValueError("robust_plane_fit: the points must be finite")
    coef, sigma, inliers = _run(_robust_plane_fit_loop, _robust_plane_fit_numpy, u, v, d, int(iterations),
                                float(min_inlier), MAD_TO_SIGMA, INLIER_SIGMAS)
    return None if inliers < 0 else (np.asarray(coef, np.float64), float(sigma), int(inliers))


# --- the Hough transform's votes -----------------------------------------------------------------


def _hough_votes_loop(x, y, cos_t, sin_t, rho0, n_rho):
    n_theta = cos_t.size
    votes = np.zeros((n_theta, n_rho), np.int32)  # (by angle: what houghpeaks reads in MATLAB's column order)
    for i in range(x.size):
        for t in range(n_theta):
            r = x[i] * cos_t[t] + y[i] * sin_t[t] - rho0
            votes[t, int(np.copysign(np.floor(abs(r) + 0.5), r))] += 1  # (MATLAB's round: halves away from 0)
    return votes.T


def _hough_votes_numpy(x, y, cos_t, sin_t, rho0, n_rho):
    r = x[:, None] * cos_t[None, :] + y[:, None] * sin_t[None, :]
    r -= rho0
    flat = round_half_away(r).astype(np.int64) + n_rho * np.arange(cos_t.size)[None, :]
    return np.bincount(flat.ravel(), minlength=n_rho * cos_t.size).astype(np.int32).reshape(cos_t.size, n_rho).T


def hough_votes(x: np.ndarray, y: np.ndarray, theta_rad: np.ndarray, rho0: float, n_rho: int) -> np.ndarray:
    """The Hough accumulator ``H[rho index, theta index]`` of the points ``(x, y)``:
    each point votes, at every angle, for the cell ``round(x cos t + y sin t - rho0)``
    (MATLAB's round, float64); every cell must lie in ``[0, n_rho)``.  int32,
    column-major (Fortran order), as MATLAB keeps it and ``houghpeaks`` reads it.

    >>> hough_votes(np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.array([0.0, np.pi / 2]), -2.0, 5).T.tolist()
    [[0, 0, 1, 1, 0], [0, 0, 0, 2, 0]]
    """
    x, y = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, y))
    theta_rad = np.asarray(theta_rad, np.float64)
    return _run(_hough_votes_loop, _hough_votes_numpy, x, y, np.cos(theta_rad), np.sin(theta_rad), float(rho0), int(n_rho))


# --- evidence in [0, 1] inside a region ----------------------------------------------------------


def _clipped_inside_loop(values, region, scale, missing):
    h, w = values.shape
    out = np.empty((h, w), np.float32)
    zero, one = np.float32(0.0), np.float32(1.0)
    for i in range(h):
        for j in range(w):
            if not region[i, j]:
                out[i, j] = zero
                continue
            x = values[i, j] * scale
            if np.isnan(x):
                out[i, j] = missing
            else:
                out[i, j] = min(max(x, zero), one)
    return out


def _clipped_inside_numpy(values, region, scale, missing):
    out = np.where(region, values, np.float32(0))
    with np.errstate(invalid="ignore"):
        out *= scale
        np.clip(out, 0.0, 1.0, out=out)
    if not np.isnan(missing):
        out[np.isnan(out)] = missing  # (NaN outside the region is 0 already)
    return out


def clipped_inside(values: np.ndarray, region: np.ndarray, scale: float, missing: float = float("nan")) -> np.ndarray:
    """``clip(values * scale, 0, 1)`` inside ``region`` (``missing`` where the value
    is NaN), 0 outside; float32.

    >>> clipped_inside(np.array([[25.0, 80.0, np.nan, 10.0]], np.float32), np.array([[1, 1, 1, 0]], bool), 0.02, 0.5).tolist()
    [[0.5, 1.0, 0.5, 0.0]]
    """
    values = np.ascontiguousarray(values, dtype=np.float32)
    region = np.ascontiguousarray(region, dtype=bool)
    return _run(_clipped_inside_loop, _clipped_inside_numpy, values, region, np.float32(scale), np.float32(missing))



# --- the masks of default mode's drivable area and its closure -----------------------------------


def _ground_within_loop(height, ground, anomaly_height, min_ground):
    h, w = height.shape
    out = np.empty((h, w), np.bool_)
    for i in range(h):
        for j in range(w):
            out[i, j] = abs(height[i, j]) < anomaly_height and ground[i, j] > min_ground
    return out


def _ground_within_numpy(height, ground, anomaly_height, min_ground):
    with np.errstate(invalid="ignore"):
        return (np.abs(height) < anomaly_height) & (ground > min_ground)


def ground_within(height: np.ndarray, ground: np.ndarray, anomaly_height: float, min_ground: float) -> np.ndarray:
    """``|height| < anomaly_height`` where the ground's disparity exceeds ``min_ground``
    (NaN heights are not within).

    >>> ground_within(np.array([[10.0, 80.0, np.nan, 10.0]], np.float32), np.array([[20.0, 20.0, 20.0, 5.0]], np.float32), 50.0, 8.0).tolist()
    [[True, False, False, False]]
    """
    height, ground = (np.ascontiguousarray(a, dtype=np.float32) for a in (height, ground))
    return _run(_ground_within_loop, _ground_within_numpy, height, ground, np.float32(anomaly_height), np.float32(min_ground))


def _closure_and_reach_loop(drivable, disparity, ground, height, min_ground, anomaly_height):
    h, w = drivable.shape
    closure = np.empty((h, w), np.bool_)
    reach = np.empty((h, w), np.bool_)
    low = -anomaly_height
    for i in range(h):
        for j in range(w):
            g = ground[i, j]
            in_range = g > min_ground
            near = disparity[i, j] >= min_ground
            # (bitwise, not short-circuit: no branch per pixel, so the loop vectorises)
            closure[i, j] = ((g > 0) & (in_range == False) & (near == False)) | ((height[i, j] < low) & (drivable[i, j] == False))  # noqa: E712
            reach[i, j] = in_range | near
    return closure, reach


def _closure_and_reach_numpy(drivable, disparity, ground, height, min_ground, anomaly_height):
    in_range = ground > min_ground
    with np.errstate(invalid="ignore"):
        near = disparity >= min_ground
        below = height < -anomaly_height
    return ((ground > 0) & ~in_range & ~near) | (below & ~drivable), in_range | near


def closure_and_reach(drivable: np.ndarray, disparity: np.ndarray, ground: np.ndarray, height: np.ndarray,
                      min_ground: float, anomaly_height: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~drivable.sslg.depth_anomaly.plane_anomaly_region`'s two masks: what
    closes the drivable area (ground beyond ``min_ground`` seen by no nearer
    depth, or a point more than ``anomaly_height`` below the ground off the
    drivable area), and what is in range (by the ground or by its own depth).

    >>> one = lambda *v: np.array([v], np.float32)
    >>> closure_and_reach(np.array([[0, 0, 0]], bool), one(np.nan, 20, 20), one(5, 20, 20), one(np.nan, 0, -80), 8.0, 50.0)
    (array([[ True, False,  True]]), array([[False,  True,  True]]))
    """
    drivable = np.ascontiguousarray(drivable, dtype=bool)
    disparity, ground, height = (np.ascontiguousarray(a, dtype=np.float32) for a in (disparity, ground, height))
    return _run(_closure_and_reach_loop, _closure_and_reach_numpy, drivable, disparity, ground, height,
                np.float32(min_ground), np.float32(anomaly_height))



# --- the right-most run of every row ---------------------------------------------------------------


def _without_last_runs_loop(mask):
    out = mask.copy()
    h, w = mask.shape
    for i in range(h):
        j = w - 1
        while j >= 0 and not mask[i, j]:
            j -= 1
        while j >= 0 and mask[i, j]:  # (the run, from its right end to the first gap)
            out[i, j] = False
            j -= 1
    return out


def _without_last_runs_numpy(mask):
    out = mask.copy()
    n = mask.shape[1]
    has = mask.any(axis=1)
    last = n - 1 - np.argmax(mask[:, ::-1], axis=1)  # right-most True
    cols = np.arange(n)[None, :]
    gap = (~mask) & (cols < last[:, None])  # (the run ends where, scanning left from ``last``, the first gap is)
    start = np.where(gap.any(axis=1), n - 1 - np.argmax(gap[:, ::-1], axis=1) + 1, 0)
    out[(cols >= start[:, None]) & (cols <= last[:, None]) & has[:, None]] = False
    return out


def without_last_runs(mask: np.ndarray) -> np.ndarray:
    """A copy of a 2-D boolean mask with every row's right-most run of True cleared.

    >>> without_last_runs(np.array([[1, 1, 0, 1, 1], [0, 0, 0, 0, 0], [1, 1, 1, 0, 0]], bool)).astype(int).tolist()
    [[1, 1, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]
    """
    mask = np.ascontiguousarray(mask)
    if mask.dtype != bool or mask.ndim != 2:
        raise ValueError(f"without_last_runs takes a 2-D boolean mask, got {mask.dtype} {mask.shape}")
    return _run(_without_last_runs_loop, _without_last_runs_numpy, mask)


# --- the ring around every component --------------------------------------------------------------


def _ring_counts_loop(dilated, components, n, first, second):
    h, w = components.shape
    a, b = np.zeros(n), np.zeros(n)
    for i in range(h):
        for j in range(w):
            owner = np.int64(dilated[i, j])
            if owner != 0 and components[i, j] == 0:  # (a pixel next to a component, not in one)
                a[owner] += first[i, j]
                b[owner] += second[i, j]
    return a, b


def _ring_counts_numpy(dilated, components, n, first, second):
    ring = dilated.copy()
    ring[components > 0] = 0
    at = np.flatnonzero(ring != 0)
    owner = ring.ravel()[at].astype(np.intp)
    return tuple(np.bincount(owner, weights=m.ravel()[at], minlength=n) for m in (first, second))


def ring_counts(dilated: np.ndarray, components: np.ndarray, n: int, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For the labels 1..n-1 of ``components`` (int32), how many pixels of the masks
    ``first`` and ``second`` each owns on its outer ring: the pixels outside every
    component whose ``dilated`` label (the largest in their 3x3 neighbourhood) is it.
    float64 counts, index 0 unused.

    >>> comp = np.array([[0, 1, 0, 0]], np.int32); dilated = np.array([[1, 1, 1, 0]], np.int32)
    >>> [c.tolist() for c in ring_counts(dilated, comp, 2, np.array([[1, 0, 0, 1]], bool), np.ones((1, 4), bool))]
    [[0.0, 1.0], [0.0, 2.0]]
    """
    masks = [np.ascontiguousarray(m, dtype=bool) for m in (first, second)]
    arrays = [np.ascontiguousarray(dilated), np.ascontiguousarray(components, dtype=np.int32)]
    if any(x.shape != components.shape for x in arrays + masks) or components.ndim != 2 or dilated.dtype not in (np.uint16, np.int32, np.float32):
        raise ValueError("ring_counts: a dilated label map (uint16, int32 or float32), the labels and two masks of one 2-D shape")
    return _run(_ring_counts_loop, _ring_counts_numpy, *arrays, int(n), *masks)


# --- a mask from a table of labels ----------------------------------------------------------------


def _label_lookup_loop(table, labels):
    h, w = labels.shape
    out = np.empty((h, w), np.bool_)
    size = table.size
    bad = 0
    for i in range(h):
        for j in range(w):
            k = labels[i, j]
            if 0 <= k < size:
                out[i, j] = table[k]
            else:
                bad += 1
    return out, bad


def _label_lookup_numpy(table, labels):
    if labels.size and (labels.min() < 0 or labels.max() >= table.size):
        return np.zeros(labels.shape, bool), 1
    return np.take(table, labels), 0


def label_lookup(table: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``table[labels]``: the mask of the labelled components a boolean ``table``
    (one entry per label) selects, from an int32 label image.

    >>> label_lookup(np.array([False, True, False]), np.array([[0, 1, 2, 1]], np.int32)).tolist()
    [[False, True, False, True]]
    """
    table = np.ascontiguousarray(table, dtype=bool)
    labels = np.ascontiguousarray(labels, dtype=np.int32)
    out, bad = _run(_label_lookup_loop, _label_lookup_numpy, table, labels)
    if bad:
        raise ValueError(f"label_lookup: labels outside the table of {table.size}")
    return out


# --- the MATLAB demo's disparity, rounded --------------------------------------------------------


def _rounded_disparity_loop(d):
    h, w = d.shape
    disparity = np.empty((h, w), np.float32)
    rounded = np.empty((h, w), np.int32)
    for i in range(h):
        for j in range(w):
            x = d[i, j]
            if np.isinf(x):
                x = 0.0
            if np.isnan(x):
                rounded[i, j] = -1
            else:
                rounded[i, j] = np.int32(np.copysign(np.floor(abs(x) + 0.5), x))
            disparity[i, j] = np.float32(x) if x > 0 else np.float32(np.nan)
    return disparity, rounded


def _rounded_disparity_numpy(d):
    d = d.copy()
    d[np.isinf(d)] = 0.0
    rounded = round_half_away(d)
    rounded[np.isnan(d)] = -1
    disparity = d.astype(np.float32)
    with np.errstate(invalid="ignore"):
        disparity[~(d > 0)] = np.nan  # (NaN is not > 0 either)
    return disparity, rounded.astype(np.int32)


def rounded_disparity(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The MATLAB demo's float64 disparity as the label generator keeps it: float32,
    NaN where it is not positive; and rounded (MATLAB's round, halves away from 0)
    to int32, -1 where NaN.  Infinite disparities count as 0 (the demo's quirk).

    >>> rounded_disparity(np.array([[2.5, -0.7, np.inf, np.nan]]))
    (array([[2.5, nan, nan, nan]], dtype=float32), array([[ 3, -1,  0, -1]], dtype=int32))
    """
    return _run(_rounded_disparity_loop, _rounded_disparity_numpy, np.ascontiguousarray(d, dtype=np.float64))


# --- per-label sums over 2x2 windows (MATLAB's bwarea) ---------------------------------------------


def _window_sums_loop(labels, n_labels, weights):
    h, w = labels.shape
    padded = np.zeros((h + 2, w + 2), np.int32)  # (the windows of the image padded by one zero pixel all round)
    padded[1:-1, 1:-1] = labels
    out = np.zeros(n_labels + 1)
    for i in range(h + 1):
        top, bottom = padded[i], padded[i + 1]
        for j in range(w + 1):
            tl, tr, bl, br = top[j], top[j + 1], bottom[j], bottom[j + 1]
            if (tl | tr | bl | br) == 0:  # (most windows: no label, no weight)
                continue
            pattern = (tl > 0) + 2 * (tr > 0) + 4 * (bl > 0) + 8 * (br > 0)
            out[max(max(tl, tr), max(bl, br))] += weights[pattern]
    return out


def _window_sums_numpy(labels, n_labels, weights):
    p = np.pad(labels, 1)
    tl, tr, bl, br = p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]
    pattern = (tl > 0).astype(np.int64) + 2 * (tr > 0) + 4 * (bl > 0) + 8 * (br > 0)
    owner = np.maximum(np.maximum(tl, tr), np.maximum(bl, br))
    nz = pattern > 0
    return np.bincount(owner[nz].ravel(), weights=weights[pattern[nz]].ravel(), minlength=n_labels + 1)


def window_sums(labels: np.ndarray, n_labels: int, weights: np.ndarray) -> np.ndarray:
    """For every label 0..n_labels, the sum of ``weights[pattern]`` over the 2x2
    windows of the zero-padded label image that it owns (the largest label of the
    window), ``pattern`` the window's occupied corners (bits: top-left 1, top-right
    2, bottom-left 4, bottom-right 8); windows without any label count for none.
    Summed in the windows' row-major order (as ``np.bincount`` does).

    >>> window_sums(np.array([[1]], np.int32), 1, np.arange(16.0)).tolist()
    [0.0, 15.0]
    """
    labels = np.ascontiguousarray(labels, dtype=np.int32)
    weights = np.ascontiguousarray(weights, dtype=np.float64)
    if weights.shape != (16,) or (labels.size and (labels.min() < 0 or labels.max() > n_labels)):
        raise ValueError("window_sums: 16 weights and labels 0..n_labels")
    return _run(_window_sums_loop, _window_sums_numpy, labels, int(n_labels), weights)


# --- every row min-max normalised (MATLAB's mapminmax) --------------------------------------------


def _row_minmax_loop(x, inside):
    h, w = x.shape
    masked = inside.size > 0
    out = np.zeros((h, w), np.float64)
    row = np.empty(w, np.float32)
    for i in range(h):
        for j in range(w):
            row[j] = x[i, j] if not masked or inside[i, j] else np.float32(0.0)
        lo, hi = row[0], row[0]
        for j in range(1, w):
            lo = min(lo, row[j])
            hi = max(hi, row[j])
        span = hi - lo
        if span > 0:
            for j in range(w):
                out[i, j] = (row[j] - lo) / span  # (divided in float32, as numpy's loop for two float32 does)
    return out


def _row_minmax_numpy(x, inside):
    if inside.size:
        x = np.where(inside, x, np.float32(0))
    lo = x.min(axis=1, keepdims=True)
    span = x.max(axis=1, keepdims=True) - lo
    out = np.zeros(x.shape, np.float64)
    np.divide(x - lo, span, out=out, where=span > 0)
    return out


def row_minmax(x: np.ndarray, inside: np.ndarray | None = None) -> np.ndarray:
    """Every row of a float32 map min-max normalised to [0, 1] on its own (float64);
    a row whose values are all equal is 0.  With a mask ``inside``, the map is 0
    outside it first (in the same pass).  For maps without NaN (the compiled
    loop and numpy would treat one differently; the caller checks).

    >>> row_minmax(np.array([[1, 3, 2], [5, 5, 5]], np.float32)).tolist()
    [[0.0, 1.0, 0.5], [0.0, 0.0, 0.0]]
    >>> row_minmax(np.array([[1, 3, 2]], np.float32), np.array([[True, True, False]])).tolist()
    [[0.3333333432674408, 1.0, 0.0]]
    """
    x = np.ascontiguousarray(x, dtype=np.float32)
    if x.ndim != 2 or x.shape[1] == 0:
        raise ValueError("row_minmax takes a float32 map with columns")
    if inside is None:
        inside = np.zeros((0, 0), bool)
    elif inside.shape != x.shape or inside.dtype != bool:
        raise ValueError(f"row_minmax: a boolean mask of the map's shape {x.shape}, got {inside.dtype} {inside.shape}")
    return _run(_row_minmax_loop, _row_minmax_numpy, x, np.ascontiguousarray(inside))


# --- the squared colour distance of Algorithm 1 ----------------------------------------------------


def _squared_distance_loop(a, b):
    h, w, c = a.shape
    out = np.empty((h, w), np.float32)
    if c == 3:  # (Lab: the channels written out, so that the pixels vectorise)
        for i in range(h):
            for j in range(w):
                d0, d1, d2 = a[i, j, 0] - b[i, j, 0], a[i, j, 1] - b[i, j, 1], a[i, j, 2] - b[i, j, 2]
                out[i, j] = (d0 * d0 + d1 * d1) + d2 * d2
        return out
    for i in range(h):
        for j in range(w):
            d = a[i, j, 0] - b[i, j, 0]
            s = d * d
            for k in range(1, c):
                d = a[i, j, k] - b[i, j, k]
                s += d * d
            out[i, j] = s
    return out


def _squared_distance_numpy(a, b):
    diff = cv2.subtract(a, b)
    return cv2.transform(cv2.multiply(diff, diff), np.ones((1, a.shape[2]), np.float32))


def squared_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``||a - b||^2`` over the channels of two float32 (H, W, C) images, in float32,
    the channels summed in order (as OpenCV's ``transform`` does here).

    >>> squared_distance(np.array([[[1, 2, 2]]], np.float32), np.zeros((1, 1, 3), np.float32)).tolist()
    [[9.0]]
    """
    a, b = (np.ascontiguousarray(x, dtype=np.float32) for x in (a, b))
    if a.shape != b.shape or a.ndim != 3:
        raise ValueError(f"squared_distance: two (H, W, C) images of one shape, got {a.shape} and {b.shape}")
    return _run(_squared_distance_loop, _squared_distance_numpy, a, b)


# --- CIE Lab's cube root -------------------------------------------------------------------------


_CBRT_MAGIC = 709921077
"""A float32's bits divided by 3 plus this are the bits of a float32 within 3.2 % of its cube root."""


def _lab_f_loop(t, eps, slope, offset):
    flat = t.ravel()
    out = np.empty(flat.size, np.float32)
    bits = flat.view(np.uint32)
    guess = out.view(np.uint32)
    for i in range(flat.size):  # (the first guess, as bits: a loop of its own, that vectorises)
        guess[i] = bits[i] // np.uint32(3) + np.uint32(_CBRT_MAGIC)
    for i in range(flat.size):
        v = flat[i]
        x = np.float64(v)
        y = np.float64(out[i])
        y3 = y * y * y
        y = y * (y3 + 2.0 * x) / (2.0 * y3 + x)
        y3 = y * y * y
        y = y * (y3 + 2.0 * x) / (2.0 * y3 + x)
        y = y - (y * y * y - x) / (3.0 * (y * y))
        out[i] = np.float32(y) if v > eps else v * slope + offset
    return out.reshape(t.shape)


def _lab_f_numpy(t, eps, slope, offset):
    guess = (t.view(np.uint32) // np.uint32(3) + np.uint32(_CBRT_MAGIC)).view(np.float32)
    x, y = t.astype(np.float64), guess.astype(np.float64)
    twice_x, cube, step = x * 2.0, np.empty_like(x), np.empty_like(x)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # (inf and NaN input: NaN, as the loop)
        for _ in range(2):  # (in place, the loop's operations in its order)
            np.multiply(y, y, out=cube)
            cube *= y
            np.add(cube, twice_x, out=step)
            y *= step
            np.multiply(cube, 2.0, out=step)
            step += x
            y /= step
        np.multiply(y, y, out=step)
        np.multiply(step, y, out=cube)
        cube -= x
        step *= 3.0
        cube /= step
        y -= cube
    return np.where(t > eps, y.astype(np.float32), t * slope + offset)


def lab_f(t: np.ndarray, eps: float, slope: float, offset: float) -> np.ndarray:
    """CIE Lab's ``f(t)``: the cube root of ``t`` above ``eps``, ``t * slope + offset``
    (in float32) at or below it, of a float32 array of any shape.

    The cube root is taken in float64 (two Halley steps and a Newton step from a
    guess by the float32's bits) and rounded to float32: the same numbers on every
    machine.  numpy's float32 ``cbrt`` is the C library's, one value at a time unless
    the CPU has AVX-512 (12 ms for a 640x480 colour image on an AVX2 machine), and one
    unit in the last place off on a tenth of the values there.  Infinite or NaN
    input gives NaN; negative input takes the toe (``eps`` > 0).

    >>> lab_f(np.array([8.0, 0.001, 1.0], np.float32), 0.008856, 7.787, 0.137931).tolist()
    [2.0, 0.14571800827980042, 1.0]
    """
    t = np.ascontiguousarray(t, dtype=np.float32)
    return _run(_lab_f_loop, _lab_f_numpy, t, np.float32(eps), np.float32(slope), np.float32(offset))


# --- a 16-bit image through a float64 table -------------------------------------------------------


def _lookup_u16_loop(table, image):
    h, w = image.shape
    out = np.empty((h, w), np.float64)
    finite = False
    for i in range(h):
        for j in range(w):
            x = table[image[i, j]]
            out[i, j] = x
            finite = finite or np.isfinite(x)
    return out, finite


def _lookup_u16_numpy(table, image):
    out = np.take(table, image)
    return out, bool(np.isfinite(out).any())


def lookup_u16(table: np.ndarray, image: np.ndarray) -> tuple[np.ndarray, bool]:
    """``table[image]`` for a uint16 image (of any layout: a crop) and a float64
    table of all 65536 values, and whether any result is finite.

    >>> table = np.full(65536, np.inf); table[7] = 0.5
    >>> lookup_u16(table, np.array([[7, 0]], np.uint16))
    (array([[0.5, inf]]), True)
    """
    if image.dtype != np.uint16 or table.shape != (65536,) or table.dtype != np.float64:
        raise ValueError("lookup_u16 takes a uint16 image and a float64 table of all 65536 values")
    return _run(_lookup_u16_loop, _lookup_u16_numpy, table, image)


# --- Canny's non-maximum suppression and thresholds (MATLAB's edge) --------------------------------


def _canny_maxima_loop(dx, dy, mag, low, high):
    m, n = mag.shape
    weak = np.zeros((m, n), np.bool_)
    strong = np.zeros((m, n), np.bool_)
    for r in range(1, m - 1):
        for c in range(1, n - 1):
            ix, iy, mg = dx[r, c], dy[r, c], mag[r, c]
            d_iy_ix = abs(iy / ix)
            d_ix_iy = abs(ix / iy)
            for case in range(4):  # (MATLAB's four gradient directions, each with its two neighbours' interpolation)
                if case == 0:
                    sel = (iy <= 0 and ix > -iy) or (iy >= 0 and ix < -iy)
                    d, a1, b1, a2, b2 = d_iy_ix, mag[r, c + 1], mag[r - 1, c + 1], mag[r, c - 1], mag[r + 1, c - 1]
                elif case == 1:
                    sel = (ix > 0 and -iy >= ix) or (ix < 0 and -iy <= ix)
                    d, a1, b1, a2, b2 = d_ix_iy, mag[r - 1, c], mag[r - 1, c + 1], mag[r + 1, c], mag[r + 1, c - 1]
                elif case == 2:
                    sel = (ix <= 0 and ix > iy) or (ix >= 0 and ix < iy)
                    d, a1, b1, a2, b2 = d_ix_iy, mag[r - 1, c], mag[r - 1, c - 1], mag[r + 1, c], mag[r + 1, c + 1]
                else:
                    sel = (iy < 0 and ix <= iy) or (iy > 0 and ix >= iy)
                    d, a1, b1, a2, b2 = d_iy_ix, mag[r, c - 1], mag[r - 1, c - 1], mag[r, c + 1], mag[r + 1, c + 1]
                if not sel:
                    continue
                g1 = a1 * (1 - d) + b1 * d
                g2 = a2 * (1 - d) + b2 * d
                if mg >= g1 and mg >= g2 and mg > low:
                    weak[r, c] = True
                    if mg > high:
                        strong[r, c] = True
    return weak, strong


def _canny_maxima_numpy(dx, dy, mag, low, high):
    m, n = mag.shape
    weak = np.zeros((m, n), bool)
    strong = np.zeros((m, n), bool)
    inner = (slice(1, m - 1), slice(1, n - 1))
    ix, iy, mg = dx[inner], dy[inner], mag[inner]

    def at(dr: int, dc: int) -> np.ndarray:
        return mag[1 + dr : m - 1 + dr, 1 + dc : n - 1 + dc]

    with np.errstate(divide="ignore", invalid="ignore"):
        cases = [
            ((iy <= 0) & (ix > -iy)) | ((iy >= 0) & (ix < -iy)),
            ((ix > 0) & (-iy >= ix)) | ((ix < 0) & (-iy <= ix)),
            ((ix <= 0) & (ix > iy)) | ((ix >= 0) & (ix < iy)),
            ((iy < 0) & (ix <= iy)) | ((iy > 0) & (ix >= iy)),
        ]
        d_iy_ix = np.abs(iy / ix)
        d_ix_iy = np.abs(ix / iy)
        pairs = [
            (d_iy_ix, (0, 1), (-1, 1), (0, -1), (1, -1)),
            (d_ix_iy, (-1, 0), (-1, 1), (1, 0), (1, -1)),
            (d_ix_iy, (-1, 0), (-1, -1), (1, 0), (1, 1)),
            (d_iy_ix, (0, -1), (-1, -1), (0, 1), (1, 1)),
        ]
        for sel, (d, a1, b1, a2, b2) in zip(cases, pairs):
            g1 = at(*a1) * (1 - d) + at(*b1) * d
            g2 = at(*a2) * (1 - d) + at(*b2) * d
            w = sel & (mg >= g1) & (mg >= g2) & (mg > low)
            weak[inner] |= w
            strong[inner] |= w & (mg > high)
    return weak, strong


def canny_maxima(dx: np.ndarray, dy: np.ndarray, mag: np.ndarray, low: float, high: float) -> tuple[np.ndarray, np.ndarray]:
    """MATLAB ``edge(..., 'canny')``'s non-maximum suppression: the pixels (not on
    the border) whose gradient magnitude ``mag`` is at least that interpolated at
    both neighbours along the gradient ``(dx, dy)``, and above ``low`` (weak) and
    ``high`` (strong); float64.

    >>> mag = np.zeros((5, 5)); mag[:, 2] = 1.0
    >>> weak, strong = canny_maxima(np.full((5, 5), 1.0), np.zeros((5, 5)), mag, 0.1, 0.5)
    >>> weak[:, 2].tolist(), int(strong.sum())
    ([False, True, True, True, False], 3)
    """
    dx, dy, mag = (np.ascontiguousarray(a, dtype=np.float64) for a in (dx, dy, mag))
    return _run(_canny_maxima_loop, _canny_maxima_numpy, dx, dy, mag, float(low), float(high))


def _level_counts_loop(x, top):
    counts = np.zeros(top + 1, np.int64)
    flat = x.reshape(-1)
    for i in range(flat.size):
        counts[int(min(max(np.floor(flat[i] * top + 0.5), 0.0), float(top)))] += 1
    return counts


def _level_counts_numpy(x, top):
    return np.histogram(np.clip(np.floor(x * top + 0.5), 0, top), bins=top + 1, range=(-0.5, top + 0.5))[0]


def level_counts(x: np.ndarray, top: int) -> np.ndarray:
    """How many values of a float64 map in [0, 1] (no NaN) round to each level
    0..``top`` of ``clip(floor(x * top + 0.5), 0, top)`` (MATLAB edge's histogram).

    >>> level_counts(np.array([0.0, 0.5, 1.0, 0.51]), 3).tolist()
    [1, 0, 2, 1]
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    if np.isnan(x).any():
        raise ValueError("level_counts: NaN has no level")
    return _run(_level_counts_loop, _level_counts_numpy, x, int(top))


# --- the pixels inside each row's band ------------------------------------------------------------


def _within_row_bands_loop(values, lo, hi):
    h, w = values.shape
    out = np.empty((h, w), np.bool_)
    for i in range(h):
        a, b = lo[i], hi[i]
        for j in range(w):
            v = values[i, j]
            out[i, j] = v > a and v < b
    return out


def _within_row_bands_numpy(values, lo, hi):
    with np.errstate(invalid="ignore"):
        return (values > lo[:, None]) & (values < hi[:, None])


def within_row_bands(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The pixels of each row ``i`` whose value lies strictly between ``lo[i]`` and
    ``hi[i]`` (float64 bounds; a NaN bound or value is never inside).

    >>> within_row_bands(np.array([[1, 2, 3], [1, 2, 3]], np.int32), np.array([1.5, np.nan]), np.array([3.5, 9.0])).tolist()
    [[False, True, True], [False, False, False]]
    """
    values = np.ascontiguousarray(values)
    lo, hi = (np.ascontiguousarray(b, dtype=np.float64) for b in (lo, hi))
    if values.ndim != 2 or lo.shape != (values.shape[0],) or hi.shape != lo.shape:
        raise ValueError("within_row_bands: a 2-D map and one lower and one upper bound per row")
    return _run(_within_row_bands_loop, _within_row_bands_numpy, values, lo, hi)


# --- anomalies carried down to the ground -------------------------------------------------------


def _contact_walk_loop(rows, cols, d, reach, disparity, ground, out):
    h = disparity.shape[0]
    for i in range(rows.size):
        r, c, di = rows[i], cols[i], d[i]
        k = 1
        while k <= reach[i] and r + k < h:
            g = np.float64(ground[r + k, c])
            px = np.float64(disparity[r + k, c])
            if not (g < di and (np.isnan(px) or px >= (di + g) / 2)):
                break
            out[r + k, c] = True
            k += 1
    return out


def _contact_walk_numpy(rows, cols, d, reach, disparity, ground, out):
    h = disparity.shape[0]
    alive = np.ones(rows.size, bool)
    for k in range(1, int(min(reach.max(initial=0.0), h)) + 1):
        alive &= (rows + k < h) & (k <= reach)
        if not alive.any():
            break
        r = np.minimum(rows + k, h - 1)
        g, px = ground[r, cols].astype(np.float64), disparity[r, cols].astype(np.float64)
        with np.errstate(invalid="ignore"):
            alive &= (g < d) & (np.isnan(px) | (px >= (d + g) / 2))
        out[r[alive], cols[alive]] = True
    return out


def contact_walk(rows: np.ndarray, cols: np.ndarray, d: np.ndarray, reach: np.ndarray, disparity: np.ndarray,
                 ground: np.ndarray, out: np.ndarray) -> np.ndarray:
    """From each start ``(rows[i], cols[i])`` (disparity ``d[i]``), down its column:
    ``out`` set True on each pixel while it lies above the contact row (the
    ground's disparity there below ``d[i]``) and shows a face at ``d[i]`` (its
    disparity nearer ``d[i]`` than the ground's, or NaN), at most ``reach[i]``
    rows; ``out`` is returned (:func:`~drivable.sslg.fusion.extend_to_ground_contact`).

    >>> g = np.arange(44.0, 52.0, dtype=np.float32)[:, None]; disp = np.full((8, 1), 50.0, np.float32)
    >>> contact_walk(np.array([3]), np.array([0]), np.array([50.0]), np.array([9.0]), disp, g, np.zeros((8, 1), bool))[:, 0].astype(int).tolist()
    [0, 0, 0, 0, 1, 1, 0, 0]
    """
    rows, cols = (np.ascontiguousarray(x, dtype=np.int64) for x in (rows, cols))
    d, reach = (np.ascontiguousarray(x, dtype=np.float64) for x in (d, reach))
    disparity, ground = (np.ascontiguousarray(x, dtype=np.float32) for x in (disparity, ground))
    if not (rows.shape == cols.shape == d.shape == reach.shape) or disparity.shape != ground.shape or out.shape != disparity.shape \
            or out.dtype != bool or disparity.ndim != 2:
        raise ValueError("contact_walk: one row, column, disparity and reach per start; two maps and a boolean mask of one 2-D shape")
    return _run(_contact_walk_loop, _contact_walk_numpy, rows, cols, d, reach, disparity, ground, out)


# --- connected components that part where depth jumps -------------------------------------------


def _alike_components_loop(raised, d, step):
    h, w = raised.shape
    parent = np.arange(h * w, dtype=np.int32)

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x
    def union(a, b):
        ra, rb = find(a), find(b)
        if ra < rb:
            parent[rb] = ra
        elif rb < ra:
            parent[ra] = rb
    for i in range(h):
        for j in range(w):
            p, v = i * w + j, d[i, j]
            if raised[i, j]:
                if j + 1 < w and raised[i, j + 1] and abs(v - d[i, j + 1]) <= step * max(v, d[i, j + 1]):
                    union(p, p + 1)
                if i + 1 < h and raised[i + 1, j] and abs(v - d[i + 1, j]) <= step * max(v, d[i + 1, j]):
                    union(p, p + w)
            if i + 1 == h or j + 1 == w:
                continue
            ra, rb, rc, re = raised[i, j], raised[i, j + 1], raised[i + 1, j], raised[i + 1, j + 1]
            a, b, c, e = v, d[i, j + 1], d[i + 1, j], d[i + 1, j + 1]
            # (the 2x2 block at (i, j) joins whole where a diagonal pair is alike and all its raised pixels are)
            if not ((ra and re and abs(a - e) <= step * max(a, e)) or (rb and rc and abs(b - c) <= step * max(b, c))):
                continue
            lo, hi, first = np.float32(0.0), np.float32(0.0), -1
            for q, x, on in ((p, a, ra), (p + 1, b, rb), (p + w, c, rc), (p + w + 1, e, re)):
                if on and x == x:  # (NaN left out, as fmin and fmax leave it)
                    if first < 0:
                        lo, hi, first = x, x, q
                    else:
                        lo, hi = min(lo, x), max(hi, x)
            if first >= 0 and hi - lo <= step * hi:
                for q, on in ((p, ra), (p + 1, rb), (p + w, rc), (p + w + 1, re)):
                    if on:
                        union(first, q)
    labels, names = np.zeros((h, w), np.int32), np.zeros(h * w, np.int32)
    stats = np.empty((np.count_nonzero(raised) + 1, 5), np.int32)  # (each row set when its component is named)
    n = 1
    for i in range(h):
        for j in range(w):
            if not raised[i, j]:
                continue
            r = find(i * w + j)
            if names[r] == 0:
                names[r] = n
                stats[n, 0], stats[n, 1], stats[n, 2], stats[n, 3], stats[n, 4] = j, i, j, i, 0
                n += 1
            k = names[r]
            labels[i, j] = k
            stats[k, 0], stats[k, 2], stats[k, 3] = min(stats[k, 0], j), max(stats[k, 2], j), i
            stats[k, 4] += 1
    stats[:n, 2:4] -= stats[:n, 0:2] - 1
    stats[0] = 0
    return n, labels, stats[:n].copy()


def _alike(a, b, step):
    with np.errstate(invalid="ignore"):
        return np.abs(a - b) <= step * np.fmax(a, b)


def _alike_components_numpy(raised, disparity, step):
    h, w = raised.shape
    d = np.where(raised, disparity, np.float32(np.nan))
    joined = np.zeros((2 * h - 1, 2 * w - 1), np.uint8)  # (the pixels at even rows and columns, what joins them between)
    joined[0::2, 0::2] = raised
    joined[0::2, 1::2] = _alike(d[:, :-1], d[:, 1:], step)
    joined[1::2, 0::2] = _alike(d[:-1], d[1:], step)
    corners = (d[:-1, :-1], d[:-1, 1:], d[1:, :-1], d[1:, 1:])
    lo = np.fmin(np.fmin(corners[0], corners[1]), np.fmin(corners[2], corners[3]))
    hi = np.fmax(np.fmax(corners[0], corners[1]), np.fmax(corners[2], corners[3]))
    joined[1::2, 1::2] = (_alike(corners[0], corners[3], step) | _alike(corners[1], corners[2], step)) & _alike(lo, hi, step)
    n, big = cv2.connectedComponentsWithAlgorithm(joined, 8, cv2.CV_32S, cv2.CCL_SPAGHETTI)
    comp = np.ascontiguousarray(big[0::2, 0::2])
    at = np.flatnonzero(comp)
    labels = comp.ravel()[at]
    order = np.argsort(labels, kind="stable")  # (stable: each component's pixels stay in row-major order)
    labels, at = labels[order], at[order]
    stats = np.zeros((n, 5), np.int32)
    if at.size == 0:
        return n, comp, stats
    starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
    rows, cols = np.divmod(at, w)
    name = np.zeros(n, np.int32)  # (renamed in the order of their first pixel, as the loop names them)
    name[labels[starts]] = np.argsort(np.argsort(at[starts])) + 1
    k = name[labels[starts]]
    x0 = np.minimum.reduceat(cols, starts)
    stats[k, 0], stats[k, 1] = x0, rows[starts]
    stats[k, 2] = np.maximum.reduceat(cols, starts) - x0 + 1
    stats[k, 3] = rows[np.r_[starts[1:], labels.size] - 1] - rows[starts] + 1
    stats[k, 4] = np.diff(np.r_[starts, labels.size])
    return n, name[comp], stats


def alike_components(raised: np.ndarray, disparity: np.ndarray, step: float) -> tuple[int, np.ndarray, np.ndarray]:
    """The 8-connected components of the mask ``raised`` in which neighbours join only
    where their disparities are alike (``|a - b| <= step max(a, b)``, float32), as
    ``cv2.connectedComponentsWithStats`` returns them (``n``, int32 labels numbered
    in the order of their first pixel, row-major, and x, y, width, height, area per
    label; label 0 the rest).  A 2x2 block's diagonal neighbours join where they are
    alike and all of the block's pixels of the mask are, and then the whole block
    does.  The twin: one OpenCV labelling of an image twice the size, the pixels at
    even rows and columns and between each two neighbours a pixel set where they
    join (the centre of a block touches all four), and the statistics by one sort.

    >>> m = np.ones((2, 4), bool); d = np.array([[10, 10, 20, 20], [10, 10, 20, 20]], np.float32)
    >>> n, lab, st = alike_components(m, d, 0.1); n, lab.tolist(), st[1:, 4].tolist()
    (3, [[1, 1, 2, 2], [1, 1, 2, 2]], [4, 4])
    """
    raised = np.ascontiguousarray(raised, dtype=bool)
    disparity = np.ascontiguousarray(disparity, dtype=np.float32)
    if raised.shape != disparity.shape or raised.ndim != 2:
        raise ValueError("alike_components: a mask and a disparity map of one 2-D shape")
    return _run(_alike_components_loop, _alike_components_numpy, raised, disparity, np.float32(step))


# --- the least value of rectangles splatted onto an image (depth registered to colour) --------------


def _rectangles_min_loop(out, base, wide, tall, values, width):
    for i in range(base.size):
        w, t = wide[i], tall[i]
        if w < 0 or t < 0:  # (a flipped rectangle: its top-left pixel only)
            w, t = 0, 0
        v = values[i]
        for dy in range(t + 1):
            row = base[i] + dy * width
            for dx in range(w + 1):
                if v < out[row + dx]:
                    out[row + dx] = v
    return out


def _rectangles_min_numpy(out, base, wide, tall, values, width):
    np.minimum.at(out, base, values)  # every rectangle's top-left pixel
    for dx in range(int(wide.max(initial=0)) + 1):  # the rest: a few pixels on a side
        across = wide >= dx
        for dy in range(int(tall.max(initial=0)) + 1):
            if dx or dy:
                hit = across & (tall >= dy)
                np.minimum.at(out, base[hit] + np.int32(dy * width + dx), values[hit])
    return out


def rectangles_min(out: np.ndarray, base: np.ndarray, wide: np.ndarray, tall: np.ndarray, values: np.ndarray, width: int) -> np.ndarray:
    """``out`` (a flat uint16 image ``width`` wide), each pixel lowered to the least
    of the ``values`` whose rectangle covers it: rectangle ``i`` starts at flat
    index ``base[i]`` and spans ``wide[i] + 1`` columns and ``tall[i] + 1`` rows (its
    top-left pixel only where either is negative); the caller keeps every
    rectangle inside the image.  In place; returns ``out``.

    >>> out = np.full(12, 9, np.uint16)
    >>> rectangles_min(out, np.array([1, 2], np.int32), np.array([1, 0], np.int32), np.array([1, 0], np.int32),
    ...                np.array([5, 3], np.uint16), 4).reshape(3, 4).tolist()
    [[9, 5, 3, 9], [9, 5, 5, 9], [9, 9, 9, 9]]
    """
    arrays = [np.ascontiguousarray(a, dtype=np.int32) for a in (base, wide, tall)]
    values = np.ascontiguousarray(values, dtype=np.uint16)
    if out.dtype != np.uint16 or out.ndim != 1 or not out.flags.c_contiguous or any(a.shape != values.shape for a in arrays):
        raise ValueError("rectangles_min: a flat uint16 image, and one start, width, height and uint16 value per rectangle")
    return _run(_rectangles_min_loop, _rectangles_min_numpy, out, *arrays, values, np.int32(width))


# --- a sparse matrix times the rows of an image (the resize's passes) --------------------------------


def _sparse_rows_loop(indptr, indices, data, a, out_rows, to_uint8):
    n = a.shape[1]
    out = np.zeros((0 if to_uint8 else out_rows, n), data.dtype)
    rounded = np.empty((out_rows if to_uint8 else 0, n), np.uint8)
    row = np.zeros(n, data.dtype)  # (rounded: the sums of one row at a time)
    half, top = data.dtype.type(0.5), data.dtype.type(255.0)
    for i in range(out_rows):
        o = row if to_uint8 else out[i]
        if to_uint8:
            o[:] = 0
        for jj in range(indptr[i], indptr[i + 1]):
            w = data[jj]
            src = a[indices[jj]]
            for k in range(n):
                o[k] += w * src[k]  # (in the weights' type: a uint8 row is converted exactly)
        if to_uint8:
            r = rounded[i]
            for k in range(n):
                r[k] = np.uint8(min(max(np.floor(o[k] + half), data.dtype.type(0.0)), top))
    return out, rounded


def _sparse_rows_numpy(indptr, indices, data, a, out_rows, to_uint8):
    import scipy.sparse as sp

    m = sp.csr_matrix((data, indices, indptr), shape=(out_rows, a.shape[0]))
    with np.errstate(invalid="ignore", over="ignore"):
        out = np.asarray(m @ a.astype(data.dtype, copy=False))
    if not to_uint8:
        return out, np.empty((0, a.shape[1]), np.uint8)
    np.add(out, data.dtype.type(0.5), out=out)
    np.floor(out, out=out)
    np.clip(out, 0, 255, out=out)
    return out[:0], out.astype(np.uint8)


def sparse_rows(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, a: np.ndarray, out_rows: int,
                to_uint8: bool = False) -> np.ndarray:
    """``M @ a`` for a CSR matrix ``M`` (``indptr``, ``indices``, ``data``; indices
    sorted) and a 2-D array ``a`` (uint8 or float), in the weights' float type:
    each output row summed over its entries in their order from 0, as scipy's
    product does (0 * inf is NaN: stored zeros count).  ``to_uint8`` returns
    ``clip(floor(M @ a + 0.5), 0, 255)`` as uint8 (MATLAB's rounding of a resized
    uint8 image) instead.

    >>> sparse_rows(np.array([0, 2], np.int32), np.array([0, 1], np.int32), np.array([0.5, 0.25], np.float32), np.array([[2, 4], [8, 8]], np.uint8), 1).tolist()
    [[3.0, 4.0]]
    >>> sparse_rows(np.array([0, 1], np.int32), np.array([0], np.int32), np.array([1.25], np.float32), np.array([[2, 250]], np.uint8), 1, True).tolist()
    [[3, 255]]
    """
    if a.ndim != 2 or indptr.shape != (out_rows + 1,) or (indices.size and (indices.min() < 0 or indices.max() >= a.shape[0])):
        raise ValueError("sparse_rows: a 2-D array and a CSR matrix of out_rows rows over its rows")
    if a.strides[1] != a.itemsize:
        a = np.ascontiguousarray(a)  # (rows each contiguous, as a crop's are, are read where they lie)
    out, rounded = _run(_sparse_rows_loop, _sparse_rows_numpy, np.ascontiguousarray(indptr, np.int32),
                        np.ascontiguousarray(indices, np.int32), np.ascontiguousarray(data), a, int(out_rows), bool(to_uint8))
    return rounded if to_uint8 else out


# --- undoing the filters of a PNG's rows (the decoder's second half, after the inflate) ---------------
# PNG (ISO/IEC 15948) filters every row by one of five predictors from the bytes a
# pixel to the left (a), above (b) and above-left (c): none, sub a, up b, average
# (a + b) // 2, Paeth.  Every byte depends on the one a pixel before it, so a row is
# a chain per byte of a pixel: the loops for 2 and 3 bytes per pixel (16-bit depth,
# 8-bit RGB) keep those chains in registers; others read them back from the row.


def _png_unfilter3_loop(raw, out, bpp):
    h, stride = out.shape
    zero = np.zeros(stride, np.uint8)
    for y in range(h):
        kind, r, o = raw[y, 0], raw[y, 1:], out[y]
        u = out[y - 1] if y > 0 else zero
        if kind > 4:
            return y
        if kind == 0 or kind == 2:
            for i in range(stride):
                o[i] = r[i] + u[i] if kind == 2 else r[i]
            continue
        a0 = a1 = a2 = c0 = c1 = c2 = np.int32(0)
        if kind == 1:  # (a loop of its own: 2.5x faster than in the one below; Paeth there, apart, slower)
            for x in range(stride // 3):
                i = 3 * x
                a0, a1, a2 = (np.int32(r[i]) + a0) & 255, (np.int32(r[i + 1]) + a1) & 255, (np.int32(r[i + 2]) + a2) & 255
                o[i], o[i + 1], o[i + 2] = a0, a1, a2
            continue
        for x in range(stride // 3):
            i = 3 * x
            b0, b1, b2 = np.int32(u[i]), np.int32(u[i + 1]), np.int32(u[i + 2])
            if kind == 3:
                v0, v1, v2 = (a0 + b0) >> 1, (a1 + b1) >> 1, (a2 + b2) >> 1
            else:  # (Paeth: the one of a, b, c nearest a + b - c, in that order on ties)
                p, q = b0 - c0, a0 - c0
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b0 if pb <= pc else c0
                v0 = a0 if pa <= min(pb, pc) else t
                p, q = b1 - c1, a1 - c1
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b1 if pb <= pc else c1
                v1 = a1 if pa <= min(pb, pc) else t
                p, q = b2 - c2, a2 - c2
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b2 if pb <= pc else c2
                v2 = a2 if pa <= min(pb, pc) else t
            a0, a1, a2 = (np.int32(r[i]) + v0) & 255, (np.int32(r[i + 1]) + v1) & 255, (np.int32(r[i + 2]) + v2) & 255
            o[i], o[i + 1], o[i + 2] = a0, a1, a2
            c0, c1, c2 = b0, b1, b2
    return -1


def _png_unfilter2_loop(raw, out, bpp):
    h, stride = out.shape
    zero = np.zeros(stride, np.uint8)
    for y in range(h):
        kind, r, o = raw[y, 0], raw[y, 1:], out[y]
        u = out[y - 1] if y > 0 else zero
        if kind > 4:
            return y
        if kind == 0 or kind == 2:
            for i in range(stride):
                o[i] = r[i] + u[i] if kind == 2 else r[i]
            continue
        a0 = a1 = c0 = c1 = np.int32(0)
        if kind == 1:
            for x in range(stride // 2):
                i = 2 * x
                a0, a1 = (np.int32(r[i]) + a0) & 255, (np.int32(r[i + 1]) + a1) & 255
                o[i], o[i + 1] = a0, a1
            continue
        for x in range(stride // 2):
            i = 2 * x
            b0, b1 = np.int32(u[i]), np.int32(u[i + 1])
            if kind == 3:
                v0, v1 = (a0 + b0) >> 1, (a1 + b1) >> 1
            else:
                p, q = b0 - c0, a0 - c0
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b0 if pb <= pc else c0
                v0 = a0 if pa <= min(pb, pc) else t
                p, q = b1 - c1, a1 - c1
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b1 if pb <= pc else c1
                v1 = a1 if pa <= min(pb, pc) else t
            a0, a1 = (np.int32(r[i]) + v0) & 255, (np.int32(r[i + 1]) + v1) & 255
            o[i], o[i + 1] = a0, a1
            c0, c1 = b0, b1
    return -1


def _png_unfilter_loop(raw, out, bpp):
    h, stride = out.shape
    zero = np.zeros(stride, np.uint8)
    for y in range(h):
        kind, r, o = raw[y, 0], raw[y, 1:], out[y]
        u = out[y - 1] if y > 0 else zero
        if kind > 4:
            return y
        for i in range(stride):
            a = np.int32(o[i - bpp]) if i >= bpp else np.int32(0)
            b = np.int32(u[i])
            if kind == 0:
                v = np.int32(0)
            elif kind == 1:
                v = a
            elif kind == 2:
                v = b
            elif kind == 3:
                v = (a + b) >> 1
            else:
                c = np.int32(u[i - bpp]) if i >= bpp else np.int32(0)
                p, q = b - c, a - c
                pa, pb, pc = abs(p), abs(q), abs(p + q)
                t = b if pb <= pc else c
                v = a if pa <= min(pb, pc) else t
            o[i] = (np.int32(r[i]) + v) & 255
    return -1


def _png_unfilter_numpy(raw, out, bpp):
    """Row by row; average and Paeth rows pixel by pixel (slow: for comparisons)."""
    h, stride = out.shape
    above = np.zeros(stride, np.uint8)
    for y in range(h):
        kind, r, o = raw[y, 0], raw[y, 1:], out[y]
        if kind > 4:
            return y
        if kind == 0:
            o[:] = r
        elif kind == 1:
            o[:] = np.cumsum(r.reshape(-1, bpp), axis=0, dtype=np.uint8).ravel()  # (uint8 sums wrap, as PNG's do)
        elif kind == 2:
            np.add(r, above, out=o)
        else:
            a, c = np.zeros(bpp, np.int32), np.zeros(bpp, np.int32)
            ups, rows = above.astype(np.int32).reshape(-1, bpp), r.astype(np.int32).reshape(-1, bpp)
            for x in range(stride // bpp):
                b = ups[x]
                if kind == 3:
                    v = (a + b) >> 1
                else:
                    pa, pb, pc = np.abs(b - c), np.abs(a - c), np.abs(a + b - 2 * c)
                    v = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
                a, c = (rows[x] + v) & 255, b
                o[x * bpp:(x + 1) * bpp] = a
        above = o
    return -1


def png_unfilter(raw: np.ndarray, bpp: int) -> tuple[np.ndarray, int]:
    """The bytes of a PNG image from its inflated rows: ``raw`` (H, 1 + stride) uint8,
    each row its filter type (0 none, 1 sub, 2 up, 3 average, 4 Paeth) and its
    filtered bytes; ``bpp`` the bytes of one pixel (PNG's predictors work a pixel
    to the left).  Returns the (H, stride) uint8 bytes and -1, or, where a row
    has no valid filter type, that row's index (the bytes from it on undefined).

    >>> raw = np.array([[1, 10, 20, 5, 5], [2, 1, 1, 1, 1], [4, 0, 0, 1, 0]], np.uint8)
    >>> image, bad = png_unfilter(raw, 2); image.tolist(), bad
    ([[10, 20, 15, 25], [11, 21, 16, 26], [11, 21, 17, 26]], -1)
    """
    if raw.dtype != np.uint8 or raw.ndim != 2 or bpp < 1 or (raw.shape[1] - 1) % bpp:
        raise ValueError(f"png_unfilter: (H, 1 + stride) uint8 rows of whole {bpp}-byte pixels, got {raw.dtype} {raw.shape}")
    out = np.empty((raw.shape[0], raw.shape[1] - 1), np.uint8)
    loop = {2: _png_unfilter2_loop, 3: _png_unfilter3_loop}.get(bpp, _png_unfilter_loop)
    return out, int(_run(loop, _png_unfilter_numpy, raw, out, int(bpp)))


def png_unfilter_compiled() -> bool:
    """Whether :func:`png_unfilter` runs compiled here: numba is on and none of its
    loops failed to compile (its numpy twin loops over the pixels of average and
    Paeth rows in Python: seconds a frame, so the PNG reader leaves those to libpng)."""
    return numba_enabled() and not any(
        loop.__name__ in _NOT_COMPILED for loop in (_png_unfilter_loop, _png_unfilter2_loop, _png_unfilter3_loop))
