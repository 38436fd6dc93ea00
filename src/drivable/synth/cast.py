"""Casting the camera's rays into a sampled scene: the nearest surface of every
pixel (ground, what bounds it, the objects on it) and the exact label.

Ground frame: x right, y down, z forward along the ground; the camera at the
origin, the flat ground at ``y = camera height``.  A ray's parameter ``t`` is
the camera-frame depth (rays have camera-frame z = 1).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import CameraModel
from ..labels import ANOMALY, DRIVABLE, UNKNOWN
from .raycast import from_local_normal, hit_box, hit_ellipsoid, hit_frustum, to_local
from .scene import Scene, SceneObject, Side
from .textures import sample_noise

__all__ = ["Surfaces", "SKY", "GROUND", "GRASS", "ROAD", "WALL", "FAR", "RAILING", "OBJECT", "HEDGE", "cast_scene", "exact_label",
           "hit_object", "ground_y_at", "object_corners", "project_roi", "sun_direction"]

SKY, GROUND, GRASS, ROAD, WALL, FAR, RAILING, OBJECT, HEDGE = range(9)
FAR_RANGE_M = 60.0
"""Ground farther than this is sky (it is far beyond any depth camera's range)."""


class Surfaces:
    """Per-pixel nearest hit: depth t, surface class, object id, and for object
    pixels the cosine of the sun's incidence."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.t = np.full(shape, np.inf, np.float32)
        self.surface = np.zeros(shape, np.uint8)
        self.obj = np.zeros(shape, np.int16)
        self.obj_ndotl = np.zeros(shape, np.float32)
        self.sensed_t: np.ndarray | None = None
        """What the depth camera measures where it differs from ``t`` (a mirror image), else None."""

    def offer(self, t: np.ndarray, surface: int, roi: tuple[slice, slice] | None = None, obj: int = 0, ndotl: np.ndarray | None = None) -> None:
        roi = roi or (slice(None), slice(None))
        cur = self.t[roi]
        closer = t < cur
        cur[closer] = t[closer]
        self.surface[roi][closer] = surface
        self.obj[roi][closer] = obj
        if ndotl is not None:
            self.obj_ndotl[roi][closer] = ndotl[closer]


def _ground_t(d: np.ndarray, h: float, z_break: float, slope_deg: float) -> np.ndarray:
    """Ray depth to the ground: flat up to ``z_break`` metres ahead, then sloped."""
    dy, dz = d[..., 1], d[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(dy > 1e-6, np.float32(h) / dy, np.float32(np.inf))
        if slope_deg == 0:
            return t1
        k = np.float32(np.tan(np.deg2rad(slope_deg)))
        den = dy + dz * k
        t2 = np.where(den > 1e-6, (np.float32(h) + np.float32(z_break) * k) / den, np.float32(np.inf))
    flat = np.isfinite(t1) & (t1 * dz < z_break)
    sloped = np.isfinite(t2) & (t2 * dz >= z_break)
    return np.where(flat, t1, np.where(sloped, t2, np.float32(np.inf)))


def ground_y_at(scene: Scene, z: float) -> float:
    h = scene.pose.height_m
    if z <= scene.slope_break_m or scene.slope_deg == 0:
        return h
    return h - (z - scene.slope_break_m) * float(np.tan(np.deg2rad(scene.slope_deg)))


def _railing_hits(t: np.ndarray, along: np.ndarray, up: np.ndarray, height: float, spacing: float) -> np.ndarray:
    """Depth where a railing plane is solid: posts every ``spacing`` m,
    balusters every 0.15 m, a top and a middle rail; inf where it is open."""
    out = np.full(t.shape, np.inf, np.float32)
    band = np.isfinite(t) & (up >= 0) & (up <= height + 0.025)
    a, u = along[band], up[band]
    solid = (np.mod(a, spacing) < 0.05) | ((np.mod(a + 0.07, 0.15) < 0.02) & (u < height * 0.85))
    solid |= (np.abs(u - height) < 0.025) | (np.abs(u - height * 0.5) < 0.02)
    out[band] = np.where(solid, t[band], np.inf)
    return out


def project_roi(points: np.ndarray, R: np.ndarray, camera: CameraModel, margin: int = 3) -> tuple[slice, slice] | None:
    """Image rectangle covering ground-frame points (None if all behind the camera)."""
    cam = points @ R  # ground -> camera: R^T p, rows
    if np.all(cam[:, 2] <= 0.02):
        return None
    if np.any(cam[:, 2] <= 0.02):
        return (slice(0, camera.height), slice(0, camera.width))
    cx, cy = camera.principal_point
    u = camera.focal_px * cam[:, 0] / cam[:, 2] + cx
    v = camera.focal_px * cam[:, 1] / cam[:, 2] + cy
    u0, u1 = max(int(np.floor(u.min())) - margin, 0), min(int(np.ceil(u.max())) + margin, camera.width)
    v0, v1 = max(int(np.floor(v.min())) - margin, 0), min(int(np.ceil(v.max())) + margin, camera.height)
    if u0 >= u1 or v0 >= v1:
        return None
    return (slice(v0, v1), slice(u0, u1))


def object_corners(scene: Scene, o: SceneObject) -> np.ndarray:
    r = 0.5 * float(np.hypot(*o.size_m)) + 0.05
    y0 = ground_y_at(scene, o.z)
    pts = [(o.x + sx * r, y0 - sy * (o.height_m + 0.02), o.z + sz * r) for sx in (-1, 1) for sy in (0, 1) for sz in (-1, 1)]
    return np.array(pts, np.float32)


def hit_object(scene: Scene, o: SceneObject, origin: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth and ground-frame normal of the first hit of rays (any leading shape)
    with an object's parts."""
    shape = d.shape[:-1]
    flat = d.reshape(-1, 3)
    org = origin.reshape(-1, 3)
    y0 = ground_y_at(scene, o.z)
    c, s = np.cos(o.yaw), np.sin(o.yaw)
    t_best = np.full(flat.shape[0], np.inf, np.float32)
    n_best = np.zeros(flat.shape, np.float32)
    for p in o.parts:
        bx = o.x + c * p.dx - s * p.dz
        bz = o.z + s * p.dx + c * p.dz
        lift = 0.0 if p.shape == "ellipsoid" else p.lift
        base = np.array([bx, y0 - lift, bz], np.float32)
        ol, dl = to_local(org, flat, base, o.yaw)
        if p.shape == "box":
            t, n = hit_box(ol, dl, (p.dims[0], 0.0, p.dims[2]), p.dims[1])
        elif p.shape == "frustum":
            t, n = hit_frustum(ol, dl, p.dims[0], p.dims[2], p.dims[1])
        else:
            t, n = hit_ellipsoid(ol, dl, p.dims, p.lift)
        closer = t < t_best
        t_best[closer] = t[closer]
        n_best[closer] = n[closer]
    return t_best.reshape(shape), from_local_normal(n_best, o.yaw).reshape(shape + (3,))


def sun_direction(scene: Scene) -> np.ndarray:
    """Unit vector towards the sun in the ground frame."""
    az, el = np.deg2rad(scene.light.azimuth_deg), np.deg2rad(scene.light.elevation_deg)
    return np.array([np.cos(el) * np.sin(az), -np.sin(el), np.cos(el) * np.cos(az)], np.float32)


def _cast_ground(scene: Scene, d: np.ndarray, buf: Surfaces) -> tuple[np.ndarray, np.ndarray]:
    """The ground, with its gentle unevenness; returns its hit coordinates (x, z)."""
    h = scene.pose.height_m
    tg = _ground_t(d, h, scene.slope_break_m, scene.slope_deg)
    tg[~(tg * d[..., 2] < FAR_RANGE_M)] = np.inf
    gx, gz = tg * d[..., 0], tg * d[..., 2]
    if scene.undulation_m > 0:  # a centimetre or so (4x coarser grid)
        cx_, cz_ = (np.nan_to_num(a[::4, ::4], posinf=0.0, neginf=0.0) for a in (gx, gz))
        bump = cv2.resize(sample_noise(cx_, cz_ + np.float32(scene.travel_m), 4.0, 7), (tg.shape[1], tg.shape[0]), interpolation=cv2.INTER_LINEAR)
        tg = tg * (1 + np.float32(scene.undulation_m / h) * bump)
    buf.t[:] = tg
    buf.surface[np.isfinite(tg)] = GROUND
    return gx, gz


def _cast_side(side: Side, sign: float, h: float, d: np.ndarray, gx: np.ndarray, buf: Surfaces, travel: float = 0.0) -> None:
    """What bounds the walkway on one side: grass, a kerb with lower road, a wall
    (with door frames), a railing, a hedge or a row of bushes (``travel``: how far
    the camera has driven along them, for what repeats along them)."""
    dy, dz = d[..., 1], d[..., 2]
    beyond = (np.float32(sign) * gx > side.distance) & (buf.surface == GROUND)
    if side.kind == "grass":
        buf.surface[beyond] = GRASS
        return
    if side.kind == "kerb":  # the road beyond a kerb lies lower
        with np.errstate(divide="ignore"):  # (a ray level with the horizon never meets it: inf)
            buf.t[beyond] = np.float32(h + side.drop) / dy[beyond]
        buf.surface[beyond] = ROAD
        return
    tw, up = _side_plane(sign * side.distance, h, d)
    if side.kind == "wall":
        buf.offer(np.where((up >= 0) & (up <= side.height), tw, np.float32(np.inf)), WALL)
        if side.doors > 0:  # door frames: posts 10 cm wide standing 5 cm out of the wall, 2.1 m high
            tf, upf = _side_plane(sign * (side.distance - 0.05), h, d)
            with np.errstate(invalid="ignore"):
                post = (np.mod(tf * dz + np.float32(travel), side.doors) < 0.1) & (upf >= 0) & (upf <= min(2.1, side.height))
            buf.offer(np.where(post, tf, np.float32(np.inf)), WALL)
    elif side.kind in ("hedge", "bushes"):
        _cast_hedge(side, tw, up, d, buf, travel)
    else:
        buf.offer(_railing_hits(tw, tw * dz + np.float32(travel), up, side.height, 1.2), RAILING)


def _side_plane(x: float, h: float, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray depth to the vertical plane ``X = x`` and the height above the ground there."""
    facing = np.float32(np.sign(x)) * d[..., 0] > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(facing, np.float32(x) / d[..., 0], np.float32(np.inf))
        up = np.float32(h) - t * d[..., 1]
    return t, up


def _cast_hedge(side: Side, tw: np.ndarray, up: np.ndarray, d: np.ndarray, buf: Surfaces, travel: float = 0.0) -> None:
    """A hedge (a leafy wall with a ragged face and top) or a row of bushes
    (clumps that overlap at their feet) on the side's plane (ray depth ``tw``,
    height ``up``), on a 4x coarser grid for the noise."""
    along = np.nan_to_num((tw * d[..., 2])[::4, ::4], posinf=0.0, neginf=0.0) + np.float32(travel)
    u4 = np.nan_to_num(up[::4, ::4], posinf=0.0, neginf=0.0)
    size = (tw.shape[1], tw.shape[0])
    rough = cv2.resize(sample_noise(along, u4, 0.5, 53), size, interpolation=cv2.INTER_LINEAR)
    top = cv2.resize(sample_noise(along, 0 * along, 1.5, 59), size, interpolation=cv2.INTER_LINEAR)
    height = np.float32(side.height) * (0.85 + 0.2 * top)
    if side.kind == "bushes":  # clumps about a metre apart, never quite separate
        clumps = np.abs(np.sin(np.pi * cv2.resize(along, size, interpolation=cv2.INTER_LINEAR) / 1.1))
        height = height * (0.45 + 0.55 * clumps)
    t = tw * (1 + 0.03 * rough)
    buf.offer(np.where((up >= -0.02) & (up <= height), t, np.float32(np.inf)).astype(np.float32), HEDGE)


def mirror_walls(scene: Scene, d: np.ndarray, buf: Surfaces) -> None:
    """A glossy floor: where a wall's mirror image lies behind the floor (the ray,
    continued through the floor, meets the wall below it), the depth camera sees
    the image, at that depth; in patches, as real reflections come and go."""
    h = scene.pose.height_m
    sensed = buf.t.copy()
    floor = buf.surface == GROUND
    for side, sign in ((scene.left, -1.0), (scene.right, 1.0)):
        if side.kind != "wall":
            continue
        tw, up = _side_plane(sign * side.distance, h, d)
        image = floor & (up < 0) & (up >= -side.height) & (tw > buf.t)
        sensed[image] = tw[image]
    x4 = np.nan_to_num((buf.t * d[..., 0])[::4, ::4], posinf=0.0, neginf=0.0)
    z4 = np.nan_to_num((buf.t * d[..., 2])[::4, ::4], posinf=0.0, neginf=0.0) + np.float32(scene.travel_m)
    shine = cv2.resize(sample_noise(x4, z4, 1.5, 61), (buf.t.shape[1], buf.t.shape[0]), interpolation=cv2.INTER_LINEAR) > 0.1
    buf.sensed_t = np.where(shine, sensed, buf.t)


def _cast_far(scene: Scene, d: np.ndarray, buf: Surfaces) -> None:
    """What closes the view ahead: an optional railing, then a building, vegetation or a wall."""
    h, far = scene.pose.height_m, scene.far
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    ahead = dz > 1e-6
    if far.railing is not None:
        with np.errstate(divide="ignore"):
            tr = np.where(ahead, np.float32(far.railing) / dz, np.float32(np.inf))
        buf.offer(_railing_hits(tr, tr * dx + 50.0, np.float32(h) - tr * dy, 1.0, 1.5), RAILING)
    if far.kind == "open":
        return
    with np.errstate(divide="ignore"):
        tf = np.where(ahead, np.float32(far.distance) / dz, np.float32(np.inf))
    up = np.float32(h) - tf * dy
    top = np.float32(far.height)
    if far.kind == "vegetation":  # a ragged top and leafy depth (4x coarser grid)
        x4 = np.nan_to_num((tf * dx)[::4, ::4], posinf=0.0, neginf=0.0)
        u4 = np.nan_to_num(up[::4, ::4], posinf=0.0, neginf=0.0)
        size = (tf.shape[1], tf.shape[0])
        top = top * (0.75 + 0.35 * cv2.resize(sample_noise(x4, 0 * x4, 6.0, 11), size, interpolation=cv2.INTER_LINEAR))
        tf = tf * (1 + 0.03 * cv2.resize(sample_noise(x4, u4, 2.0, 13), size, interpolation=cv2.INTER_LINEAR))
    buf.offer(np.where((up >= -0.05) & (up <= top), tf, np.float32(np.inf)), FAR)


def cast_scene(scene: Scene, d: np.ndarray, R: np.ndarray, camera: CameraModel) -> Surfaces:
    """The nearest surface of every pixel: ground, sides, far view, objects.

    ``d`` are the ground-frame rays (:func:`~drivable.geometry.pixel_rays`) of
    ``camera`` rotated by ``R``."""
    buf = Surfaces(d.shape[:2])
    gx, _ = _cast_ground(scene, d, buf)
    for side, sign in ((scene.left, -1.0), (scene.right, 1.0)):
        if side.kind != "open":
            _cast_side(side, sign, scene.pose.height_m, d, gx, buf, scene.travel_m)
    _cast_far(scene, d, buf)
    L = sun_direction(scene)
    origin = np.zeros(3, np.float32)
    for k, o in enumerate(scene.objects, start=1):
        roi = project_roi(object_corners(scene, o), R, camera)
        if roi is None:
            continue
        t, n = hit_object(scene, o, origin, d[roi])
        buf.offer(t, OBJECT, roi, obj=k, ndotl=np.clip(n @ L, 0, None))
    if scene.glossy_floor:  # (last: the floor that objects leave in view mirrors, not the floor behind them)
        mirror_walls(scene, d, buf)
    return buf


def exact_label(scene: Scene, buf: Surfaces, min_range_m: float = 0.0, view: np.ndarray | None = None) -> np.ndarray:
    """0 unknown, 1 drivable, 2 anomaly, from the true geometry (the 5 cm rule).

    Drivable and anomaly are labelled where the depth camera can tell: within
    its field of view (``view``, default everywhere) and its range
    (``min_range_m`` to the scene's label range, in camera depth, for the ground
    and the objects alike); elsewhere is unknown, as in GMRPD ("the area beyond
    the range of the camera")."""
    in_range = (buf.t <= scene.label_range_m) & (buf.t >= min_range_m)
    if view is not None:
        in_range &= view
    label = np.full(buf.t.shape, UNKNOWN, np.uint8)
    label[(buf.surface == GROUND) & in_range] = DRIVABLE
    for k, o in enumerate(scene.objects, start=1):  # in range by their own depth, as the ground
        label[(buf.obj == k) & (buf.surface == OBJECT) & in_range] = ANOMALY if o.is_anomaly else DRIVABLE
    return label
