"""What bounds the drivable area is not an anomaly (default mode, beyond the paper).

GMRPD labels an anomaly where something at least 5 cm high stands *on* the
drivable area; the walls, hedges, kerbs, railings, cabinets and buildings that
*bound* it are unknown.  Both rise above the ground, so height alone cannot
tell them apart; their size on the ground can.  The raised structures in range
are grouped into connected components and each one's footprint is measured on
the ground plane (its points projected onto the plane): an object on a walkway
(a cone, a box, a bag, a step) covers well under two metres, a boundary runs
along the walkway or across it for several.  A raised structure longer than
``max_footprint_mm`` is a boundary, and so is every anomaly mostly bounded by it; a
shorter one that touches the drivable area stands on it, and is a candidate
anomaly even where no drivable area encloses it (at the far edge of the
drivable area, at the image border, rising into the background).  It stands on
it when a tenth of the pixels around it are drivable, or when half of its bottom
edge rests on drivable ground (a pole taller than the camera touches the ground
only with its foot; not where the image's side cuts it, which may be a hedge's
end), or on an object that stands (a part split off by a band of
missing depth, a box on a box).  A camera mounted high measures the ground's
height well only near it (:meth:`~drivable.geometry.DepthNoise.height_range_mm`),
while its depth reaches farther: an object standing just beyond the trusted
ground (a box whose upper part is in range by its own depth) rests on ground
that is not drivable but is ground all the same, and is believed where it is
solid (``MIN_SOLIDITY``).  The structures are grouped on blocks of 2x2
pixels (``GRID``): a boundary is metres long, an object decimetres, and the masks
are returned at full size.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import CameraModel, FrameGeometry
from ..labels import ANOMALY_HEIGHT_MM
from ..masks import bounding_slices, check_map, check_mask, touching_counts
from ..kernels import alike_components, label_lookup
from .ground import GroundPlane, footprint_lengths

__all__ = ["MAX_OBJECT_FOOTPRINT_MM", "raised_structures", "drop_boundary_anomalies"]

MAX_OBJECT_FOOTPRINT_MM = 2000.0
"""The longest footprint of a road anomaly: GMRPD's (traffic cones, boxes, bags,
bottles, bricks, fallen signs) and steps measure well under 1.5 m across."""
GRID = 2
"""The structures are grouped on blocks of ``GRID`` x ``GRID`` pixels (a quarter of
the work: the footprints are metres or decimetres; a block is raised where any of
its pixels is, so that a thin rail stays whole; drivable likewise, so that it
reaches a pole's foot)."""
MIN_STRUCTURE_PIXELS = 30
"""Raised components smaller than this (full-size pixels) are left to the anomaly stages."""
DEPTH_STEP = 0.1
"""Neighbours whose disparities differ by more than this share belong to different
surfaces (an object and the wall behind it), however close they are in the image
(a surface's own neighbours differ by its slant and by noise: the D415's 0.25 px
is 1-2.5 % of a disparity of 10-25 at 640x480)."""
BORDER_FOOTPRINT_MM = 1000.0
"""A structure leaving the view (at the image's top or sides, or at the edge of the
depth sensor's own field of view) is seen only in part: one more than a metre
long there is a boundary too (a wall entering the view)."""
VIEW_EDGE_SHARE = 0.1
"""A structure leaves the depth sensor's view when at least this share of the
pixels around it lie outside it."""
MIN_GROUND_CONTACT = 0.1
"""A raised object stands on the drivable area when at least this share of the
pixels around it is drivable..."""
MIN_BOUNDARY_CONTACT = 0.1
"""An anomaly belongs to a boundary when at least this share of the pixels around it
is boundary (as an object stands on the drivable area by the same share of drivable)."""
MIN_BASE_CONTACT = 0.5
"""...or when at least this share of its bottom edge rests on drivable ground (or on
an object that stands): a tall thin object (a pole, a lamp post, a person) touches
the ground only with its foot, a small share of the pixels around it."""
BASE_REACH_PX = 8
"""How far below an object's bottom edge its ground is looked for (full-size rows): a
band of missing depth at its foot or across it (a dropout that splits a pole in
two) is a few rows high; 8 rows are 2.5 cm at 3 m for GMRPD's D415 at 640x480."""
_REACH = BASE_REACH_PX // GRID  # (the same on the grid)
MIN_SOLIDITY = 0.3
"""An object resting only on the ground beyond the trusted range fills at least this
share of its box (a box, a bag, a cone: half or more; the pieces of a railing or a
fence, seen through and split by depth steps, a small share: what stands beyond the
drivable area is believed only where it is solid)."""


def _surface_components(raised: np.ndarray, disparity: np.ndarray, roi: tuple[slice, slice] | None = None
                        ) -> tuple[int, np.ndarray, np.ndarray]:
    """The 8-connected components of ``raised`` in which neighbours join only where
    their disparities are alike (``DEPTH_STEP``, :func:`~drivable.kernels.alike_components`),
    as :func:`~drivable.masks.components_with_stats` returns them: an object and the
    wall behind it part, a thin post stays whole (every pixel of it lies at a depth
    step to what is seen beside it, and none is dropped).  Only ``roi`` is labelled,
    where given (the box around the raised pixels)."""
    if roi is None:
        return alike_components(raised, disparity, DEPTH_STEP)
    n, comp, stats = alike_components(raised[roi], disparity[roi], DEPTH_STEP)
    whole = np.zeros(raised.shape, np.int32)
    whole[roi] = comp
    stats[1:, 0] += roi[1].start or 0
    stats[1:, 1] += roi[0].start or 0
    return n, whole, stats


def raised_structures(
    height_mm: np.ndarray,
    disparity: np.ndarray,
    drivable: np.ndarray,
    plane: GroundPlane,
    camera: CameraModel,
    geometry: FrameGeometry,
    *,
    min_disparity: float = 0.0,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    max_footprint_mm: float = MAX_OBJECT_FOOTPRINT_MM,
    support_min_disparity: float | None = None,
    region: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The raised structures (``anomaly_height_mm`` or more above the ground) split
    by their footprint on the ground; only the parts of objects in range by
    their own depth (disparity at least ``min_disparity``) are returned as objects.

    With ``support_min_disparity`` below it, the ground out to that disparity carries
    objects too: a solid one resting on it stands (:func:`_ground_beyond`).  With
    ``region`` (the drivable area and the holes it encloses), a long structure that
    touches only the region bounds it too.

    Returns
    -------
    boundary : (H, W) bool array
        Structures longer than ``max_footprint_mm``: the boundaries of the drivable area.
    objects : (H, W) bool array
        Shorter ones that stand on the drivable area (at least
        ``MIN_GROUND_CONTACT`` of the pixels around them drivable).

    Examples
    --------
    A camera 400 mm above flat ground, a wall running 4 m along the left and a
    20 cm box on the right: the wall is a boundary, the box is not.

    >>> from drivable.geometry import CameraModel, CameraPose, DepthNoise, whole_frame_geometry, disparity_camera
    >>> from drivable.synth.boxes import Box, render_boxes; from drivable.sslg import generate_label, params_for_mode
    >>> cam = CameraModel(fx=500.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"))
    >>> s = render_boxes(CameraPose(0.4, 8.0), (Box(-1.2, 3.0, 0.2, 4.0, 1.0), Box(0.5, 2.5, 0.3, 0.3, 0.2)), camera=cam)
    >>> r = generate_label(s["rgb"], s["depth_mm"], params_for_mode("default"), cam, whole_frame_geometry(640, 480))
    >>> g = whole_frame_geometry(640, 480)
    >>> b, o = raised_structures(r.height_mm, r.frame.disparity, r.drivable, r.plane, disparity_camera(cam, g), g)
    >>> bool(b[s["object_id"] == 1].mean() > 0.9), bool(b[s["object_id"] == 2].any()), bool(o[s["object_id"] == 2].mean() > 0.5)
    (True, False, True)
    """
    shape = check_mask(drivable, "drivable").shape
    check_map(height_mm, "height", shape)
    with np.errstate(invalid="ignore"):  # (beyond the range too: a wall runs on out of it)
        raised_full = (height_mm >= anomaly_height_mm) & ~drivable
    raised, drivable_g, disparity_g = _pooled(raised_full), _pooled(drivable), _pooled(disparity)  # (disparity: the nearest)
    roi = bounding_slices(raised, margin=1)
    n, comp, stats = _surface_components(raised, disparity_g, roi) if roi is not None else (0, None, None)
    if n <= 1:
        return np.zeros(shape, bool), np.zeros(shape, bool)
    beyond = _ground_beyond(height_mm, disparity, drivable, support_min_disparity, min_disparity, anomaly_height_mm)
    long, standing = _split_by_footprint(comp, n, stats, disparity_g, drivable_g, lambda which: footprint_lengths(
        comp, n, stats, disparity_g, plane, camera, geometry, which, pixel_step=GRID), max_footprint_mm, beyond,
        None if region is None else _pooled(region), lambda: plane.disparity(shape, GRID) > 0)
    return _structure_masks(comp, stats, long, standing, raised_full, disparity, min_disparity)


def _ground_beyond(height_mm: np.ndarray, disparity: np.ndarray, drivable: np.ndarray, lo: float | None, hi: float,
                   anomaly_height_mm: float) -> np.ndarray | None:
    """The ``GRID`` map of the ground beyond the trusted range (disparity from ``lo``,
    the camera's depth range, to ``hi``, where heights are trusted), within
    ``anomaly_height_mm`` of the ground; None where there is no such band.  A camera
    mounted high measures heights well only near it, while its depth reaches farther."""
    if lo is None or not lo < hi:
        return None
    with np.errstate(invalid="ignore"):
        return _pooled((disparity < hi) & (disparity >= lo) & (np.abs(height_mm) < anomaly_height_mm) & ~drivable)


def _structure_masks(comp: np.ndarray, stats: np.ndarray, long: np.ndarray, standing: np.ndarray, raised_full: np.ndarray,
                     disparity: np.ndarray, min_disparity: float) -> tuple[np.ndarray, np.ndarray]:
    """The boundaries and the objects (with their outline, in range by their own
    depth) back at full size, on the raised pixels."""
    with np.errstate(invalid="ignore"):
        near = disparity >= min_disparity
    boundary = _component_masks(comp, stats, long)
    objects = cv2.dilate(_component_masks(comp, stats, standing).view(np.uint8), np.ones((3, 3), np.uint8)).view(bool) & ~boundary
    both = _full_size(boundary.view(np.uint8) | (objects.view(np.uint8) << 1), raised_full.shape)  # (one resize for the two masks)
    return (both & 1).view(bool) & raised_full, (both >> 1).view(bool) & raised_full & near


def _pooled(image: np.ndarray) -> np.ndarray:
    """The ``GRID`` map of a mask (any pixel of each block) or of a disparity map (its
    largest valid value, NaN where none is): a rail one pixel thin stays whole, and
    the drivable area reaches a pole's foot."""
    h, w = image.shape
    if image.dtype == bool and GRID == 2 and h % 2 == 0 and w % 2 == 0 and image.flags.c_contiguous:
        pairs = image.view(np.uint16)  # (a block's any: two pixels of a row as one 16-bit word, two rows or'ed)
        return (pairs[0::2] | pairs[1::2]) != 0
    if image.dtype == bool:  # (a block's any: OpenCV's maximum over the block at its corner, then every GRID-th pixel)
        block = cv2.dilate(image.view(np.uint8), np.ones((GRID, GRID), np.uint8), anchor=(0, 0),
                           borderType=cv2.BORDER_CONSTANT, borderValue=0)
        return np.ascontiguousarray(block[::GRID, ::GRID]).view(bool)
    pad = (-h) % GRID, (-w) % GRID
    if any(pad):
        image = np.pad(image, ((0, pad[0]), (0, pad[1])), constant_values=np.nan)
    rows = image.reshape(image.shape[0] // GRID, GRID, image.shape[1])  # (the rows of a block, then its columns)
    out = rows[:, 0].copy()
    for k in range(1, GRID):
        np.fmax(out, rows[:, k], out=out)  # (fmax: NaN only where all are)
    cols = out.reshape(out.shape[0], out.shape[1] // GRID, GRID)
    out = cols[..., 0].copy()
    for k in range(1, GRID):
        np.fmax(out, cols[..., k], out=out)
    return out


def _full_size(grid: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A uint8 or boolean map on the ``GRID`` map back at full size (each grid pixel its block)."""
    src = grid.view(np.uint8) if grid.dtype == bool else grid
    if GRID == 2 and src.dtype == np.uint8:  # (each byte twice as one 16-bit word, each row twice: a third of a resize's time)
        words = np.empty((src.shape[0], 2, src.shape[1]), np.uint16)
        np.multiply(src, np.uint16(257), out=words[:, 0])
        words[:, 1] = words[:, 0]
        up = words.view(np.uint8).reshape(2 * src.shape[0], 2 * src.shape[1])[: shape[0], : shape[1]]
        return up.view(bool) if grid.dtype == bool else up
    up = cv2.resize(src, (grid.shape[1] * GRID, grid.shape[0] * GRID), interpolation=cv2.INTER_NEAREST)[: shape[0], : shape[1]]
    return up.view(bool) if grid.dtype == bool else up


def _split_by_footprint(comp, n, stats, disparity, drivable, footprints, max_footprint_mm: float,
                        beyond: np.ndarray | None = None, region: np.ndarray | None = None,
                        below_horizon=None) -> tuple[np.ndarray, np.ndarray]:
    """Per component: long (a boundary) and standing (an object on the drivable area,
    or, solid, on the ground ``beyond`` it).  A structure that touches only the
    ``region`` the drivable area encloses (a kerb behind a band of unknown pixels,
    cut off where the trusted range ends) bounds it when long, and stands nowhere.
    ``below_horizon`` (a function giving the map of where the ground plane is in
    view) tells the view's edge from what lies behind a low structure
    (:func:`_leaving_view`)."""
    sized = stats[:, cv2.CC_STAT_AREA] * GRID**2 >= MIN_STRUCTURE_PIXELS
    sized[0] = False
    contact, around = touching_counts(comp, n, drivable, np.ones(comp.shape, bool))
    big = sized & (contact > 0)  # (what does not touch the drivable area neither bounds it nor stands on it...)
    if beyond is not None:
        big |= sized & (touching_counts(comp, n, beyond, beyond)[0] > 0)
    enclosed = sized & ~big & (touching_counts(comp, n, region, region)[0] > 0) if region is not None else np.zeros(n, bool)
    footprint = footprints(big | enclosed)
    at_border = _leaving_view(comp, n, stats, disparity, big & (footprint > BORDER_FOOTPRINT_MM) & (footprint <= max_footprint_mm),
                              below_horizon)
    long = (big | enclosed) & (footprint > max_footprint_mm)
    long |= big & at_border & (footprint > BORDER_FOOTPRINT_MM)
    standing = big & ~long & (contact >= MIN_GROUND_CONTACT * np.maximum(around, 1))
    at_side = (stats[:, 0] == 0) | (stats[:, 0] + stats[:, 2] == comp.shape[1])  # (its foot proves nothing: a hedge's end)
    standing |= _resting_on(comp, n, big & ~long & ~standing & ~at_side, drivable, np.zeros(n, bool))
    if beyond is not None:
        solid = stats[:, cv2.CC_STAT_AREA] >= MIN_SOLIDITY * stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT]
        standing |= _resting_on(comp, n, big & ~long & ~standing & ~at_side & solid, drivable | beyond, np.zeros(n, bool))
    on_top = _just_above(stats, sized & ~big, standing)  # (...unless it rests on what stands: stacked, or split by a dropout)
    if on_top.any():
        on_top = _resting_on(comp, n, on_top, drivable, standing)
        standing |= on_top & (footprints(on_top) <= max_footprint_mm)
    return long, standing


def _just_above(stats: np.ndarray, which: np.ndarray, standing: np.ndarray) -> np.ndarray:
    """Of the components ``which`` selects, those whose box ends within
    ``BASE_REACH_PX`` rows of the top of a standing component's box, over it."""
    cand, base = np.flatnonzero(which), np.flatnonzero(standing)
    if cand.size == 0 or base.size == 0:
        return np.zeros(len(stats), bool)
    x, y, w, h = (stats[:, i].astype(np.int64) for i in range(4))
    c, b = cand[:, None], base[None, :]
    over = (x[c] < x[b] + w[b]) & (x[b] < x[c] + w[c])
    gap = y[b] - (y[c] + h[c] - 1)
    out = np.zeros(len(stats), bool)
    out[cand] = np.any(over & (gap >= -_REACH) & (gap <= _REACH), axis=1)
    return out


def _resting_on(comp: np.ndarray, n: int, which: np.ndarray, support: np.ndarray, support_components: np.ndarray) -> np.ndarray:
    """Of the components ``which`` selects, those at least ``MIN_BASE_CONTACT`` of
    whose bottom edge (their lowest pixel in each column) has ``support`` or a
    pixel of a ``support_components`` component within ``BASE_REACH_PX`` rows below."""
    if not which.any():
        return which.copy()
    h, w = comp.shape
    at = np.flatnonzero(which[comp])  # (row-major: a column's lowest pixel comes last)
    key = comp.ravel()[at].astype(np.int64) * w + at % w
    _, last = np.unique(key[::-1], return_index=True)
    lowest = at[at.size - 1 - last]
    rows, cols = np.divmod(lowest, w)
    owner = comp[rows, cols]
    below = np.zeros(lowest.size, bool)
    for k in range(1, _REACH + 1):
        r = np.minimum(rows + k, h - 1)
        other = comp[r, cols]
        below |= (rows + k < h) & (other != owner) & (support[r, cols] | support_components[other])
    edge = np.bincount(owner, minlength=n)
    resting = np.bincount(owner, weights=below, minlength=n)
    return which & (resting >= MIN_BASE_CONTACT * np.maximum(edge, 1))


def _leaving_view(comp: np.ndarray, n: int, stats: np.ndarray, disparity: np.ndarray, unsure: np.ndarray,
                  below_horizon=None) -> np.ndarray:
    """Components that leave the view: at the image's top or sides, or (of the
    ``unsure`` ones) cut off by the edge of the depth sensor's own view.  Over the
    top edge of a structure, where the ground plane is in view (``below_horizon()``,
    a map of it), a pixel without depth is what lies behind it (the ground past the
    camera's range, seen over a box at the end of a walkway), not the edge of the
    view: a structure lower than the camera is seen up to its top.  (Over a wall
    rising above the horizon, cut by a time-of-flight camera's round view, it is the
    edge.)"""
    at_border = (stats[:, 0] == 0) | (stats[:, 1] == 0) | (stats[:, 0] + stats[:, 2] == comp.shape[1])
    unsure = unsure & ~at_border
    if unsure.any():  # (a time-of-flight camera's round view, a stereo camera's left band)
        outside = _outside_view(disparity)
        if below_horizon is not None:
            outside &= ~(_over_tops(comp) & below_horizon())
        outside, around = touching_counts(comp, n, outside, np.ones(comp.shape, bool))
        at_border |= unsure & (outside >= VIEW_EDGE_SHARE * np.maximum(around, 1))
    return at_border


def _over_tops(comp: np.ndarray) -> np.ndarray:
    """The pixels right over a component's pixel, not of one themselves: the part of
    the components' outer rings along their top edges."""
    labelled = comp > 0
    over = np.zeros(comp.shape, bool)
    over[:-1] = labelled[1:]
    return over & ~labelled


def _outside_view(disparity: np.ndarray) -> np.ndarray:
    """Pixels outside the depth sensor's view: the invalid ones connected to the
    image's border (the corners a time-of-flight camera does not see, the band a
    stereo camera's left image alone sees, what is beyond its range)."""
    invalid = ~np.isfinite(disparity)
    n, lab = cv2.connectedComponents(invalid.view(np.uint8), connectivity=4)
    on_border = np.zeros(n, bool)
    for edge in (lab[0], lab[-1], lab[:, 0], lab[:, -1]):
        on_border[edge] = True
    on_border[0] = False
    return label_lookup(on_border, lab)


def _component_masks(comp: np.ndarray, stats: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """The pixels of the components ``keep`` selects, filled box by box."""
    out = np.zeros(comp.shape, bool)
    for k in np.flatnonzero(keep):
        x, y, w, h = (int(v) for v in stats[k, :4])
        out[y : y + h, x : x + w] |= comp[y : y + h, x : x + w] == k
    return out


def drop_boundary_anomalies(anomaly: np.ndarray, boundary: np.ndarray, disparity: np.ndarray | None = None) -> np.ndarray:
    """The anomaly mask without its 8-connected components that belong to a
    boundary: at least ``MIN_BOUNDARY_CONTACT`` of the pixels around them are
    boundary (the foot of a wall, a strip along a hedge).  An object that a
    boundary's corner merely touches stays.  With ``disparity``, a boundary pixel
    clearly behind the component (its disparity under the component's median by
    more than ``DEPTH_STEP``) does not count: an object standing in front of a wall
    or a hedge, with the wall seen around it, is no part of the wall (at a
    coarser processing size than 640x480 the two often touch in the image).

    Examples
    --------
    A box at disparity 30 in front of a wall at 20 that is seen all around it:

    >>> wall = np.zeros((40, 40), bool); wall[:30, :] = True; box = np.zeros_like(wall); box[10:30, 15:25] = True
    >>> wall &= ~box; d = np.where(box, 30.0, 20.0).astype(np.float32)
    >>> bool(drop_boundary_anomalies(box, wall).any()), bool(drop_boundary_anomalies(box, wall, d)[box].all())
    (False, True)
    """
    anomaly = check_mask(anomaly, "anomaly")
    if not boundary.any() or not anomaly.any():
        return anomaly
    roi = bounding_slices(anomaly, margin=1)  # (anomalies are small: work around them only)
    a = anomaly[roi]
    n, comp = cv2.connectedComponents(a.view(np.uint8), connectivity=8)
    lining, everything = boundary[roi], np.ones(a.shape, bool)
    on_boundary, around = touching_counts(comp, n, lining, everything)
    belongs = on_boundary >= MIN_BOUNDARY_CONTACT * np.maximum(around, 1)
    belongs[0] = False
    if disparity is not None and belongs.any():  # (the depth can only keep more: asked only where the image drops some)
        box = bounding_slices(label_lookup(belongs, comp), margin=2)  # (their rings and the rings' neighbours)
        c, d = comp[box], check_map(disparity, "disparity", anomaly.shape)[roi][box]
        medians = _component_medians(np.where(belongs[c], c, 0), n, d)
        ring = cv2.dilate(c.astype(np.uint16 if n < 65536 else np.float32), np.ones((3, 3), np.uint8)).astype(np.intp)
        with np.errstate(invalid="ignore"):  # (NaN: no depth, or not a ring of theirs: not behind)
            behind = d < (1.0 - DEPTH_STEP) * medians[ring]
        in_front, _ = touching_counts(c, n, lining[box] & ~behind, everything[box])
        belongs &= in_front >= MIN_BOUNDARY_CONTACT * np.maximum(around, 1)
    stays = ~belongs
    stays[0] = False  # (what is not an anomaly)
    out = anomaly.copy()
    out[roi] = label_lookup(stays, comp)
    return out


def _component_medians(comp: np.ndarray, n: int, values: np.ndarray) -> np.ndarray:
    """The median of the finite ``values`` of each labelled component (index 0 and
    a component without any: NaN)."""
    inside = (comp > 0) & np.isfinite(values)
    labels, v = comp[inside], values[inside].astype(np.float64)
    order = np.lexsort((v, labels))
    labels, v = labels[order], v[order]
    counts = np.bincount(labels, minlength=n)
    starts = np.cumsum(counts) - counts
    out = np.full(n, np.nan)
    has = counts > 0
    lo, hi = starts[has] + (counts[has] - 1) // 2, starts[has] + counts[has] // 2
    out[has] = (v[lo] + v[hi]) / 2
    return out
