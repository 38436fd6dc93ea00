"""Stage VI of Fig. 3: holes inside the drivable area -> the final depth anomaly map D_f.

Small road anomalies give Hough lines too short to survive the filtering, but
they leave holes in the drivable area.  The holes, united with the original
depth anomaly map of the anomaly lines, form the final depth anomaly map D_f
(the paper).  In default mode the holes are closed on their far side by far or
lower ground, and D_f is the metric height as evidence.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..labels import ANOMALY_HEIGHT_MM
from ..masks import bounding_slices, check_map, check_mask, fill_holes, holes_of, touching_counts
from . import matlab_compat as mc
from ..kernels import clipped_inside, closure_and_reach, label_lookup

__all__ = ["hole_components", "enclosed_holes", "depth_anomaly_map", "plane_anomaly_region", "height_evidence"]


def hole_components(drivable: np.ndarray, *, min_size: float = 25.0, max_size: float = 500.0) -> np.ndarray:
    """Non-drivable regions enclosed by the drivable area, kept by size (the demo).

    Every 8-connected non-drivable region (the image border counts as
    non-drivable, so regions that touch it merge with the outside) is measured
    by MATLAB ``bwarea`` of its outer boundary, as the authors' demo does; those
    with ``min_size < size < max_size`` are kept and filled.

    Examples
    --------
    >>> m = np.ones((200, 200), bool); m[50:60, 50:60] = False
    >>> int(hole_components(m).sum())
    100
    """
    bw = check_mask(drivable, "drivable").copy()
    bw[0, :] = bw[-1, :] = False
    bw[:, 0] = bw[:, -1] = False
    non = (~bw).astype(np.uint8)
    contours, hierarchy = cv2.findContours(non, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        return np.zeros(drivable.shape, bool)
    outer = [c for c, h in zip(contours, hierarchy[0]) if h[3] == -1]
    labels = np.zeros(drivable.shape, np.int32)
    for k, c in enumerate(outer, start=1):
        labels[c[:, 0, 1], c[:, 0, 0]] = k
    sizes = mc.bwarea_by_label(labels, len(outer))[1:]
    keep = np.r_[False, (sizes > min_size) & (sizes < max_size)]
    return fill_holes(label_lookup(keep, labels))


def enclosed_holes(drivable: np.ndarray, closure: np.ndarray | None = None, *, min_contact: float = 1.0) -> np.ndarray:
    """Holes of the drivable area, optionally closed on the far side by ``closure``.

    A hole is a 4-connected region that neither the drivable area nor the
    closure covers and that does not reach the image border through them.
    With a closure, a hole is kept only when it touches the drivable area at
    least ``min_contact`` times as much as the closure (it stands on the
    drivable area rather than in the far background).

    Examples
    --------
    >>> m = np.ones((20, 20), bool); m[5:8, 5:8] = False
    >>> int(enclosed_holes(m).sum())
    9
    """
    drivable = check_mask(drivable, "drivable")
    if closure is None or not closure.any():
        return holes_of(drivable)
    wall = drivable | closure
    holes = holes_of(wall)
    roi = bounding_slices(holes, margin=1)
    if roi is None:
        return holes
    h = holes[roi]
    n, comp = cv2.connectedComponents(h.view(np.uint8), connectivity=8)
    d, c = drivable[roi], closure[roi]
    on_drivable, on_closure = touching_counts(comp, n, d, c & ~d)
    kept = on_drivable >= min_contact * on_closure
    if not kept[1:].all():
        kept[0] = False
        holes = holes.copy()
        holes[roi] = label_lookup(kept, comp)  # (what is not a hole is component 0)
    return holes


def depth_anomaly_map(holes: np.ndarray, lines_mask: np.ndarray | None = None) -> np.ndarray:
    """D_f (the paper): the holes united with the original depth anomaly map D_o, in [0, 1]."""
    d = check_mask(holes, "holes").astype(np.float32)
    if lines_mask is not None:
        d = np.maximum(d, lines_mask.astype(np.float32))
    return d


def plane_anomaly_region(
    drivable: np.ndarray,
    disparity: np.ndarray,
    ground_disparity: np.ndarray,
    height_mm: np.ndarray,
    *,
    min_ground_disparity: float,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    min_contact: float = 0.25,
) -> np.ndarray:
    """Default mode: the drivable area with its holes, where anomalies may be.

    Far or unmeasured pixels where the ground lies beyond the trusted range
    (ground disparity at most ``min_ground_disparity``), and points more than
    ``anomaly_height_mm`` below the ground (lower ground seen beyond an edge),
    close the drivable area, so that an object standing in range but rising
    above the range limit in the image is still enclosed, as long as it touches
    the drivable area enough (``min_contact``); only pixels in range (by the
    ground or by their own depth) count.
    """
    shape = check_mask(drivable, "drivable").shape
    for name, m in (("disparity", disparity), ("ground disparity", ground_disparity), ("height", height_mm)):
        check_map(m, name, shape)
    beyond, reach = closure_and_reach(drivable, disparity, ground_disparity, height_mm, min_ground_disparity, anomaly_height_mm)
    holes = enclosed_holes(drivable, beyond, min_contact=min_contact)
    return drivable | (holes & reach)


def height_evidence(
    height_mm: np.ndarray,
    region: np.ndarray,
    *,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    missing_evidence: float = 0.5,
) -> np.ndarray:
    """D_f in default mode: ``clip(height / anomaly_height, 0, 1)`` inside ``region``,
    ``missing_evidence`` where the depth is missing (0.5: no evidence either way,
    so Eq. 7 lets colour decide), 0 outside.

    Examples
    --------
    >>> h = np.array([[25.0, 80.0, np.nan, 10.0]]); r = np.array([[True, True, True, False]])
    >>> height_evidence(h, r).round(3).tolist()
    [[0.5, 1.0, 0.5, 0.0]]
    """
    check_mask(region, "region", check_map(height_mm, "height").shape)
    return clipped_inside(height_mm, region, 1.0 / anomaly_height_mm, missing_evidence)
