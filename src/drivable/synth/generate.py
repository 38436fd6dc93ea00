"""Rendering a sampled scene into a GMRPD-style frame, and writing datasets.

A frame is ray cast at full resolution (1280x720): the ground (with an optional
change of slope and a slight undulation), what bounds it at the sides and far
ahead, and the objects on it.  Colour comes from textures, a sun with cast
shadows and an ambient sky; the sensor models of ``sensor`` then give the
camera's colour and depth images.  The label is exact: ground of the walkway
within the label range is drivable, objects 5 cm or taller on it are anomalies,
lower bumps are drivable, everything else is unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..dataset import write_json, write_png
from ..geometry import D415, CameraModel
from ..parallel import run_in_workers
from ..render import camera_rotation
from .raycast import from_local_normal, hit_box, hit_ellipsoid, hit_frustum, to_local
from .scene import Scene, SceneObject, SceneRanges, sample_scene
from .sensor import DepthSensor, camera_response, normalised_depth_u8, sensor_depth, sensor_rgb
from .textures import ground_albedo, hash01, sample_noise

__all__ = ["SynthConfig", "render_frame", "generate_dataset", "SKY", "GROUND", "GRASS", "ROAD", "WALL", "FAR", "RAILING", "OBJECT"]

SKY, GROUND, GRASS, ROAD, WALL, FAR, RAILING, OBJECT = range(8)
FAR_RANGE_M = 60.0


@dataclass(frozen=True)
class SynthConfig:
    camera: CameraModel = D415
    ranges: SceneRanges = field(default_factory=SceneRanges)
    sensor: DepthSensor = field(default_factory=DepthSensor)
    render_scale: int = 2
    """Ray cast on a grid this many times coarser than the camera's image and
    upsample (colour bilinear, depth and label nearest); 1 renders every pixel."""


class _Buffers:
    """Per-pixel nearest hit: depth t, surface class, object id, and for object
    pixels the cosine of the sun's incidence."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.t = np.full(shape, np.inf, np.float32)
        self.surface = np.zeros(shape, np.uint8)
        self.obj = np.zeros(shape, np.int16)
        self.obj_ndotl = np.zeros(shape, np.float32)

    def offer(self, t: np.ndarray, surface: int, roi: tuple[slice, slice] | None = None, obj: int = 0, ndotl: np.ndarray | None = None) -> None:
        roi = roi or (slice(None), slice(None))
        cur = self.t[roi]
        closer = t < cur
        cur[closer] = t[closer]
        self.surface[roi][closer] = surface
        self.obj[roi][closer] = obj
        if ndotl is not None:
            self.obj_ndotl[roi][closer] = ndotl[closer]


def _rays(camera: CameraModel, R: np.ndarray) -> np.ndarray:
    """Ground-frame ray directions (camera-frame z = 1) of every pixel."""
    cx, cy = camera.principal_point
    u = ((np.arange(camera.width) - cx) / camera.focal_px).astype(np.float32)[None, :]
    v = ((np.arange(camera.height) - cy) / camera.focal_px).astype(np.float32)[:, None]
    d = np.empty((camera.height, camera.width, 3), np.float32)
    for i in range(3):
        d[..., i] = np.float32(R[i, 0]) * u + np.float32(R[i, 1]) * v + np.float32(R[i, 2])
    return d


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


def _ground_y_at(scene: Scene, z: float) -> float:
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


def _project_roi(points: np.ndarray, R: np.ndarray, camera: CameraModel, margin: int = 3) -> tuple[slice, slice] | None:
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


def _object_corners(scene: Scene, o: SceneObject) -> np.ndarray:
    r = 0.5 * float(np.hypot(*o.size_m)) + 0.05
    y0 = _ground_y_at(scene, o.z)
    pts = [(o.x + sx * r, y0 - sy * (o.height_m + 0.02), o.z + sz * r) for sx in (-1, 1) for sy in (0, 1) for sz in (-1, 1)]
    return np.array(pts, np.float32)


def _hit_object(scene: Scene, o: SceneObject, origin: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth and ground-frame normal of the first hit of rays (any leading shape)
    with an object's parts."""
    shape = d.shape[:-1]
    flat = d.reshape(-1, 3)
    org = origin.reshape(-1, 3)
    y0 = _ground_y_at(scene, o.z)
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


def _sun_direction(scene: Scene) -> np.ndarray:
    az, el = np.deg2rad(scene.light.azimuth_deg), np.deg2rad(scene.light.elevation_deg)
    return np.array([np.cos(el) * np.sin(az), -np.sin(el), np.cos(el) * np.cos(az)], np.float32)


def render_frame(scene: Scene, config: SynthConfig = SynthConfig()) -> dict:
    """Ray cast ``scene``.  Returns ``rgb`` (uint8 RGB), ``depth_mm`` (uint16, as
    the camera), ``depth_u8``, ``label`` (exact, uint8), ``true_depth_m``,
    ``surface`` and ``object_id`` maps, and ``record`` (the scene's JSON).

    Geometry, labels and depth are computed for every pixel; surface colours
    and lighting of the background on a 2x coarser grid (they are smooth at
    that scale and the optics blur them anyway), objects at full resolution.
    """
    full_camera = config.camera
    s = config.render_scale
    camera = _scaled_camera(full_camera, s)
    rng = np.random.default_rng(scene.sensor_seed)
    R = camera_rotation(scene.pose).astype(np.float32)
    d = _rays(camera, R)
    buf = _cast(scene, d, R, camera)
    L = _sun_direction(scene)
    display = _background_display(scene, buf, d, R, camera, L)
    dropout = _dropout_prone(scene, buf, d)
    _object_display(scene, buf, d, L, display)
    depth_true = np.where(buf.surface == SKY, np.float32(np.inf), buf.t)
    depth_mm = sensor_depth(depth_true, dropout, full_camera, rng, config.sensor, pixel_scale=s)
    label = _exact_label(scene, buf)
    surface, obj = buf.surface, buf.obj
    if s > 1:
        size = (full_camera.width, full_camera.height)
        display = cv2.resize(display, size, interpolation=cv2.INTER_LINEAR)
        depth_mm, label, depth_true, surface, obj = (
            cv2.resize(a, size, interpolation=cv2.INTER_NEAREST) for a in (depth_mm, label, depth_true, surface, obj)
        )
    return {
        "rgb": sensor_rgb(display, rng),
        "depth_mm": depth_mm,
        "depth_u8": normalised_depth_u8(depth_mm, full_camera.max_depth_mm),
        "label": label,
        "true_depth_m": depth_true,
        "surface": surface,
        "object_id": obj,
        "record": scene.as_record(),
    }


def _scaled_camera(camera: CameraModel, s: int) -> CameraModel:
    """The same camera on a grid ``s`` times coarser (pixel centres kept)."""
    if s == 1:
        return camera
    cx, cy = camera.principal_point
    return CameraModel(camera.focal_px / s, camera.baseline_mm, camera.width // s, camera.height // s,
                       (cx + 0.5) / s - 0.5, (cy + 0.5) / s - 0.5, camera.max_depth_mm)


def _cast(scene: Scene, d: np.ndarray, R: np.ndarray, camera: CameraModel) -> _Buffers:
    """The nearest surface of every pixel."""
    h = scene.pose.height_m
    buf = _Buffers(d.shape[:2])
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]

    tg = _ground_t(d, h, scene.slope_break_m, scene.slope_deg)
    tg[~(tg * dz < FAR_RANGE_M)] = np.inf
    gx, gz = tg * dx, tg * dz
    if scene.undulation_m > 0:  # a gentle unevenness of the ground, a centimetre or so (4x coarser grid)
        cx_, cz_ = (np.nan_to_num(a[::4, ::4], posinf=0.0, neginf=0.0) for a in (gx, gz))
        bump = cv2.resize(sample_noise(cx_, cz_, 4.0, 7), (tg.shape[1], tg.shape[0]), interpolation=cv2.INTER_LINEAR)
        tg = tg * (1 + np.float32(scene.undulation_m / h) * bump)
    buf.t[:] = tg
    buf.surface[np.isfinite(tg)] = GROUND
    for side, sign in ((scene.left, -1.0), (scene.right, 1.0)):
        if side.kind == "open":
            continue
        beyond = (np.float32(sign) * gx > side.distance) & (buf.surface == GROUND)
        if side.kind == "grass":
            buf.surface[beyond] = GRASS
        elif side.kind == "kerb":  # the road beyond a kerb lies lower
            buf.t[beyond] = np.float32(h + side.drop) / dy[beyond]
            buf.surface[beyond] = ROAD
        else:
            facing = np.float32(sign) * dx > 1e-6
            with np.errstate(divide="ignore", invalid="ignore"):
                tw = np.where(facing, np.float32(sign * side.distance) / dx, np.float32(np.inf))
                up = np.float32(h) - tw * dy
            if side.kind == "wall":
                tw = np.where((up >= 0) & (up <= side.height), tw, np.float32(np.inf))
                buf.offer(tw, WALL)
            else:
                buf.offer(_railing_hits(tw, tw * dz, up, side.height, 1.2), RAILING)

    far = scene.far
    ahead = dz > 1e-6
    if far.railing is not None:
        with np.errstate(divide="ignore"):
            tr = np.where(ahead, np.float32(far.railing) / dz, np.float32(np.inf))
        buf.offer(_railing_hits(tr, tr * dx + 50.0, np.float32(h) - tr * dy, 1.0, 1.5), RAILING)
    if far.kind != "open":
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

    L = _sun_direction(scene)
    origin = np.zeros(3, np.float32)
    for k, o in enumerate(scene.objects, start=1):
        roi = _project_roi(_object_corners(scene, o), R, camera)
        if roi is None:
            continue
        t, n = _hit_object(scene, o, origin, d[roi])
        buf.offer(t, OBJECT, roi, obj=k, ndotl=np.clip(n @ L, 0, None))
    return buf


def _exact_label(scene: Scene, buf: _Buffers) -> np.ndarray:
    """0 unknown, 1 drivable, 2 anomaly, from the true geometry (the 5 cm rule)."""
    in_range = buf.t <= scene.label_range_m
    label = np.zeros(buf.t.shape, np.uint8)
    label[(buf.surface == GROUND) & in_range] = 1
    for k, o in enumerate(scene.objects, start=1):
        if o.z > scene.label_range_m:
            continue
        label[(buf.obj == k) & (buf.surface == OBJECT)] = 2 if o.is_anomaly else 1
    return label


def _background_display(scene: Scene, buf: _Buffers, d: np.ndarray, R: np.ndarray, camera: CameraModel, L: np.ndarray) -> np.ndarray:
    """Display values (0..255) of everything but the objects, computed on a 2x
    coarser grid and interpolated to full size: albedo x (ambient x occlusion +
    sun x shadow), through the camera's response."""
    h = scene.pose.height_m
    light = scene.light
    t, surf, dd = buf.t[::2, ::2], buf.surface[::2, ::2], d[::2, ::2]
    shape = t.shape
    with np.errstate(invalid="ignore"):
        p = np.where(np.isfinite(t), t, 0)[..., None] * dd
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    albedo = np.zeros(shape + (3,), np.float32)
    ndotl = np.zeros(shape, np.float32)
    sin_el = np.float32(-L[1])

    sel = surf == GROUND
    if sel.any():
        tex = ground_albedo(scene.ground_kind, px, pz, np.asarray(scene.ground_colour, np.float32), scene.ground_params)
        albedo[sel] = tex[sel]
    for code in (GRASS, ROAD):
        sel = surf == code
        if not sel.any():
            continue
        left = px[sel] < 0
        cols = np.where(left[:, None], scene.left.colour, scene.right.colour).astype(np.float32)
        if code == ROAD:
            cols[:] = (0.22, 0.22, 0.23)
        nz = sample_noise(px, pz, 0.4 if code == GRASS else 0.5, 19 + code)[sel]
        albedo[sel] = np.clip(cols * (1 + (0.35 if code == GRASS else 0.18) * nz[:, None]), 0, 1)
    groundish = (surf == GROUND) | (surf == GRASS) | (surf == ROAD)
    ndotl[groundish] = sin_el
    sel = surf == WALL
    if sel.any():
        left = px[sel] < 0
        cols = np.where(left[:, None], scene.left.colour, scene.right.colour).astype(np.float32)
        nz = sample_noise(pz, h - py, 3.0, 23)[sel]
        albedo[sel] = np.clip(cols * (1 + 0.08 * nz[:, None]), 0, 1)
        ndotl[sel] = np.clip(np.where(left, L[0], -L[0]), 0, None)
    sel = surf == RAILING
    if sel.any():
        col = scene.far.railing_colour if scene.far.railing is not None else scene.right.colour
        albedo[sel] = np.asarray(col, np.float32)
        ndotl[sel] = 0.5
    sel = surf == FAR
    if sel.any():
        base = np.asarray(scene.far.colour, np.float32)
        x, up = px[sel], h - py[sel]
        if scene.far.kind == "building":
            win = (np.mod(x, 3.0) > 1.0) & (np.mod(up, 3.2) > 1.2) & (up > 1.0)
            col = np.where(win[:, None], base * 0.35, base * (1 + 0.05 * sample_noise(px, h - py, 5.0, 29)[sel][:, None]))
        elif scene.far.kind == "vegetation":
            col = base * (1 + 0.6 * sample_noise(px, h - py, 1.5, 31)[sel][:, None])
        else:
            col = base * (1 + 0.06 * sample_noise(px, h - py, 4.0, 37)[sel][:, None])
        albedo[sel] = np.clip(col, 0, 1)
        ndotl[sel] = np.clip(-L[2], 0, None)

    # cast shadows and contact darkening of the objects on the ground
    shadow = np.ones(shape, np.float32)
    occlusion = np.ones(shape, np.float32)
    el = np.deg2rad(light.elevation_deg)
    az = np.deg2rad(light.azimuth_deg)
    half_camera = _scaled_camera(camera, 2)
    for o in scene.objects:
        reach = o.height_m / max(np.tan(el), 0.3)
        corners = _object_corners(scene, o)
        offset = -reach * np.array([np.sin(az), 0, np.cos(az)], np.float32)
        roi = _project_roi(np.concatenate([corners, corners + offset]), R, half_camera)
        if roi is None:
            continue
        g = groundish[roi]
        if not g.any():
            continue
        pts = p[roi][g] - np.array([0, 0.002, 0], np.float32)
        if light.sun > 0:
            ts, _ = _hit_object(scene, o, pts, np.broadcast_to(L, pts.shape).copy())
            sh = shadow[roi]
            sh[g] = np.where(np.isfinite(ts), np.float32(0.0), sh[g])
        c, s = np.cos(o.yaw), np.sin(o.yaw)
        lx = (pts[:, 0] - o.x) * c + (pts[:, 2] - o.z) * s
        lz = -(pts[:, 0] - o.x) * s + (pts[:, 2] - o.z) * c
        dist = np.maximum(np.abs(lx) / max(o.size_m[0] / 2, 0.02), np.abs(lz) / max(o.size_m[1] / 2, 0.02))
        oc = occlusion[roi]
        oc[g] = np.minimum(oc[g], 1.0 - 0.45 * np.clip(1.6 - dist, 0, 1) * min(1.0, o.height_m / 0.1))

    if light.sun > 0 and scene.extras.get("no_patches") is None:
        # shadows of things out of view (trees, buildings): soft patches on the ground
        patches = sample_noise(px[::2, ::2], pz[::2, ::2], 12.0, 47 + scene.seed % 97)
        patches = cv2.resize(patches, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
        cover = np.clip((patches - (0.3 - 0.6 * ((scene.seed * 7919) % 100) / 100)) * 4.0, 0.0, 1.0)
        shadow = np.where(groundish, shadow * (1 - cover), shadow)
    radiance = albedo * (np.float32(light.ambient) * occlusion + np.float32(light.sun) * ndotl * shadow)[..., None]
    sky = surf == SKY
    if sky.any():
        elev = np.clip(-dd[..., 1][sky] * 3.0, 0, 1)[:, None]
        top, hor = np.asarray(light.sky_top, np.float32), np.asarray(light.sky_horizon, np.float32)
        radiance[sky] = (hor * (1 - elev) + top * elev) * np.float32(light.ambient + 0.5 * light.sun + 0.2)
    rows = np.arange(0, buf.t.shape[0], 2, dtype=np.float32)[:, None]
    cols = np.arange(0, buf.t.shape[1], 2, dtype=np.float32)[None, :]
    display = camera_response(radiance, rows + 0 * cols, cols + 0 * rows, buf.t.shape, light.exposure, light.white_balance)
    return cv2.resize(display, (buf.t.shape[1], buf.t.shape[0]), interpolation=cv2.INTER_LINEAR)


def _object_display(scene: Scene, buf: _Buffers, d: np.ndarray, L: np.ndarray, display: np.ndarray) -> None:
    """Paint the objects at full resolution into ``display`` (in place)."""
    light = scene.light
    rows = np.flatnonzero(buf.obj.any(axis=1))
    if rows.size == 0:
        return
    band = slice(rows[0], rows[-1] + 1)
    obj, t, dd = buf.obj[band], buf.t[band], d[band]
    radiance = np.zeros(obj.shape + (3,), np.float32)
    for k, o in enumerate(scene.objects, start=1):
        sel = obj == k
        if not sel.any():
            continue
        p = t[sel][:, None] * dd[sel]
        col = np.asarray(o.colour, np.float32) * (1 + 0.06 * sample_noise(p[:, 0], p[:, 1] + p[:, 2], 0.4, 41 + k)[:, None])
        if o.kind == "cone":  # the white collar of a traffic cone
            up = _ground_y_at(scene, o.z) - p[:, 1]
            collar = (up > o.height_m * 0.45) & (up < o.height_m * 0.63)
            col[collar] = 0.9
        shade = np.float32(light.ambient) + np.float32(light.sun) * buf.obj_ndotl[band][sel]
        radiance[sel] = np.clip(col, 0, 1) * shade[:, None]
    rr, cc = np.nonzero(obj)
    display[band][rr, cc] = camera_response(radiance[rr, cc], (rr + band.start).astype(np.float32), cc.astype(np.float32), buf.t.shape, light.exposure, light.white_balance)


def _dropout_prone(scene: Scene, buf: _Buffers, d: np.ndarray) -> np.ndarray:
    """Pixels where the stereo matcher tends to fail: dark or glossy objects,
    reflections on indoor floors, foliage."""
    out = np.zeros(buf.t.shape, bool)
    for k, o in enumerate(scene.objects, start=1):
        if o.dark or float(np.mean(o.colour)) < 0.15:
            out |= buf.obj == k
        elif o.glossy:
            sel = buf.obj == k
            out[sel] = hash01(np.flatnonzero(sel) // 7, np.zeros(int(sel.sum()), np.int64), k) < 0.4
    if scene.ground_kind == "indoor":  # reflections, on a 4x coarser grid
        t4 = np.where(np.isfinite(buf.t[::4, ::4]), buf.t[::4, ::4], 0)
        d4 = d[::4, ::4]
        refl = sample_noise(t4 * d4[..., 0], t4 * d4[..., 2], 3.0, 17) > 0.75
        refl = cv2.resize(refl.astype(np.uint8), (buf.t.shape[1], buf.t.shape[0]), interpolation=cv2.INTER_NEAREST) > 0
        out |= refl & (buf.surface == GROUND)
    if scene.far.kind == "vegetation":
        out |= (buf.surface == FAR) & (np.add.outer(np.arange(buf.t.shape[0]) // 5, np.arange(buf.t.shape[1]) // 5) % 3 == 0)
    return out


# --------------------------------------------------------------------------- datasets
# zlib level 1; for colour Huffman coding after the "sub" filter, for depth and
# labels no filter: about 2x faster than OpenCV's default at 10-20 % larger files.
_FAST_PNG_RGB = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
                 cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]
_FAST_PNG_DEPTH = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
def _write_frame(args: tuple[int, int, Path, SynthConfig]) -> str:
    index, seed, out, config = args
    scene = sample_scene(seed, config.ranges)
    frame = render_frame(scene, config)
    name = f"synth{index:05d}.png"
    write_png(out / "rgb" / name, frame["rgb"], rgb=True, params=_FAST_PNG_RGB)
    write_png(out / "depth_u16" / name, frame["depth_mm"], params=_FAST_PNG_DEPTH)
    write_png(out / "depth_u8" / name, frame["depth_u8"], params=_FAST_PNG_DEPTH)
    write_png(out / "label" / name, frame["label"], params=_FAST_PNG_DEPTH)
    write_json(out / "scene" / f"synth{index:05d}.json", {"name": name, **frame["record"]})
    return name


def generate_dataset(
    out_dir: str | Path,
    n: int,
    seed: int = 0,
    workers: int = 1,
    config: SynthConfig = SynthConfig(),
    progress: bool = True,
    splits: tuple[float, float, float] = (0.7, 0.15, 0.15),
) -> list[str]:
    """Render ``n`` frames into ``out_dir`` in the GMRPD layout with split lists.

    Frame ``i`` uses the scene of seed ``seed * 1_000_003 + i``, so a dataset is
    identical for the same seed whatever the number of workers.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(i, seed * 1_000_003 + i, out, config) for i in range(n)]
    names = run_in_workers(_write_frame, tasks, workers, "synthesising", progress)
    n_train = int(round(splits[0] * n))
    n_val = int(round(splits[1] * n))
    for split, part in (("train", names[:n_train]), ("val", names[n_train : n_train + n_val]), ("test", names[n_train + n_val :])):
        (out / f"{split}.txt").write_text("".join(Path(p).stem + "\n" for p in part))
    return names
