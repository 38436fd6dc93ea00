"""Stage V of Fig. 3: the drivable area M_D, from the ground line of the
v-disparity map (the paper) or from the ground plane and metric heights
(default mode), and the original depth anomaly map D_o from the anomaly lines.
"""

from __future__ import annotations

import numpy as np

from ..labels import ANOMALY_HEIGHT_MM
from ..masks import check_map
from . import matlab_compat as mc
from ..kernels import ground_within, within_row_bands
from .lines import VDisparityLine

__all__ = ["band_mask", "drivable_from_line", "drivable_from_plane", "anomaly_lines_mask"]


def band_mask(
    disparity: np.ndarray,
    line: VDisparityLine,
    band_px: float,
    *,
    offset_px: float = 0.0,
    rows_between_ends: bool = True,
    rows: np.ndarray | None = None,
) -> np.ndarray:
    """Pixels whose disparity lies strictly within ``+-band_px`` of the line at their row.

    ``rows_between_ends`` limits the mask to the rows the segment spans (as the
    reference does); otherwise the line is extrapolated to every row.
    ``offset_px`` shifts the band centre (the reference compares the 1-based
    column index of its line with 0-based disparity values: offset 1).
    NaN disparities are never inside.  ``rows`` gives the image row of each of
    ``disparity``'s rows where it is a subsampled map (default: 0, 1, 2, ...).

    Examples
    --------
    >>> line = VDisparityLine(d1=10.0, v1=0.0, d2=13.0, v2=3.0)
    >>> d = np.array([[10.0], [14.0], [12.0], [np.nan]])
    >>> band_mask(d, line, 1.5)[:, 0].tolist()
    [True, False, True, False]
    """
    h = check_map(disparity, "disparity").shape[0]
    rows = np.arange(h) if rows is None else np.asarray(rows)
    if rows.shape != (h,):
        raise ValueError(f"rows: expected {h} row coordinates, got shape {rows.shape}")
    centre = line.disparity_at(rows) + offset_px
    in_rows = np.ones(h, bool)
    if rows_between_ends:
        in_rows = (rows >= line.v1) & (rows <= line.v2)
    centre = np.where(in_rows, centre, np.nan)
    return within_row_bands(disparity, centre - band_px, centre + band_px)


def _median(mask: np.ndarray, size: int) -> np.ndarray:
    return mc.medfilt2_binary(mask, size) if size > 1 else mask


def drivable_from_line(
    disparity: np.ndarray,
    line: VDisparityLine,
    *,
    band_px: float = 3.0,
    median_size: int = 5,
    offset_px: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Stage V: the initial drivable mask (the +-``band_px`` band around the
    ground line, Eq. 5) and the final M_D after a ``median_size`` x
    ``median_size`` zero-padded median.

    Returns ``(initial, final)`` boolean masks.
    """
    initial = band_mask(disparity, line, band_px, offset_px=offset_px)
    return initial, _median(initial, median_size)


def drivable_from_plane(
    height_mm: np.ndarray,
    ground_disparity: np.ndarray,
    *,
    min_ground_disparity: float = 0.0,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    median_size: int = 5,
) -> np.ndarray:
    """Stage V in default mode: M_D is every pixel within ``anomaly_height_mm``
    of the ground plane in metric height, where the ground's disparity exceeds
    ``min_ground_disparity`` (the trusted range), after a median.

    Examples
    --------
    >>> h = np.array([[10.0, 80.0, -20.0, np.nan]])
    >>> drivable_from_plane(h, np.full((1, 4), 20.0), median_size=0).tolist()
    [[True, False, True, False]]
    """
    check_map(ground_disparity, "ground disparity", check_map(height_mm, "height").shape)
    return _median(ground_within(height_mm, ground_disparity, anomaly_height_mm, min_ground_disparity), median_size)


def anomaly_lines_mask(disparity: np.ndarray, lines: tuple[VDisparityLine, ...], *, band_px: float = 3.0) -> np.ndarray:
    """Original depth anomaly map D_o: pixels on any anomaly line of the v-disparity map."""
    out = np.zeros(disparity.shape, bool)
    for ln in lines:
        if ln.v2 == ln.v1:
            continue
        out |= band_mask(disparity, ln, band_px)
    return out
