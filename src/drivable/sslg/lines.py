"""Stages IV-V of Fig. 3: straight lines of the filtered v-disparity map (Hough
transform) and their reading: which line is the ground (Eq. 5), which the plane
at infinity, which road anomalies.

Two readings: the authors' demo keeps the single longest segment of the
strongest Hough cell (:func:`dominant_line_reference`); the paper's text reads
several lines after Gao et al. (:func:`read_lines_paper`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..masks import check_mask
from . import matlab_compat as mc
from ..kernels import without_last_runs

__all__ = ["VDisparityLine", "LineReading", "dominant_line_reference", "read_lines_paper"]

EXTEND_INTERVAL, EXTEND_REACH = 5, 3
"""The demo's line extension: steps of 5 columns, an edge pixel within 3 columns."""
CANNY_LOW, CANNY_HIGH = 100, 200
"""OpenCV Canny thresholds on the 0/255 filtered map (any pair below 255 * sqrt(2) finds its edges)."""
HOUGHPEAKS_THRESHOLD = 0.5
"""MATLAB ``houghpeaks``' default: cells of at least half the strongest cell's votes."""
HOUGHPEAKS_NHOOD_FRACTION = 50
"""MATLAB ``houghpeaks``' default suppression neighbourhood: size(H) / 50, odd."""


@dataclass(frozen=True)
class VDisparityLine:
    """A segment of the v-disparity map: disparity (column) against image row.

    ``d1, v1`` is the end with the smaller row (farther ground), ``d2, v2`` the
    other; coordinates are 0-based, the column index equals the disparity value.
    """

    d1: float
    v1: float
    d2: float
    v2: float

    @property
    def slope(self) -> float:
        """d(disparity)/d(row); infinite for a horizontal segment."""
        dv = self.v2 - self.v1
        return (self.d2 - self.d1) / dv if dv != 0 else float("inf")

    @property
    def row_length(self) -> float:
        return abs(self.v2 - self.v1)

    def disparity_at(self, rows: np.ndarray) -> np.ndarray:
        """Disparity of the line at the given rows (linear extrapolation)."""
        rows = np.asarray(rows, np.float64)
        if self.v2 == self.v1:
            return np.full(rows.shape, np.nan)
        return self.d1 + (rows - self.v1) * self.slope

    def as_dict(self) -> dict[str, float]:
        return {"d1": float(self.d1), "v1": float(self.v1), "d2": float(self.d2), "v2": float(self.v2)}


@dataclass(frozen=True)
class LineReading:
    """The paper's reading of the lines of the filtered v-disparity map (Sec. III-B).

    ``drivable`` is the dominant line; ``infinity`` the line of smallest
    disparity (the plane at infinity); ``anomalies`` the remaining lines whose
    metric height is at least the anomaly height; ``dropped`` the ones the
    5 cm length filter removed.
    """

    drivable: VDisparityLine | None
    infinity: VDisparityLine | None = None
    anomalies: tuple[VDisparityLine, ...] = ()
    dropped: tuple[VDisparityLine, ...] = ()
    all_lines: tuple[VDisparityLine, ...] = field(default=())


def _remove_rightmost_runs(bw: np.ndarray) -> np.ndarray:
    """Clear, in every row, the right-most run of edge pixels (a quirk of the demo).

    For a thick band in the v-disparity map this removes the band's
    large-disparity edge and keeps its small-disparity one.
    """
    return without_last_runs(bw)


def _extend_line(
    bw: np.ndarray, p1: list[int], p2: list[int], interval: int = EXTEND_INTERVAL, reach: int = EXTEND_REACH
) -> tuple[list[int], list[int]]:
    """The demo's line extension, in its own 1-based (x, y) coordinates.

    Steps ``interval`` columns outwards from each end along the current line and
    moves the end to the left-most edge pixel within ``reach`` columns of the
    predicted position, until no edge pixel is found.
    """
    height, width = bw.shape
    left_ok, right_ok = True, True
    guard = 0
    while guard < 10 * (width + height):  # a line cannot move further; a guard against loops
        guard += 1
        can_left = left_ok and p1[0] > interval and p1[1] > 1
        can_right = right_ok and p2[0] < width - interval + 1 and p2[1] < height
        if not (can_left or can_right):
            break
        dx = p2[0] - p1[0]
        if dx == 0:
            break
        if can_left:
            tx = p1[0] - interval
            ty = int(mc.round_half_away(p1[1] - interval * (p2[1] - p1[1]) / dx))
            lo = max(1, tx - reach)
            hi = min(width, tx + reach)
            seg = bw[ty - 1, lo - 1 : hi] if 1 < ty <= height else np.zeros(0, bool)
            if seg.any():
                p1 = [lo + int(np.argmax(seg)), ty]
            else:
                left_ok = False
        dx = p2[0] - p1[0]
        if dx == 0:
            break
        if can_right:
            tx = p2[0] + interval
            ty = int(mc.round_half_away(p2[1] + interval * (p2[1] - p1[1]) / dx))
            lo = max(1, tx - reach)
            hi = min(tx + reach, width)
            seg = bw[ty - 1, lo - 1 : hi] if 1 <= ty < height else np.zeros(0, bool)
            if seg.any():
                p2 = [lo + int(np.argmax(seg)), ty]
            else:
                right_ok = False
    return p1, p2


def _edges_for_hough(mask: np.ndarray, detector: str = "matlab") -> np.ndarray:
    mask = check_mask(mask, "filtered v-disparity map")
    if detector == "opencv":
        edges = cv2.Canny(mask.astype(np.uint8) * 255, CANNY_LOW, CANNY_HIGH, L2gradient=True) > 0
    else:
        edges = mc.canny(mask.astype(np.float64))
    return _remove_rightmost_runs(edges)


def dominant_line_reference(
    mask: np.ndarray,
    *,
    fill_gap: float = 20.0,
    min_length: float = 40.0,
    detector: str = "matlab",
    min_slope: float | None = None,
    max_peaks: int = 10,
) -> tuple[VDisparityLine | None, np.ndarray]:
    """The authors' demo: Canny edges, the single strongest Hough cell, its longest
    segment, extended along the edges.  Returns ``(line or None, edge map)``.

    With ``min_slope`` the strongest of up to ``max_peaks`` Hough cells whose
    segment rises by more than ``min_slope`` disparities per row is taken
    instead: a wall filling much of the view gives a strong vertical line
    (Eq. 6) that must not be mistaken for the ground (Eq. 5).

    Parameters
    ----------
    mask : (H, D) bool array
        The filtered v-disparity map (:func:`~drivable.sslg.vdisparity.filter_vdisparity`).
    fill_gap, min_length : float
        MATLAB ``houghlines``' ``FillGap`` and ``MinLength`` (the demo's 20 and 40).
    detector : {"matlab", "opencv"}
        Canny edges before the Hough transform.

    Examples
    --------
    A band rising by 0.25 disparities per row, as the ground does (Eq. 5):

    >>> rows = np.arange(100, 400)
    >>> mask = np.zeros((480, 200), bool)
    >>> for dd in range(-2, 3):
    ...     mask[rows, (10 + 0.25 * rows).astype(int) + dd] = True
    >>> line, _ = dominant_line_reference(mask, detector="opencv", min_slope=0.005)
    >>> round(float(line.slope), 2), line.v1 <= 110, line.v2 >= 390
    (0.25, True, True)
    """
    bw = _edges_for_hough(mask, detector)
    best = _longest_segment(bw, fill_gap, min_length, min_slope, max_peaks) if bw.any() else None
    if best is None:
        return None, bw
    p1 = [int(best.x1) + 1, int(best.y1) + 1]
    p2 = [int(best.x2) + 1, int(best.y2) + 1]
    p1, p2 = _extend_line(bw, p1, p2)
    return VDisparityLine(p1[0] - 1.0, p1[1] - 1.0, p2[0] - 1.0, p2[1] - 1.0), bw


def _longest_segment(
    bw: np.ndarray, fill_gap: float, min_length: float, min_slope: float | None, max_peaks: int
) -> mc.HoughSegment | None:
    """The longest segment of the strongest Hough cell (with ``min_slope``: of the
    strongest cell whose segments rise like a ground line)."""
    H, theta, rho = mc.hough(bw)
    peaks = [mc.houghpeak(H)] if min_slope is None else _houghpeaks(H, max_peaks)
    for peak in peaks:
        if peak is None:
            break
        segs = mc.houghlines(bw, theta, rho, peak, fill_gap, min_length)
        if min_slope is not None:
            segs = [s for s in segs if s.y2 != s.y1 and (s.x2 - s.x1) / (s.y2 - s.y1) > min_slope]
        if not segs:
            continue
        best = max(segs, key=lambda s: s.length_sq)  # first of equals, as MATLAB's max
        if min_slope is not None and best.y2 < best.y1:  # the demo keeps MATLAB's order
            best = mc.HoughSegment(best.x2, best.y2, best.x1, best.y1, best.theta_deg, best.rho, best.votes)
        return best
    return None


def _houghpeaks(H: np.ndarray, n_peaks: int, threshold_ratio: float = HOUGHPEAKS_THRESHOLD) -> Iterator[tuple[int, int]]:
    """MATLAB ``houghpeaks``: strongest cells, suppressing a neighbourhood around
    each, strongest first (a generator: a reader that stops at the first good
    peak searches no further)."""
    nh = np.maximum(2 * np.ceil(np.array(H.shape) / HOUGHPEAKS_NHOOD_FRACTION / 2) + 1, 1).astype(int)
    hr, ht = nh // 2
    Hn = H  # (copied to suppress in only when a second peak is asked for: most readers stop at the first)
    thresh = threshold_ratio * H.max()
    found = 0
    n_theta = H.shape[1]
    while found < n_peaks:
        p = mc.houghpeak(Hn)
        if p is None or Hn[p] < thresh:
            break
        yield p
        found += 1
        if Hn is H:
            Hn = np.array(H, order="F")  # (column-major: houghpeak reads it in that order)
        r0, r1 = max(p[0] - hr, 0), min(p[0] + hr, H.shape[0] - 1)
        Hn[r0 : r1 + 1, max(p[1] - ht, 0) : min(p[1] + ht, n_theta - 1) + 1] = 0
        # theta wraps: cells across -90/90 are antisymmetric in rho
        if p[1] - ht < 0 or p[1] + ht >= n_theta:
            tt = np.arange(p[1] - ht, p[1] + ht + 1)
            wrap = tt[(tt < 0) | (tt >= n_theta)] % n_theta
            rr = np.arange(r0, r1 + 1)
            Hn[np.ix_(H.shape[0] - 1 - rr, wrap)] = 0


def read_lines_paper(
    mask: np.ndarray,
    *,
    baseline_mm: float,
    row_scale: float,
    min_height_mm: float = 50.0,
    max_lines: int = 10,
    fill_gap: float = 20.0,
    min_length: float = 40.0,
    detector: str = "matlab",
) -> LineReading:
    """The paper's reading of several Hough lines (Sec. III-B, after Gao et al.).

    The dominant line (the most Hough votes among the segments) is the drivable
    area; the line of smallest disparity is the plane at infinity; every other
    line is a road anomaly, dropped when its metric height is under
    ``min_height_mm``.  An object spanning ``L`` processing rows at disparity
    ``d`` is ``L * row_scale * b / d`` millimetres tall, since depth / focal length
    equals ``b / d`` (Eq. 4).

    Examples
    --------
    >>> rows = np.arange(100, 400)
    >>> mask = np.zeros((480, 200), bool)
    >>> for dd in range(-2, 3):
    ...     mask[rows, (10 + 0.25 * rows).astype(int) + dd] = True
    >>> reading = read_lines_paper(mask, baseline_mm=55.0, row_scale=1.4375)
    >>> round(float(reading.drivable.slope), 2), reading.anomalies
    (0.25, ())
    """
    bw = _edges_for_hough(mask, detector)
    if not bw.any():
        return LineReading(None)
    H, theta, rho = mc.hough(bw)
    segs: list[mc.HoughSegment] = []
    for peak in _houghpeaks(H, max_lines):
        segs.extend(mc.houghlines(bw, theta, rho, peak, fill_gap, min_length))
    if not segs:
        return LineReading(None)

    def as_line(s: mc.HoughSegment) -> VDisparityLine:
        if s.y1 <= s.y2:
            return VDisparityLine(s.x1, s.y1, s.x2, s.y2)
        return VDisparityLine(s.x2, s.y2, s.x1, s.y1)

    lines = [as_line(s) for s in segs]
    dom_idx = int(np.argmax([s.votes for s in segs]))
    drivable = lines[dom_idx]
    rest = [ln for i, ln in enumerate(lines) if i != dom_idx]
    infinity = None
    if rest:
        inf_idx = int(np.argmin([min(ln.d1, ln.d2) for ln in rest]))
        infinity = rest.pop(inf_idx)
    anomalies, dropped = [], []
    for ln in rest:
        d = max((ln.d1 + ln.d2) / 2.0, 1e-6)
        height_mm = ln.row_length * row_scale * baseline_mm / d
        (anomalies if height_mm >= min_height_mm else dropped).append(ln)
    return LineReading(drivable, infinity, tuple(anomalies), tuple(dropped), tuple(lines))
