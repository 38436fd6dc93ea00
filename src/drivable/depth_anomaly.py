"""Stage VI of Fig. 3: holes inside the drivable area -> the final depth anomaly map.

Small road anomalies give Hough lines too short to survive the filtering, but
they leave holes in the drivable area.  The holes, united with the original
depth anomaly map of the anomaly lines, form the final depth anomaly map D_f.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from . import matlab_compat as mc
from .ground import bounding_slices

__all__ = ["fill_holes", "hole_components", "enclosed_holes", "depth_anomaly_map"]


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """MATLAB ``imfill(mask, 'holes')``: set every 0-region not 4-connected to the border."""
    flood = cv2.copyMakeBorder(mask.view(np.uint8) if mask.dtype == bool else mask.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    cv2.floodFill(flood, None, (0, 0), 2, flags=4)
    return flood[1:-1, 1:-1] != 2


def hole_components(
    drivable: np.ndarray,
    min_size: float = 25.0,
    max_size: float = 500.0,
    measure: Literal["boundary", "area"] = "boundary",
) -> np.ndarray:
    """Non-drivable regions enclosed by the drivable area, kept by size.

    Every 8-connected non-drivable region (the image border counts as
    non-drivable, so regions that touch it merge with the outside) is measured
    either by MATLAB ``bwarea`` of its outer boundary (``"boundary"``: the
    reference demo) or by its pixel count (``"area"``); those with
    ``min_size < size < max_size`` are kept and filled.
    """
    bw = drivable.astype(bool).copy()
    bw[0, :] = bw[-1, :] = False
    bw[:, 0] = bw[:, -1] = False
    non = (~bw).astype(np.uint8)
    contours, hierarchy = cv2.findContours(non, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        return np.zeros(drivable.shape, bool)
    outer = [c for c, h in zip(contours, hierarchy[0]) if h[3] == -1]
    if measure == "boundary":
        labels = np.zeros(drivable.shape, np.int32)
        for k, c in enumerate(outer, start=1):
            labels[c[:, 0, 1], c[:, 0, 0]] = k
        sizes = mc.bwarea_by_label(labels, len(outer))[1:]
        keep = (sizes > min_size) & (sizes < max_size)
        ring = np.isin(labels, np.nonzero(keep)[0] + 1)
        return fill_holes(ring)
    n, comp = cv2.connectedComponents(non, connectivity=8)
    sizes = np.bincount(comp.ravel(), minlength=n).astype(np.float64)
    keep = (sizes > min_size) & (sizes < max_size)
    keep[0] = False
    return fill_holes(keep[comp] & (non > 0))


def enclosed_holes(drivable: np.ndarray, closure: np.ndarray | None = None, min_contact: float = 1.0) -> np.ndarray:
    """Holes of the drivable area, optionally closed on the far side by ``closure``.

    A hole is a 4-connected region that neither the drivable area nor the
    closure covers and that does not reach the image border through them.
    With a closure, a hole is kept only when it touches the drivable area at
    least ``min_contact`` times as much as the closure (it stands on the
    drivable area rather than in the far background).  Returns the mask of
    kept holes.
    """
    if closure is None or not closure.any():
        return fill_holes(drivable) & ~drivable
    wall = drivable | closure
    holes = fill_holes(wall) & ~wall
    roi = bounding_slices(holes, margin=1)
    if roi is None:
        return holes
    h = holes[roi]
    n, comp = cv2.connectedComponents(h.astype(np.uint8), connectivity=8)
    label_type = np.uint16 if n < 65536 else np.float32
    ring = cv2.dilate(comp.astype(label_type), np.ones((3, 3), np.uint8))
    ring[h] = 0
    rr, cc = np.nonzero(ring)
    owner = ring[rr, cc].astype(np.int64)
    d, c = drivable[roi][rr, cc], closure[roi][rr, cc]
    on_drivable = np.bincount(owner, weights=d, minlength=n)
    on_closure = np.bincount(owner, weights=c & ~d, minlength=n)
    reject = np.flatnonzero(on_drivable[1:] < min_contact * on_closure[1:]) + 1
    if reject.size:
        h = h & ~np.isin(comp, reject)
        holes = holes.copy()
        holes[roi] = h
    return holes


def depth_anomaly_map(holes: np.ndarray, lines_mask: np.ndarray | None = None) -> np.ndarray:
    """D_f: the holes united with the original depth anomaly map D_o, in [0, 1]."""
    d = holes.astype(np.float32)
    if lines_mask is not None:
        d = np.maximum(d, lines_mask.astype(np.float32))
    return d
