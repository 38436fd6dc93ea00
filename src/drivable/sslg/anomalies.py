"""A record per road anomaly (beyond the paper): its pixels, box, distance and
height above the ground, and the dataset's category (Sec. III-A: small 5-15 cm,
large above 15 cm).
"""

from __future__ import annotations

import numpy as np

from ..geometry import CameraModel
from ..labels import ANOMALY_HEIGHT_MM, LARGE_ANOMALY_HEIGHT_MM, height_category
from ..masks import bounding_slices, check_mask, components_with_stats
from ..kernels import median

__all__ = ["describe_anomalies"]

HEIGHT_PERCENTILE = 95.0
"""An anomaly's height is this percentile of its pixels' heights (robust to single noisy pixels)."""


def _percentile(values: np.ndarray, q: float) -> float:
    """``np.percentile(values, q)`` (its linear method, the same number) by one
    partition, without its overhead (a frame has a few anomalies, each small).

    >>> v = np.array([3.0, 1.0, 4.0, 1.0, 5.0], np.float32)
    >>> _percentile(v, 95.0) == float(np.percentile(v, 95.0)), _percentile(v, 50.0)
    (True, 3.0)
    """
    pos = q / 100.0 * (values.size - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, values.size - 1)
    part = np.partition(values, (lo, hi) if hi > lo else lo)
    a, b = part[lo], part[hi]
    t = pos - lo
    return float(b - (b - a) * (1 - t)) if t >= 0.5 else float(a + (b - a) * t)  # (numpy's lerp, both halves)


def _record(area: int, box: list[int], heights: np.ndarray, disparities: np.ndarray, camera: CameraModel,
            anomaly_mm: float, large_mm: float) -> dict:
    ok = np.isfinite(heights) & (disparities > 0)
    record: dict = {"pixels": area, "bbox_xywh": box, "valid_depth_fraction": round(float(ok.mean()), 3)}
    if not ok.any():
        return {**record, "height_cm": None, "distance_m": None, "class": "unmeasured"}
    top = _percentile(heights[ok], HEIGHT_PERCENTILE)
    record["height_cm"] = round(top / 10.0, 1)
    record["distance_m"] = round(float(camera.fb / median(disparities[ok])) / 1000.0, 2)
    record["class"] = height_category(top, anomaly_mm=anomaly_mm, large_mm=large_mm)
    return record


def describe_anomalies(
    anomaly: np.ndarray,
    height_mm: np.ndarray,
    disparity: np.ndarray,
    camera: CameraModel,
    *,
    min_height_mm: float = ANOMALY_HEIGHT_MM,
    large_height_mm: float = LARGE_ANOMALY_HEIGHT_MM,
    min_pixels: int = 20,
) -> list[dict]:
    """One record per 8-connected anomaly of at least ``min_pixels`` pixels.

    Parameters
    ----------
    anomaly : (H, W) bool array
    height_mm : (H, W) float array
        Height above the ground (:func:`~drivable.sslg.ground.height_above_ground`), NaN where unknown.
    disparity : (H, W) float array
        Disparity (full-resolution pixels, Eq. 4), NaN or 0 where invalid.

    Returns
    -------
    list of dict
        ``id``, ``pixels``, ``bbox_xywh``, ``valid_depth_fraction``, ``height_cm``
        (the 95th percentile of its pixels' heights), ``distance_m`` and
        ``class``: ``large`` above ``large_height_mm``, ``small`` from
        ``min_height_mm``, ``low`` for an anomaly found by colour whose measured
        height is under the anomaly height, ``unmeasured`` without valid depth.

    Examples
    --------
    >>> from drivable.geometry import D415
    >>> mask = np.zeros((40, 40), bool); mask[10:20, 10:20] = True
    >>> rec, = describe_anomalies(mask, np.full((40, 40), 120.0), np.full((40, 40), 30.0), D415)
    >>> rec["class"], rec["height_cm"], rec["distance_m"], rec["pixels"]
    ('small', 12.0, 2.51, 100)
    """
    mask = check_mask(anomaly, "anomaly")
    out: list[dict] = []
    roi = bounding_slices(mask)
    if roi is None:
        return out
    y0, x0 = roi[0].start, roi[1].start
    n, comp, stats = components_with_stats(mask[roi])
    height_mm, disparity = height_mm[roi], disparity[roi]
    for k in range(1, n):
        x, y, w, h, area = (int(s) for s in stats[k])
        if area < min_pixels:
            continue
        box = (slice(y, y + h), slice(x, x + w))
        sel = comp[box] == k
        out.append(_record(area, [x + x0, y + y0, w, h], height_mm[box][sel], disparity[box][sel], camera,
                           min_height_mm, large_height_mm))
    for i, r in enumerate(out, start=1):
        r["id"] = i
    return out
