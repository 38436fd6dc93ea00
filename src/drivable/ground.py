"""The ground plane in (u, v, disparity) space, the camera pose it implies, and
metric heights above it (beyond the paper).

For a pinhole stereo camera a 3-D plane ``n . P = h`` (unit normal ``n``
pointing from the camera to the plane, ``h`` the camera's height above it)
projects to a plane in image-disparity space:
``disparity = (b / h) * (n_x U + n_y V + n_z f)`` with ``U, V`` centred pixel
coordinates.  The v-disparity line of Eq. (5) is the special case
``n = (0, cos theta, sin theta)``, ``h = m``.  So a disparity plane fitted to the
ground gives the camera's height and pitch (Eq. 5) and its roll, and the height
of any pixel above the ground follows from its disparity alone:
``height = h * (1 - d_ground / d)`` along the pixel's viewing ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .geometry import CameraModel, FrameGeometry
from .vdisparity import VDisparityLine

__all__ = [
    "GroundPlane",
    "fit_ground_plane",
    "height_above_ground",
    "describe_anomalies",
    "hysteresis",
    "bounding_slices",
]


@dataclass(frozen=True)
class GroundPlane:
    """``disparity = a * u + b * v + c`` in processing pixels (u column, v row),
    disparity in full-resolution pixels."""

    a: float
    b: float
    c: float
    residual_px: float = float("nan")
    inliers: int = 0

    @classmethod
    def from_line(cls, line: VDisparityLine) -> "GroundPlane":
        """The plane of a v-disparity line (no roll): ``disparity = slope * v + c``."""
        s = line.slope
        return cls(0.0, float(s), float(line.d1 - s * line.v1))

    def disparity(self, shape: tuple[int, int]) -> np.ndarray:
        """The ground's disparity at every pixel of an image of ``shape``."""
        h, w = shape
        u = np.arange(w, dtype=np.float32)[None, :]
        v = np.arange(h, dtype=np.float32)[:, None]
        return (np.float32(self.a) * u + np.float32(self.b) * v + np.float32(self.c)).astype(np.float32)

    def normal_and_height(self, camera: CameraModel, geometry: FrameGeometry) -> tuple[np.ndarray, float]:
        """Unit normal (camera frame: x right, y down, z forward) and camera height in mm."""
        sr, sc = geometry.scale
        cx, cy = camera.principal_point
        # u_proc = (U + cx + 0.5 - col_start) / sc - 0.5, likewise for rows.
        alpha = self.a / sc
        beta = self.b / sr
        gamma = (
            self.c
            + self.a * ((cx + 0.5 - geometry.col_start) / sc - 0.5)
            + self.b * ((cy + 0.5 - geometry.row_start) / sr - 0.5)
        )
        vec = np.array([alpha, beta, gamma / camera.focal_px])
        norm = float(np.linalg.norm(vec))
        if not np.isfinite(norm) or norm == 0:
            return np.array([np.nan, np.nan, np.nan]), float("nan")
        return vec / norm, camera.baseline_mm / norm

    def camera_pose(self, camera: CameraModel, geometry: FrameGeometry) -> dict[str, float]:
        """Camera height above the ground (m), pitch and roll (degrees), from Eq. (5).

        Pitch is positive when the camera looks down at the ground; roll is
        positive when the ground rises towards the image's right.
        """
        n, h = self.normal_and_height(camera, geometry)
        return {
            "height_m": h / 1000.0,
            "pitch_deg": float(np.degrees(np.arctan2(n[2], n[1]))),
            "roll_deg": float(np.degrees(np.arctan2(n[0], n[1]))),
        }


def fit_ground_plane(
    disparity: np.ndarray,
    candidates: np.ndarray,
    iterations: int = 4,
    min_inlier_px: float = 0.3,
    stride: int = 6,
) -> GroundPlane | None:
    """Robust least-squares fit of ``disparity = a u + b v + c`` to the candidate pixels.

    Starts from every candidate (typically the band around the v-disparity
    ground line), then refits ``iterations - 1`` times on the pixels within
    ``max(3 * sigma, min_inlier_px)`` of the current plane, with ``sigma`` the
    robust (MAD) spread of the residuals.  Every ``stride``-th pixel per axis is
    used.  Returns None when fewer than 50 candidates exist.
    """
    sub_d = disparity[::stride, ::stride]
    sub = candidates[::stride, ::stride] & np.isfinite(sub_d)
    v, u = np.nonzero(sub)
    if v.size < 50:
        return None
    d = sub_d[sub].astype(np.float64)
    A = np.stack([u * float(stride), v * float(stride), np.ones(u.size)], axis=1)
    keep = np.ones(d.size, bool)
    coef = np.zeros(3)
    sigma = float("nan")
    for _ in range(max(iterations, 1)):
        if keep.sum() < 3:
            break
        w = keep.astype(np.float64)
        Aw = A.T * w  # weighted normal equations: a 3x3 solve, no copies of the points
        try:
            coef = np.linalg.solve(Aw @ A, Aw @ d)
        except np.linalg.LinAlgError:
            return None
        res = np.abs(d - A @ coef)
        sigma = 1.4826 * float(np.median(res[keep]))
        keep = res < max(3.0 * sigma, min_inlier_px)
    return GroundPlane(float(coef[0]), float(coef[1]), float(coef[2]), sigma, int(keep.sum()) * stride * stride)


def height_above_ground(disparity: np.ndarray, ground_disparity: np.ndarray, camera_height_mm: float) -> np.ndarray:
    """Metric height (mm) of every pixel above the ground plane; NaN where depth is invalid.

    Along a viewing ray the height falls linearly from the camera's height at
    the camera to 0 where the ray meets the ground, so
    ``height = h * (1 - d_ground / d)``.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.float32(camera_height_mm) * (1.0 - ground_disparity / disparity)
    out[~(disparity > 0)] = np.nan
    return out


def bounding_slices(mask: np.ndarray, margin: int = 1) -> tuple[slice, slice] | None:
    """Row and column slices around the True pixels of ``mask`` (None if there are none)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    h, w = mask.shape
    return (
        slice(max(rows[0] - margin, 0), min(rows[-1] + 1 + margin, h)),
        slice(max(cols[0] - margin, 0), min(cols[-1] + 1 + margin, w)),
    )


def hysteresis(weak: np.ndarray, strong: np.ndarray) -> np.ndarray:
    """The 8-connected components of ``weak`` that contain a ``strong`` pixel."""
    out = np.zeros(weak.shape, bool)
    roi = bounding_slices(weak)
    if roi is None:
        return out
    w = weak[roi]
    n, comp = cv2.connectedComponents(w.astype(np.uint8), connectivity=8)
    keep = np.bincount(comp[strong[roi] & w], minlength=n) > 0
    keep[0] = False
    out[roi] = keep[comp]
    return out


def describe_anomalies(
    anomaly: np.ndarray,
    height_mm: np.ndarray,
    disparity: np.ndarray,
    camera: CameraModel,
    min_height_mm: float = 50.0,
    large_height_mm: float = 150.0,
    min_pixels: int = 20,
) -> list[dict]:
    """One record per connected anomaly: its size, distance and height above the ground.

    The height is the 95th percentile of the valid heights of its pixels (robust
    to single noisy pixels).  Classes follow the paper's dataset categories:
    ``"large"`` above ``large_height_mm``, ``"small"`` from ``min_height_mm``
    to that, and ``"low"`` for anomalies found by colour whose measured height
    is under the anomaly height; ``"unmeasured"`` when no pixel has valid depth.
    """
    out: list[dict] = []
    roi = bounding_slices(anomaly)
    if roi is None:
        return out
    y0, x0 = roi[0].start, roi[1].start
    n, comp, stats, _ = cv2.connectedComponentsWithStats(anomaly[roi].astype(np.uint8), connectivity=8)
    height_mm, disparity = height_mm[roi], disparity[roi]
    for k in range(1, n):
        x, y, w, h, area = (int(s) for s in stats[k])
        if area < min_pixels:
            continue
        sel = comp[y : y + h, x : x + w] == k
        hh = height_mm[y : y + h, x : x + w][sel]
        dd = disparity[y : y + h, x : x + w][sel]
        ok = np.isfinite(hh) & (dd > 0)
        record: dict = {"pixels": area, "bbox_xywh": [x + x0, y + y0, w, h], "valid_depth_fraction": round(float(ok.mean()), 3)}
        if ok.any():
            top = float(np.percentile(hh[ok], 95))
            record["height_cm"] = round(top / 10.0, 1)
            record["distance_m"] = round(float(camera.fb / np.median(dd[ok])) / 1000.0, 2)
            record["class"] = "large" if top > large_height_mm else "small" if top >= min_height_mm else "low"
        else:
            record.update(height_cm=None, distance_m=None)
            record["class"] = "unmeasured"
        out.append(record)
    for i, r in enumerate(out, start=1):
        r["id"] = i
    return out
