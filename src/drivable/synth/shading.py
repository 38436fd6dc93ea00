"""Shading a cast scene: surface albedo, sun and sky light, cast shadows and
contact darkening, through the camera's response; and where the stereo matcher
tends to lose depth (dark, glossy, reflective surfaces, foliage).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import CameraModel
from .cast import FAR, GRASS, GROUND, HEDGE, RAILING, ROAD, SKY, WALL, Surfaces, ground_y_at, hit_object, object_corners, project_roi
from .scene import Scene
from .sensor import camera_response
from .textures import ground_albedo, hash01, sample_noise

__all__ = ["background_display", "object_display", "dropout_prone"]


def _albedo_and_incidence(scene: Scene, surf: np.ndarray, p: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Surface colour and the cosine of the sun's incidence of every background pixel."""
    h = scene.pose.height_m
    px, py, pz = p[..., 0], p[..., 1], p[..., 2] + np.float32(scene.travel_m)  # (textures stay on the ground as the camera drives)
    albedo = np.zeros(surf.shape + (3,), np.float32)
    ndotl = np.zeros(surf.shape, np.float32)
    sel = surf == GROUND
    if sel.any():
        tex = ground_albedo(scene.ground_kind, px, pz, np.asarray(scene.ground_colour, np.float32), scene.ground_params)
        albedo[sel] = tex[sel]
        _paint_markings(scene, sel, px, pz, albedo)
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
    ndotl[(surf == GROUND) | (surf == GRASS) | (surf == ROAD)] = np.float32(-L[1])
    sel = surf == WALL
    if sel.any():
        left = px[sel] < 0
        cols = np.where(left[:, None], scene.left.colour, scene.right.colour).astype(np.float32)
        nz = sample_noise(pz, h - py, 3.0, 23)[sel]
        albedo[sel] = np.clip(cols * (1 + 0.08 * nz[:, None]), 0, 1)
        ndotl[sel] = np.clip(np.where(left, L[0], -L[0]), 0, None)
    _wall_details(scene, surf, p, albedo)
    sel = surf == HEDGE
    if sel.any():
        left = px[sel] < 0
        cols = np.where(left[:, None], scene.left.colour, scene.right.colour).astype(np.float32)
        albedo[sel] = np.clip(cols * (1 + 0.6 * sample_noise(pz, h - py, 1.2, 67)[sel][:, None]), 0, 1)
        ndotl[sel] = np.clip(np.where(left, L[0], -L[0]), 0, None) * 0.8 + 0.1
    sel = surf == RAILING
    if sel.any():
        col = scene.far.railing_colour if scene.far.railing is not None else scene.right.colour
        albedo[sel] = np.asarray(col, np.float32)
        ndotl[sel] = 0.5
    sel = surf == FAR
    if sel.any():
        albedo[sel] = _far_albedo(scene, px, h - py, sel)
        ndotl[sel] = np.clip(-L[2], 0, None)
    return albedo, ndotl


def _paint_markings(scene: Scene, ground: np.ndarray, px: np.ndarray, pz: np.ndarray, albedo: np.ndarray) -> None:
    """The scene's markings painted on the walkway (in place), worn a little."""
    for k, m in enumerate(scene.markings):
        if m.kind == "crossing":
            along = pz - np.float32(m.z)
            paint = (along >= 0) & (along < m.count * m.gap) & (np.mod(along, m.gap) < m.width)
            paint &= (px > -scene.left.distance) & (px < scene.right.distance)
        else:
            paint = np.abs(px - np.float32(m.x)) < m.width / 2
            if m.dash > 0:
                paint &= np.mod(pz - np.float32(m.z), m.dash + m.gap) < m.dash
        paint &= ground
        if paint.any():
            wear = 1 + 0.06 * sample_noise(px[paint], pz[paint], 0.3, 53 + k)
            albedo[paint] = np.clip(np.asarray(m.colour, np.float32) * wear[:, None], 0, 1)


def _wall_details(scene: Scene, surf: np.ndarray, p: np.ndarray, albedo: np.ndarray) -> None:
    """Skirting boards and door frames painted on the walls (in place)."""
    h = scene.pose.height_m
    for side, left in ((scene.left, True), (scene.right, False)):
        if side.kind != "wall" or not (side.skirting or side.doors):
            continue
        sel = (surf == WALL) & ((p[..., 0] < 0) == left)
        up, along = h - p[..., 1], p[..., 2] + np.float32(scene.travel_m)
        paint = np.zeros(surf.shape, bool)
        if side.skirting:
            paint |= sel & (up < side.skirting)
        if side.doors:
            paint |= sel & (np.mod(along, side.doors) < 0.1) & (up <= 2.1)
        albedo[paint] = np.asarray(side.skirting_colour, np.float32)


def _far_albedo(scene: Scene, px: np.ndarray, up: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """Colour of the backdrop: a building with windows, vegetation, or a wall."""
    base = np.asarray(scene.far.colour, np.float32)
    if scene.far.kind == "building":
        win = (np.mod(px[sel], 3.0) > 1.0) & (np.mod(up[sel], 3.2) > 1.2) & (up[sel] > 1.0)
        col = np.where(win[:, None], base * 0.35, base * (1 + 0.05 * sample_noise(px, up, 5.0, 29)[sel][:, None]))
    elif scene.far.kind == "vegetation":
        col = base * (1 + 0.6 * sample_noise(px, up, 1.5, 31)[sel][:, None])
    else:
        col = base * (1 + 0.06 * sample_noise(px, up, 4.0, 37)[sel][:, None])
    return np.clip(col, 0, 1)


def _object_shadows(scene: Scene, groundish: np.ndarray, p: np.ndarray, R: np.ndarray, camera: CameraModel, L: np.ndarray):
    """Cast shadows of the objects on the ground and their contact darkening
    (ambient occlusion), on the 2x coarser grid; ``(shadow, occlusion)``."""
    light = scene.light
    shadow = np.ones(groundish.shape, np.float32)
    occlusion = np.ones(groundish.shape, np.float32)
    el, az = np.deg2rad(light.elevation_deg), np.deg2rad(light.azimuth_deg)
    half_camera = camera.downscaled(2)
    for o in scene.objects:
        reach = o.height_m / max(np.tan(el), 0.3)
        corners = object_corners(scene, o)
        offset = -reach * np.array([np.sin(az), 0, np.cos(az)], np.float32)
        roi = project_roi(np.concatenate([corners, corners + offset]), R, half_camera)
        if roi is None or not groundish[roi].any():
            continue
        g = groundish[roi]
        pts = p[roi][g] - np.array([0, 0.002, 0], np.float32)
        if light.sun > 0:
            ts, _ = hit_object(scene, o, pts, np.broadcast_to(L, pts.shape).copy())
            sh = shadow[roi]
            sh[g] = np.where(np.isfinite(ts), np.float32(0.0), sh[g])
        c, s = np.cos(o.yaw), np.sin(o.yaw)
        lx = (pts[:, 0] - o.x) * c + (pts[:, 2] - o.z) * s
        lz = -(pts[:, 0] - o.x) * s + (pts[:, 2] - o.z) * c
        dist = np.maximum(np.abs(lx) / max(o.size_m[0] / 2, 0.02), np.abs(lz) / max(o.size_m[1] / 2, 0.02))
        oc = occlusion[roi]
        oc[g] = np.minimum(oc[g], 1.0 - 0.45 * np.clip(1.6 - dist, 0, 1) * min(1.0, o.height_m / 0.1))
    return shadow, occlusion


def background_display(scene: Scene, buf: Surfaces, d: np.ndarray, R: np.ndarray, camera: CameraModel, L: np.ndarray) -> np.ndarray:
    """Display values (0..255) of everything but the objects, computed on a 2x
    coarser grid and interpolated to full size: albedo x (ambient x occlusion +
    sun x shadow), through the camera's response."""
    light = scene.light
    t, surf, dd = buf.t[::2, ::2], buf.surface[::2, ::2], d[::2, ::2]
    shape = t.shape
    with np.errstate(invalid="ignore"):
        p = np.where(np.isfinite(t), t, 0)[..., None] * dd
    albedo, ndotl = _albedo_and_incidence(scene, surf, p, L)
    groundish = (surf == GROUND) | (surf == GRASS) | (surf == ROAD)
    shadow, occlusion = _object_shadows(scene, groundish, p, R, camera, L)
    if light.sun > 0:
        # shadows of things out of view (trees, buildings): soft patches on the ground
        patches = sample_noise(p[::2, ::2, 0], p[::2, ::2, 2], 12.0, 47 + scene.seed % 97)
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


def object_display(scene: Scene, buf: Surfaces, d: np.ndarray, L: np.ndarray, display: np.ndarray) -> None:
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
            up = ground_y_at(scene, o.z) - p[:, 1]
            collar = (up > o.height_m * 0.45) & (up < o.height_m * 0.63)
            col[collar] = 0.9
        shade = np.float32(light.ambient) + np.float32(light.sun) * buf.obj_ndotl[band][sel]
        radiance[sel] = np.clip(col, 0, 1) * shade[:, None]
    rr, cc = np.nonzero(obj)
    display[band][rr, cc] = camera_response(radiance[rr, cc], (rr + band.start).astype(np.float32), cc.astype(np.float32), buf.t.shape, light.exposure, light.white_balance)


def dropout_prone(scene: Scene, buf: Surfaces, d: np.ndarray) -> np.ndarray:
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
    leaves = buf.surface == HEDGE
    if leaves.any():
        out |= leaves & (np.add.outer(np.arange(buf.t.shape[0]) // 4, np.arange(buf.t.shape[1]) // 4) % 4 == 0)
    if scene.far.kind == "vegetation":
        out |= (buf.surface == FAR) & (np.add.outer(np.arange(buf.t.shape[0]) // 5, np.arange(buf.t.shape[1]) // 5) % 3 == 0)
    return out
