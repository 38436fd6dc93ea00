"""Operations on binary masks: bounding boxes, connected components, hysteresis,
hole filling.  Plain functions of boolean arrays, used by the label generator's
stages and by the anomaly records.

Examples
--------
>>> m = np.zeros((5, 5), bool); m[1:4, 1:4] = True; m[2, 2] = False
>>> int(fill_holes(m).sum()), int(m.sum())
(9, 8)
>>> bounding_slices(m, margin=0)
(slice(1, 4, None), slice(1, 4, None))
"""

from __future__ import annotations

import cv2
import numpy as np

from .kernels import label_lookup, ring_counts

__all__ = ["check_mask", "check_map", "bounding_slices", "fill_holes", "holes_of", "hysteresis", "touching_counts", "components_with_stats"]


def check_mask(mask: np.ndarray, name: str = "mask", shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``mask`` as a boolean 2-D array; a clear ``ValueError`` for anything else."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array, got shape {mask.shape}")
    if shape is not None and mask.shape != tuple(shape):
        raise ValueError(f"{name} has shape {mask.shape}, expected {tuple(shape)}")
    return mask if mask.dtype == bool else mask.astype(bool)


def check_map(values: np.ndarray, name: str = "map", shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``values`` as a 2-D numeric array (of ``shape`` when given); a clear ``ValueError`` otherwise.

    Examples
    --------
    >>> check_map(np.zeros((2, 3)), "disparity", (3, 2))
    Traceback (most recent call last):
    ...
    ValueError: disparity has shape (2, 3), expected (3, 2)
    """
    values = np.asarray(values)
    if values.ndim != 2 or values.dtype.kind not in "biufc":  # (bool or numeric: np.issubdtype costs ten times more)
        raise ValueError(f"{name} must be a 2-D numeric array, got {values.dtype} of shape {values.shape}")
    if shape is not None and values.shape != tuple(shape):
        raise ValueError(f"{name} has shape {values.shape}, expected {tuple(shape)}")
    return values


def bounding_slices(mask: np.ndarray, margin: int = 1) -> tuple[slice, slice] | None:
    """Row and column slices around the True pixels of ``mask``, widened by
    ``margin`` and clipped to the image; None when there are none.

    Examples
    --------
    >>> m = np.zeros((4, 6), bool); m[2, 3] = True
    >>> bounding_slices(m)
    (slice(1, 4, None), slice(2, 5, None))
    >>> bounding_slices(np.zeros((3, 3), bool)) is None
    True
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    h, w = mask.shape
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
    return slice(max(r0 - margin, 0), min(r1 + 1 + margin, h)), slice(max(c0 - margin, 0), min(c1 + 1 + margin, w))


def _flooded(mask: np.ndarray) -> np.ndarray:
    """``mask`` as uint8 with the False pixels 4-connected to the image border set to 2."""
    flood = cv2.copyMakeBorder(check_mask(mask).view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    cv2.floodFill(flood, None, (0, 0), 2, flags=4)
    return flood[1:-1, 1:-1]


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """MATLAB ``imfill(mask, 'holes')``: every False region not 4-connected to the
    image border becomes True."""
    return _flooded(mask) != 2


def holes_of(mask: np.ndarray) -> np.ndarray:
    """The holes of ``mask``: its False pixels not 4-connected to the image border
    (``fill_holes(mask) & ~mask`` in one comparison).

    >>> m = np.ones((4, 4), bool); m[1, 1] = False; m[0, 3] = False
    >>> np.argwhere(holes_of(m)).tolist()
    [[1, 1]]
    """
    return _flooded(mask) == 0


def hysteresis(weak: np.ndarray, strong: np.ndarray) -> np.ndarray:
    """The 8-connected components of ``weak`` that hold at least one ``strong`` pixel.

    Examples
    --------
    >>> weak = np.array([[1, 1, 0, 1]], bool); strong = np.array([[0, 1, 0, 0]], bool)
    >>> hysteresis(weak, strong).astype(int).tolist()
    [[1, 1, 0, 0]]
    """
    weak = check_mask(weak, "weak")
    strong = check_mask(strong, "strong", weak.shape)
    out = np.zeros(weak.shape, bool)
    roi = bounding_slices(weak)
    if roi is None:
        return out
    w = weak[roi]
    n, comp = cv2.connectedComponents(w.view(np.uint8), connectivity=8)
    keep = np.bincount(comp[strong[roi] & w], minlength=n) > 0
    keep[0] = False
    out[roi] = label_lookup(keep, comp)
    return out


def components_with_stats(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """8-connected components of a boolean mask: ``(n, labels int32, stats)`` as
    ``cv2.connectedComponentsWithStats`` returns them (``stats[k]`` = x, y, width,
    height, area; label 0 the background), by Grana's block-based algorithm, which
    gathers the statistics two to three times faster than OpenCV's default here.

    >>> n, labels, stats = components_with_stats(np.array([[1, 0, 1], [1, 0, 0]], bool))
    >>> n, stats[1:, 4].tolist()
    (3, [2, 1])
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        check_mask(mask).view(np.uint8), 8, cv2.CV_32S, cv2.CCL_GRANA
    )
    return n, labels, stats


def touching_counts(components: np.ndarray, n: int, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each labelled component (1..n-1 of ``components``, 0 = background),
    the number of pixels of the masks ``first`` and ``second`` on its 8-connected
    outer ring (a ring pixel belongs to the largest label next to it).

    Returns one float64 array of length ``n`` per mask (index 0 unused)."""
    label_type = np.uint16 if n < 65536 else np.float32
    ring = cv2.dilate(components.astype(label_type), np.ones((3, 3), np.uint8))  # (each pixel: the largest label next to it)
    return ring_counts(ring, components, n, first, second)
