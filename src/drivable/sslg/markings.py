"""Markings on the ground are not anomalies (default mode, beyond the paper).

Algorithm 1 finds what differs in colour from the drivable area around it, and
Eq. (7) with alpha 0.5 and kappa 0.3 lets colour alone make an anomaly.  That is
how the paper finds anomalies too small or too far for the depth, and it also
makes anomalies of what is painted on the ground: lane and crossing lines,
tactile paving strips, kerb paint, long shadows.  An anomaly stands 5 cm or more
above the ground; a marking lies on it.  Where the depth measures most of an
anomaly's pixels flat on the ground (within half the anomaly height, in range by
their own depth) over a footprint longer than any object's
(``MAX_OBJECT_FOOTPRINT_MM``, the boundaries' measure), or as a painted line (half
a metre or more, five times as long as wide), that flat part is the ground's
pattern, not an object on it, and is dropped with the specks its noisier pixels
leave; what stands on it keeps what rises above the flat band.  A compact flat
patch (a fallen sign, a mat) stays an anomaly, as GMRPD's hand labels have one:
the depth cannot tell a centimetre-thin object from paint, and its size does not
rule it out.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import CameraModel, FrameGeometry
from ..kernels import alike_components, label_lookup
from ..labels import ANOMALY_HEIGHT_MM
from ..masks import bounding_slices, check_map, check_mask, components_with_stats, touching_counts
from .boundaries import DEPTH_STEP, MAX_OBJECT_FOOTPRINT_MM
from .ground import GroundPlane, ground_points, run_extents

__all__ = ["FLAT_HEIGHT_SHARE", "MIN_FLAT_SHARE", "MIN_LINE_LENGTH_MM", "LINE_ASPECT", "MIN_MARKING_PIXELS", "MAX_REMNANT_PIXELS", "drop_ground_markings"]

FLAT_HEIGHT_SHARE = 0.5
"""A pixel lies flat on the ground when its measured height is within this share of
the anomaly height (2.5 cm): an anomaly's upper half never is, a marking's pixels
are, but for their depth noise (within a third of the anomaly height, one sigma,
where the ground is trusted)."""
MIN_FLAT_SHARE = 0.75
"""...and a marking is most of its anomaly: at least this share of the anomaly's
measured pixels are flat (an object's upper half never is; where a marking and
an object on it are one anomaly, the object keeps what rises above the band)."""
MIN_LINE_LENGTH_MM = 500.0
LINE_ASPECT = 5.0
"""A flat region at least ``MIN_LINE_LENGTH_MM`` long (half a metre) and ``LINE_ASPECT``
times as long as it is wide is a painted line (a dash of a lane line, a tactile
strip's piece) even where it is shorter than any object's longest footprint: what
lies flat is an object when it is compact (a fallen sign, a mat).  Half a metre
rather than a metre took every painted row of ``benchmarks/cameras.py --markings``
up or left it (cart rows +0.5 to +1.3 mIoU), and no true anomaly pixel was lost on
180 painted scenes of the six presets and three mounts."""
MIN_MARKING_PIXELS = 30
"""Flat regions smaller than this (processing pixels) are not measured."""
MAX_REMNANT_PIXELS = 30
"""What is left of an anomaly beside a dropped marking (its pixels whose noise lifted
them above the flat band), in pieces smaller than this, goes with it."""


def _shapes(comp: np.ndarray, n: int, stats: np.ndarray, disparity: np.ndarray, plane: GroundPlane, camera: CameraModel,
            geometry: FrameGeometry, which: np.ndarray, origin: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Footprint, length and width (mm) on the ground of the labelled regions ``which``
    selects (0 for the others): the footprint as the boundaries measure it (how far
    apart its ends are: :func:`~drivable.sslg.ground.footprint_lengths`), length and
    width as a uniform bar's, ``sqrt(12 lambda)`` of the two principal variances of
    its pixels' points on the ground plane, each pixel weighted by the ground it
    covers (``Z^3``: ``Z^2`` for its solid angle, ``Z`` for the grazing view), so that
    a line's near end does not outweigh its far one."""
    labels, starts, a, b, d = ground_points(comp, stats, disparity, plane, camera, geometry, which, origin=origin)
    footprint, length, width = np.zeros(n), np.zeros(n), np.zeros(n)
    k = labels[starts]
    footprint[k] = run_extents(starts, a, b)
    area = (np.float64(d.max()) / d) ** 3  # (a pixel's area on the ground grows as Z^3: far pixels count as much ground as near)
    total = np.add.reduceat(area, starts)
    ma, mb, saa, sbb, sab = (np.add.reduceat(area * w, starts) / total for w in (a, b, a * a, b * b, a * b))
    vaa, vbb, vab = saa - ma * ma, sbb - mb * mb, sab - ma * mb
    half_trace, det = (vaa + vbb) / 2, vaa * vbb - vab * vab
    spread = np.sqrt(np.maximum(half_trace * half_trace - det, 0.0))
    length[k], width[k] = np.sqrt(12 * np.maximum(half_trace + spread, 0.0)), np.sqrt(12 * np.maximum(half_trace - spread, 0.0))
    return footprint, length, width


def drop_ground_markings(
    anomaly: np.ndarray,
    height_mm: np.ndarray,
    disparity: np.ndarray,
    plane: GroundPlane,
    camera: CameraModel,
    geometry: FrameGeometry,
    *,
    min_disparity: float = 0.0,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    max_footprint_mm: float = MAX_OBJECT_FOOTPRINT_MM,
) -> np.ndarray:
    """The anomaly mask without the markings on the ground: its 8-connected
    regions (neighbours of alike depth, as the boundaries' structures join:
    the ground seen past an object's edge is apart) of pixels measured flat (``|height| < FLAT_HEIGHT_SHARE *
    anomaly_height_mm``, disparity at least ``min_disparity``) whose footprint on
    the ground (:func:`~drivable.sslg.ground.footprint_lengths`) is longer than
    ``max_footprint_mm``, or that are lines (``MIN_LINE_LENGTH_MM``, ``LINE_ASPECT``:
    :func:`_shapes`), and that are ``MIN_FLAT_SHARE`` of their anomaly's
    measured pixels, and the pieces under ``MAX_REMNANT_PIXELS`` they leave.
    An object standing on a marking keeps what rises above the flat band.

    Examples
    --------
    A camera 400 mm above flat ground: a 12 cm line painted along the walkway out
    to 5 m is dropped, a 30 cm patch beside it is kept.

    >>> from drivable.geometry import CameraModel, CameraPose, DepthNoise, whole_frame_geometry, disparity_camera
    >>> from drivable.synth.boxes import render_boxes
    >>> from drivable.sslg.ground import fit_ground_plane, height_above_ground
    >>> cam = CameraModel(fx=500.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"))
    >>> g = whole_frame_geometry(640, 480); view = disparity_camera(cam, g)
    >>> s = render_boxes(CameraPose(0.4, 8.0), (), camera=cam); z = s["depth_mm"].astype(np.float32)
    >>> d = (view.fb / np.where(z > 0, z, np.nan)).astype(np.float32)
    >>> plane = fit_ground_plane(d, s["hit_ground"]); h = height_above_ground(d, plane.disparity(d.shape), 400.0)
    >>> x = (np.arange(640) - cam.principal_point[0]) * z / cam.fx
    >>> line = (x > 300) & (x < 420) & (z > 0) & (z < 5000); patch = (x > -600) & (x < -300) & (z > 2000) & (z < 2300)
    >>> kept = drop_ground_markings(line | patch, h, d, plane, view, g)
    >>> bool(kept[line].any()), bool(kept[patch].all())
    (False, True)
    """
    anomaly = check_mask(anomaly, "anomaly")
    check_map(height_mm, "height", anomaly.shape)
    roi = bounding_slices(anomaly, margin=1)
    if roi is None:
        return anomaly
    found = _flat_regions(anomaly[roi], disparity[roi], height_mm[roi], min_disparity, anomaly_height_mm)
    if found is None:
        return anomaly
    n, comp, stats, sized, box = found
    origin, d = (roi[0].start + box[0].start, roi[1].start + box[1].start), disparity[roi][box]
    footprint, length, width = _shapes(comp, n, stats, d, plane, camera, geometry, sized, origin)
    marking = sized & ((footprint > max_footprint_mm) | ((length >= MIN_LINE_LENGTH_MM) & (length >= LINE_ASPECT * width)))
    if not marking.any():
        return anomaly
    gone = np.zeros(anomaly[roi].shape, bool)
    gone[box] = label_lookup(marking, comp)
    out = anomaly.copy()
    out[roi] = _without_remnants(anomaly[roi], gone)
    return out


def _without_remnants(a: np.ndarray, gone: np.ndarray) -> np.ndarray:
    """``a`` without ``gone`` and without the pieces under ``MAX_REMNANT_PIXELS`` it leaves beside it."""
    rest = a & ~gone
    n, pieces, stats = components_with_stats(rest)
    beside, _ = touching_counts(pieces, n, gone, gone)
    remnant = (stats[:, 4] < MAX_REMNANT_PIXELS) & (beside > 0)
    remnant[0] = False
    return rest & ~label_lookup(remnant, pieces)


def _flat_regions(a: np.ndarray, d: np.ndarray, h: np.ndarray, min_disparity: float, anomaly_height_mm: float
                  ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, tuple[slice, slice]] | None:
    """The flat regions of the anomalies ``a`` (disparities ``d``, heights ``h``) that
    may be markings: ``(n, labels, stats, which, box)``, labels (and their statistics) of alike-depth regions on
    the ``box`` (of ``a``) around the flat pixels of anomalies that are mostly flat,
    ``which`` those of ``MIN_MARKING_PIXELS`` or more; None where there are none."""
    band = FLAT_HEIGHT_SHARE * anomaly_height_mm
    with np.errstate(invalid="ignore"):  # (NaN disparity and height: no depth, neither measured nor flat)
        measured = a & (d >= max(min_disparity, np.finfo(np.float32).tiny))
        flat = measured & (h < band) & (h > -band)
    n_whole, whole = cv2.connectedComponents(a.view(np.uint8), connectivity=8)  # (no statistics: half the time)
    flat_count = np.bincount(whole[flat], minlength=n_whole)
    mostly_flat = (flat_count >= MIN_MARKING_PIXELS) & (flat_count >= MIN_FLAT_SHARE * np.bincount(whole[measured], minlength=n_whole))
    mostly_flat[0] = False
    if not mostly_flat.any():
        return None
    box = bounding_slices(flat & label_lookup(mostly_flat, whole), margin=1)  # (the flat parts of those anomalies only)
    flat, whole = flat[box], whole[box]
    n, comp, stats = alike_components(flat, d[box], DEPTH_STEP)  # (the ground seen past an object's edge is apart)
    owner = np.zeros(n, np.intp)
    owner[comp[flat]] = whole[flat]  # (each flat region lies in one anomaly)
    sized = (stats[:, 4] >= MIN_MARKING_PIXELS) & mostly_flat[owner]
    sized[0] = False
    return (n, comp, stats, sized, box) if sized.any() else None
