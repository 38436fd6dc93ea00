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

import functools

from dataclasses import dataclass

import numpy as np

from ..geometry import CameraModel, FrameGeometry
from ..masks import check_map
from ..kernels import profile_walk, robust_plane_fit
from .lines import VDisparityLine

__all__ = [
    "GroundPlane",
    "fit_ground_plane",
    "ransac_ground_plane",
    "plane_support",
    "refine_metric",
    "height_above_ground",
    "ground_coordinates",
    "footprint_lengths",
    "ground_points",
    "run_extents",
    "trusted_min_disparity",
    "ground_profile",
]

FIT_STRIDE = 6
"""The plane fits read every sixth pixel per axis (some 8500 of a 640x480 frame)."""
MIN_PLANE_POINTS = 50
"""Fewer candidate pixels than this (after subsampling) fit no plane."""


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

    def disparity(self, shape: tuple[int, int], step: int = 1) -> np.ndarray:
        """The ground's disparity at every pixel of an image of ``shape`` (every
        ``step``-th pixel per axis: ``disparity(shape)[::step, ::step]``)."""
        h, w = shape
        along = np.float32(self.a) * np.arange(0, w, step, dtype=np.float32) + np.float32(self.c)
        down = np.float32(self.b) * np.arange(0, h, step, dtype=np.float32)
        return along[None, :] + down[:, None]  # (one pass over the image)

    def normal_and_height(self, camera: CameraModel, geometry: FrameGeometry) -> tuple[np.ndarray, float]:
        """Unit normal (camera frame: x right, y down, z forward) and camera height in mm."""
        n, h = _normal_and_height(self.a, self.b, self.c, camera, geometry)
        return np.array(n), h

    def camera_pose(self, camera: CameraModel, geometry: FrameGeometry) -> dict[str, float]:
        """Camera height above the ground (m), pitch and roll (degrees), from Eq. (5).

        Pitch is positive when the camera looks down at the ground; roll is
        positive when the ground rises towards the image's right (the angles of
        :func:`~drivable.geometry.camera_rotation`: the ground's normal in the
        camera frame is ``(sin r cos t, cos r cos t, sin t)``).
        """
        n, h = self.normal_and_height(camera, geometry)
        return {
            "height_m": h / 1000.0,
            "pitch_deg": float(np.degrees(np.arcsin(np.clip(n[2], -1.0, 1.0)))),
            "roll_deg": float(np.degrees(np.arctan2(n[0], n[1]))),
        }


def fit_ground_plane(
    disparity: np.ndarray,
    candidates: np.ndarray,
    *,
    iterations: int = 4,
    min_inlier_px: float = 0.3,
    stride: int = FIT_STRIDE,
) -> GroundPlane | None:
    """Robust least-squares fit of ``disparity = a u + b v + c`` to the candidate pixels.

    Starts from every candidate (typically the band around the v-disparity
    ground line), then refits ``iterations - 1`` times on the pixels within
    ``max(3 * sigma, min_inlier_px)`` of the current plane, with ``sigma`` the
    robust (MAD) spread of the residuals.  Every ``stride``-th pixel per axis is
    used.  Returns None when fewer than ``MIN_PLANE_POINTS`` candidates exist.

    Examples
    --------
    >>> v, u = np.mgrid[0:120, 0:160].astype(np.float32)
    >>> plane = fit_ground_plane(0.01 * u + 0.2 * v + 3.0, np.ones((120, 160), bool))
    >>> round(plane.a, 4), round(plane.b, 4), round(plane.c, 4)
    (0.01, 0.2, 3.0)
    """
    check_map(candidates, "candidates", check_map(disparity, "disparity").shape)
    sub_d = disparity[::stride, ::stride]
    sub = candidates[::stride, ::stride] & np.isfinite(sub_d)
    v, u = np.nonzero(sub)
    if v.size < MIN_PLANE_POINTS:
        return None
    fit = robust_plane_fit(u * float(stride), v * float(stride), sub_d[sub], iterations=iterations, min_inlier=min_inlier_px)
    if fit is None:
        return None
    (a, b, c), sigma, inliers = fit
    return GroundPlane(float(a), float(b), float(c), sigma, inliers * stride * stride)


def height_above_ground(disparity: np.ndarray, ground_disparity: np.ndarray, camera_height_mm: float) -> np.ndarray:
    """Metric height (mm) of every pixel above the ground plane; NaN where depth is invalid.

    Along a viewing ray the height falls linearly from the camera's height at
    the camera to 0 where the ray meets the ground, so
    ``height = h * (1 - d_ground / d)`` (from Eq. 4: disparity is inversely
    proportional to the distance along the ray).

    Examples
    --------
    A camera 400 mm up; a point at twice the ground's disparity is halfway up:

    >>> height_above_ground(np.array([[20.0, 10.0, np.nan]]), np.full((1, 3), 10.0), 400.0).tolist()
    [[200.0, 0.0, nan]]
    """
    check_map(ground_disparity, "ground disparity", check_map(disparity, "disparity").shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.float32(camera_height_mm) * (1.0 - ground_disparity / disparity)
    out[~(disparity > 0)] = np.nan
    return out


def ground_coordinates(disparity: np.ndarray, rows: np.ndarray, cols: np.ndarray, plane: GroundPlane,
                       camera: CameraModel, geometry: FrameGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Two orthogonal coordinates (mm) on the ground plane of the processing pixels
    ``rows, cols`` with disparities ``disparity``: their 3-D points (Eq. 4)
    projected onto the plane."""
    n, _ = plane.normal_and_height(camera, geometry)
    sr, sc = geometry.scale
    cx, cy = camera.principal_point
    z = camera.fb / disparity.astype(np.float64)
    x = ((cols + 0.5) * sc - 0.5 + geometry.col_start - cx) * z / camera.fx
    y = ((rows + 0.5) * sr - 0.5 + geometry.row_start - cy) * z / camera.fy_px
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    e1 /= np.linalg.norm(e1)
    e2 = np.array([n[1] * e1[2] - n[2] * e1[1], n[2] * e1[0] - n[0] * e1[2], n[0] * e1[1] - n[1] * e1[0]])  # (n x e1: np.cross costs more)
    return x * e1[0] + y * e1[1] + z * e1[2], x * e2[0] + y * e2[1] + z * e2[2]


def footprint_lengths(components: np.ndarray, n: int, stats: np.ndarray, disparity: np.ndarray, plane: GroundPlane,
                      camera: CameraModel, geometry: FrameGeometry, which: np.ndarray, pixel_step: int = 1) -> np.ndarray:
    """The length (mm) of the footprint on the ground of every labelled component
    that ``which`` selects (0 for the others): how far apart its ends are, its
    pixels' points (:func:`ground_coordinates`) on the ground plane.  ``components``
    and ``stats`` as :func:`~drivable.masks.components_with_stats` gives them, on a
    map of every ``pixel_step``-th processing pixel (a pooled map), with the
    disparities ``disparity`` of that map; only the box around the selected
    components is read.

    Examples
    --------
    A ground seen by GMRPD's camera: a speck (component 1, first in scan order) has
    no length, a band across the view 600 pixels wide is 1.6 m long.

    >>> from drivable.geometry import D415, GMRPD_GEOMETRY
    >>> from drivable.masks import components_with_stats
    >>> plane = GroundPlane(0.0, 0.15, -30.0)
    >>> m = np.zeros((480, 640), bool); m[400, 20:620] = True; m[300, 300:303] = True
    >>> n, comp, stats = components_with_stats(m)
    >>> d = np.where(m, plane.disparity(m.shape), np.nan).astype(np.float32)
    >>> [round(float(v) / 1000, 1) for v in footprint_lengths(comp, n, stats, d, plane, D415, GMRPD_GEOMETRY, np.array([False, True, True]))]
    [0.0, 0.0, 1.6]
    """
    out = np.zeros(n)
    if not which.any():
        return out
    labels, starts, a, b, _ = ground_points(components, stats, disparity, plane, camera, geometry, which, pixel_step)
    out[labels[starts]] = run_extents(starts, a, b)
    return out


def run_extents(starts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How far apart the ends of each run of points (``a``, ``b``; runs from ``starts``)
    are: the diagonal of its box in the two ground coordinates (mm)."""
    return np.hypot(np.maximum.reduceat(a, starts) - np.minimum.reduceat(a, starts),
                    np.maximum.reduceat(b, starts) - np.minimum.reduceat(b, starts))


def ground_points(components: np.ndarray, stats: np.ndarray, disparity: np.ndarray, plane: GroundPlane, camera: CameraModel,
                  geometry: FrameGeometry, which: np.ndarray, pixel_step: int = 1, origin: tuple[int, int] = (0, 0)
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The points on the ground plane (:func:`ground_coordinates`) of the pixels of the
    components ``which`` selects (at least one), as :func:`footprint_lengths` takes
    them (``origin``: the pixel of the whole map that is pixel (0, 0) of a crop of it
    around the components), grouped by component: ``(labels, starts, a, b, d)``, the pixels' labels in
    increasing order, where each component's run starts, the two coordinates (mm)
    and the pixels' disparities."""
    box = stats[which]
    r0, c0 = int(box[:, 1].min()), int(box[:, 0].min())
    r1, c1 = int((box[:, 1] + box[:, 3]).max()), int((box[:, 0] + box[:, 2]).max())
    comp, disparity = components[r0:r1, c0:c1], disparity[r0:r1, c0:c1]
    at = np.flatnonzero(which[comp])
    labels = comp.ravel()[at].astype(np.intp)
    order = np.argsort(labels, kind="stable")
    at, labels = at[order], labels[order]
    rows, cols = np.divmod(at, comp.shape[1])
    rows, cols = (rows + r0 + origin[0]) * pixel_step, (cols + c0 + origin[1]) * pixel_step
    d = disparity.ravel()[at]
    a, b = ground_coordinates(d, rows, cols, plane, camera, geometry)
    return labels, np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]]), a, b, d


PROFILE_BIN_MM = 200.0
"""Depth bins of the ground profile."""
PROFILE_MAX_SLOPE_DEG = 6.0
"""The steepest bend of the ground the profile follows (wheelchair ramps rise at most
1:12, 4.8 deg); a steeper rise is an obstacle, not ground."""
PROFILE_TOLERANCE_MM = 5.0
PROFILE_BAND_MM = 100.0
"""Pixels within this height of the plane are ground candidates of the profile."""
_KEY_UNITS = 64  # (the profile's heights are sorted in 1/64 mm)
PROFILE_MIN_PIXELS = 200
"""Fewest ground candidates a depth bin needs, in full-size pixels (a map subsampled
by ``k`` per axis needs ``1/k**2`` of them)."""


def ground_profile(
    height_mm: np.ndarray,
    depth_mm: np.ndarray,
    *,
    max_depth_mm: float,
    bin_mm: float = PROFILE_BIN_MM,
    max_slope_deg: float = PROFILE_MAX_SLOPE_DEG,
    min_pixels: int = PROFILE_MIN_PIXELS,
) -> tuple[np.ndarray, np.ndarray]:
    """The ground's height above the fitted plane as a function of depth: a
    ground that bends along the view (a ramp, a slope break: the road profile
    of v-disparity methods) rather than one plane.

    The median height of the pixels within ``PROFILE_BAND_MM`` of the profile so
    far is taken in depth bins from near to far; the profile starts at the plane (0)
    and follows a bin's median only where it moves by at most
    ``tan(max_slope_deg) * bin_mm`` (+ 5 mm of noise) from the previous bin, so a
    step or a kerb across the view (a jump) is not followed.  Returns the bins'
    centre depths and the profile (mm).

    Examples
    --------
    Flat to 3 m, then rising at 3 deg; and a 15 cm step at 3 m instead:

    >>> z = np.repeat(np.arange(1000.0, 6000.0, 10.0)[:, None], 50, axis=1)
    >>> ramp = np.where(z > 3000, (z - 3000) * np.tan(np.radians(3.0)), 0.0)
    >>> centres, prof = ground_profile(ramp, z, max_depth_mm=6000.0)
    >>> round(float(np.interp(5000, centres, prof)))   # 2 m into the ramp: 105 mm up
    105
    >>> step = np.where(z > 3000, 150.0, 0.0)
    >>> float(np.abs(ground_profile(step, z, max_depth_mm=6000.0)[1]).max())
    0.0
    """
    check_map(depth_mm, "depth", check_map(height_mm, "height").shape)
    reach = PROFILE_BAND_MM + np.tan(np.radians(max_slope_deg)) * max_depth_mm if np.isfinite(max_depth_mm) else 1e4
    step = np.tan(np.radians(max_slope_deg)) * bin_mm + PROFILE_TOLERANCE_MM
    lo, found, profile = profile_walk(height_mm, depth_mm, reach=reach, max_depth=max_depth_mm, bin_mm=bin_mm,
                                      offset=int(np.ceil(reach)) + 1, units=_KEY_UNITS, band=PROFILE_BAND_MM, step=step,
                                      min_pixels=max(int(min_pixels), 1))
    if found.size == 0:
        return np.zeros(1), np.zeros(1)
    return (found + lo + 0.5) * bin_mm, profile


def trusted_min_disparity(*, fb: float, max_range_mm: float) -> float:
    """Smallest ground disparity trusted: that of the range ``max_range_mm`` where
    the depth sensor's error reaches the anomaly height
    (:meth:`~drivable.geometry.DepthNoise.max_range_mm`), 0 = no limit.

    Examples
    --------
    GMRPD's D415 (f b = 75340 px mm, 0.25 px): its error reaches 2.5 anomaly heights at 6.1 m, 12.3 px.

    >>> from drivable.geometry import D415
    >>> round(trusted_min_disparity(fb=D415.fb, max_range_mm=D415.noise.max_range_mm(2.5 * 50.0, D415)), 2)
    12.28
    """
    if not np.isfinite(max_range_mm) or max_range_mm <= 0:
        return 0.0
    return float(fb / max_range_mm)


@functools.lru_cache(maxsize=32)
def _normal_and_height(a: float, b: float, c: float, camera: CameraModel, geometry: FrameGeometry) -> tuple[tuple[float, ...], float]:
    """:meth:`GroundPlane.normal_and_height`, remembered (a frame asks it of the same
    plane several times)."""
    n, h = _plane_normals(np.array([a]), np.array([b]), np.array([c]), camera, geometry)
    if not np.isfinite(h[0]) or h[0] <= 0:
        return (np.nan, np.nan, np.nan), float("nan")
    return tuple(float(x) for x in n[:, 0]), float(h[0])


def _plane_normals(a: np.ndarray, b: np.ndarray, c: np.ndarray, camera: CameraModel, geometry: FrameGeometry):
    """Unit normals (3, N; camera frame: x right, y down, z forward) and camera
    heights (N, mm) of the planes ``d = a u + b v + c``, with ``u_proc = (U + cx +
    0.5 - col_start) / sc - 0.5`` and likewise for rows (see the module's docstring)."""
    sr, sc = geometry.scale
    cx, cy = camera.principal_point
    gamma = c + a * ((cx + 0.5 - geometry.col_start) / sc - 0.5) + b * ((cy + 0.5 - geometry.row_start) / sr - 0.5)
    vec = np.stack([a / sc, b / sr * (camera.fy_px / camera.fx), gamma / camera.fx])
    norm = np.linalg.norm(vec, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return vec / norm, camera.baseline_mm / norm


def _support_mask(d: np.ndarray, d_plane: np.ndarray, height_mm: float | np.ndarray, tolerance_mm: float) -> np.ndarray:
    """Points within ``tolerance_mm`` of the plane in metric height: ``|h (1 - d_g / d)| < tol``."""
    return np.abs(d - d_plane) < d * (tolerance_mm / height_mm)


def plane_support(
    plane: GroundPlane,
    disparity: np.ndarray,
    camera: CameraModel,
    geometry: FrameGeometry,
    *,
    min_disparity: float = 0.0,
    tolerance_mm: float = 25.0,
    stride: int = 8,
) -> float:
    """The share of the valid pixels of the lower half of the image (in range:
    disparity above ``min_disparity``) within ``tolerance_mm`` of ``plane``: how
    much of what the camera sees below the horizon the plane explains."""
    _, h = plane.normal_and_height(camera, geometry)
    rows = disparity.shape[0] // 2
    sub = disparity[rows::stride, ::stride]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(sub) & (sub > min_disparity)
    if not ok.any() or not np.isfinite(h) or h <= 0:
        return 0.0
    v, u = np.nonzero(ok)
    d_plane = plane.a * u * stride + plane.b * (v * stride + rows) + plane.c
    return float(_support_mask(sub[ok], d_plane, h, tolerance_mm).mean())


def _hypotheses(sub: np.ndarray, ok: np.ndarray, stride: int, n: int, rng: np.random.Generator, camera: CameraModel, geometry: FrameGeometry):
    """Planes through triples of nearby valid pixels (the first in the lower half):
    ``a, b, c`` of ``d = a u + b v + c``, the camera heights and unit normals they imply."""
    hs, ws = sub.shape
    top = hs // 2
    rows, cols = np.nonzero(ok[top:])
    if rows.size == 0:  # nothing valid in the lower half: start anywhere
        top = 0
        rows, cols = np.nonzero(ok)
    pick = rng.integers(0, rows.size, n)
    r = np.empty((n, 3), np.int64)
    c = np.empty((n, 3), np.int64)
    r[:, 0], c[:, 0] = rows[pick] + top, cols[pick]
    reach = max(int(round(100 / stride)), 2)
    r[:, 1:] = np.clip(r[:, :1] + rng.integers(-reach, reach + 1, (n, 2)), 0, hs - 1)
    c[:, 1:] = np.clip(c[:, :1] + rng.integers(-2 * reach, 2 * reach + 1, (n, 2)), 0, ws - 1)
    valid = ok[r, c].all(axis=1)
    pts = np.stack([c * float(stride), r * float(stride), sub[r, c]], axis=2)[valid]  # (n, 3 points, (u, v, d))
    nrm = np.cross(pts[:, 1] - pts[:, 0], pts[:, 2] - pts[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = -nrm[:, 0] / nrm[:, 2], -nrm[:, 1] / nrm[:, 2]
        c0 = pts[:, 0, 2] - a * pts[:, 0, 0] - b * pts[:, 0, 1]
        normal, h = _plane_normals(a, b, c0, camera, geometry)
    return a, b, c0, h, normal


def refine_metric(
    plane: GroundPlane,
    disparity: np.ndarray,
    camera: CameraModel,
    geometry: FrameGeometry,
    *,
    tolerance_mm: float = 25.0,
    min_disparity: float = 0.0,
) -> GroundPlane:
    """Refit ``plane`` on the pixels within ``tolerance_mm`` of it in metric height
    (in range): the disparity band a v-disparity line seeds also holds the foot
    of walls and objects, which a tolerance in disparity pixels cannot tell from
    the ground near the camera."""
    _, h = plane.normal_and_height(camera, geometry)
    if not np.isfinite(h) or h <= 0:
        return plane
    stride = FIT_STRIDE  # the pixels fit_ground_plane reads
    sub = disparity[::stride, ::stride]
    rows, cols = np.arange(0, disparity.shape[0], stride)[:, None], np.arange(0, disparity.shape[1], stride)[None, :]
    with np.errstate(invalid="ignore"):
        ok = _support_mask(sub, plane.a * cols + plane.b * rows + plane.c, h, tolerance_mm) & (sub > min_disparity)
    candidates = np.zeros(disparity.shape, bool)
    candidates[::stride, ::stride] = ok
    return fit_ground_plane(disparity, candidates, stride=stride) or plane


def ransac_ground_plane(
    disparity: np.ndarray,
    camera: CameraModel,
    geometry: FrameGeometry,
    *,
    min_disparity: float = 0.0,
    tolerance_mm: float = 25.0,
    hypotheses: int = 400,
    stride: int = 8,
    pitch_deg: tuple[float, float] = (-15.0, 65.0),
    max_roll_deg: float = 30.0,
    height_mm: tuple[float, float] = (50.0, 5000.0),
    seed: int = 0,
) -> GroundPlane | None:
    """A ground plane found without the v-disparity map: RANSAC over planes in
    (u, v, disparity) space (every 3-D plane is one, see the module's docstring).

    Each hypothesis is the plane through three pixels, the first in the lower
    half of the image and the other two within about 100 pixels of it (so that
    all three tend to lie on one surface).  Planes a ground cannot be are
    rejected: above the camera (a ceiling), tilted more than ``max_roll_deg`` or
    out of ``pitch_deg`` (a wall, Eq. 6), or a camera height outside
    ``height_mm``.  The plane that holds the most pixels within ``tolerance_mm``
    of it in metric height wins and is refined by :func:`fit_ground_plane` on
    those pixels.  Deterministic for a given ``seed``; None when nothing qualifies.
    """
    sub = np.ascontiguousarray(disparity[::stride, ::stride], np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(sub) & (sub > max(min_disparity, 0.0))
    if ok.sum() < MIN_PLANE_POINTS:
        return None
    rng = np.random.default_rng(seed)
    a, b, c0, h, normal = _hypotheses(sub, ok, stride, hypotheses, rng, camera, geometry)
    with np.errstate(invalid="ignore"):
        pitch = np.degrees(np.arcsin(np.clip(normal[2], -1, 1)))
        roll = np.degrees(np.arctan2(normal[0], normal[1]))
        good = np.isfinite(h) & (normal[1] > 0) & (pitch >= pitch_deg[0]) & (pitch <= pitch_deg[1])
        good &= (np.abs(roll) <= max_roll_deg) & (h >= height_mm[0]) & (h <= height_mm[1])
    if not good.any():
        return None
    a, b, c0, h = a[good], b[good], c0[good], h[good]
    vv, uu = np.nonzero(ok)
    score = rng.choice(vv.size, min(vv.size, 1000), replace=False)
    u, v, d = uu[score] * float(stride), vv[score] * float(stride), sub[vv[score], uu[score]]
    d_plane = a[:, None] * u + b[:, None] * v + c0[:, None]
    k = int(np.argmax(_support_mask(d, d_plane, h[:, None], tolerance_mm).sum(axis=1)))
    best = GroundPlane(float(a[k]), float(b[k]), float(c0[k]))
    with np.errstate(invalid="ignore"):
        candidates = _support_mask(disparity, best.disparity(disparity.shape), h[k], tolerance_mm)
        candidates &= disparity > min_disparity
    return fit_ground_plane(disparity, candidates)
