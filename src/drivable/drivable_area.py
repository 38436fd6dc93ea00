"""Stage V of Fig. 3: the drivable area from the ground line of the v-disparity map,
and the original depth anomaly map from the anomaly lines.
"""

from __future__ import annotations

import numpy as np

from . import matlab_compat as mc
from .vdisparity import VDisparityLine

__all__ = ["band_mask", "drivable_from_line", "anomaly_lines_mask"]


def band_mask(
    disparity: np.ndarray,
    line: VDisparityLine,
    band_px: float,
    offset_px: float = 0.0,
    rows_between_ends: bool = True,
) -> np.ndarray:
    """Pixels whose disparity lies strictly within ``+-band_px`` of the line at their row.

    ``rows_between_ends`` limits the mask to the rows the segment spans (as the
    reference does); otherwise the line is extrapolated to every row.
    ``offset_px`` shifts the band centre (the reference compares the 1-based
    column index of its line with 0-based disparity values: offset 1).
    NaN disparities are never inside.
    """
    h = disparity.shape[0]
    rows = np.arange(h)
    centre = line.disparity_at(rows) + offset_px
    in_rows = np.ones(h, bool)
    if rows_between_ends:
        in_rows = (rows >= line.v1) & (rows <= line.v2)
    centre = np.where(in_rows, centre, np.nan)[:, None]
    with np.errstate(invalid="ignore"):
        return (disparity > centre - band_px) & (disparity < centre + band_px)


def drivable_from_line(
    disparity: np.ndarray,
    line: VDisparityLine,
    band_px: float = 3.0,
    median_size: int = 5,
    offset_px: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Stage V: the initial drivable mask (band around the ground line) and the
    final one after a ``median_size`` x ``median_size`` median (zero-padded).

    Returns ``(initial, final)`` boolean masks.
    """
    initial = band_mask(disparity, line, band_px, offset_px)
    final = mc.medfilt2_binary(initial, median_size) if median_size > 1 else initial
    return initial, final


def anomaly_lines_mask(
    disparity: np.ndarray, lines: tuple[VDisparityLine, ...], band_px: float = 3.0
) -> np.ndarray:
    """Original depth anomaly map D_o: pixels on any anomaly line of the v-disparity map."""
    out = np.zeros(disparity.shape, bool)
    for ln in lines:
        if ln.v2 == ln.v1:
            continue
        out |= band_mask(disparity, ln, band_px)
    return out
