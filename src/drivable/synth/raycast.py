"""Ray intersection with the primitives of a synthetic scene.

Coordinates are the *ground frame*: x right, y down, z forward along the
ground, the camera at the origin and the flat ground at ``y = camera height``.
Rays are ``t * d`` with ``d`` the camera ray rotated into this frame, so ``t``
is the camera-frame depth Z.  Primitives are intersected in their own frame
(origin at the base centre on the ground, y up).  Every function takes ray
origins and directions as ``(N, 3)`` arrays (an origin may be one point) and
returns ``(t, normal)``: ``t`` is ``inf`` where the ray misses, ``normal`` the
unit outward normal in the primitive's frame (zero where it misses).
"""

from __future__ import annotations

import numpy as np

__all__ = ["hit_box", "hit_cylinder", "hit_frustum", "hit_ellipsoid", "to_local", "from_local_normal"]

_INF = np.float32(np.inf)


def to_local(origin: np.ndarray, d: np.ndarray, base: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Ray origin(s) and directions in an object's frame: origin at the base
    centre on the ground, x/z turned by ``yaw`` about the vertical, y *up*."""
    c, s = np.float32(np.cos(yaw)), np.float32(np.sin(yaw))
    m = np.array([[c, 0, -s], [0, -1, 0], [s, 0, c]], np.float32)  # row vectors: v @ m
    return (np.asarray(origin, np.float32) - base) @ m, d @ m


def from_local_normal(n: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.float32(np.cos(yaw)), np.float32(np.sin(yaw))
    m = np.array([[c, 0, s], [0, -1, 0], [-s, 0, c]], np.float32)
    return n @ m


def _bcast(o: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    o = np.broadcast_to(o, (n, 3))
    return o[:, 0], o[:, 1], o[:, 2]


def hit_box(o: np.ndarray, d: np.ndarray, half: tuple[float, float, float], height: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box ``|x| <= hx, 0 <= y <= height, |z| <= hz`` in local coordinates."""
    n = d.shape[0]
    lo = np.array([-half[0], 0.0, -half[2]], np.float32)
    hi = np.array([half[0], height, half[2]], np.float32)
    ob = np.broadcast_to(o, (n, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.float32(1.0) / d
        t1, t2 = (lo - ob) * inv, (hi - ob) * inv
    tn, tf = np.fmin(t1, t2), np.fmax(t1, t2)
    tmin = np.fmax(np.fmax(tn[:, 0], tn[:, 1]), tn[:, 2])
    tmax = np.fmin(np.fmin(tf[:, 0], tf[:, 1]), tf[:, 2])
    hit = (tmax >= tmin) & (tmin > 0)
    t = np.where(hit, tmin, _INF)
    normal = np.zeros((n, 3), np.float32)
    idx = np.flatnonzero(hit)
    if idx.size:
        axis = tn[idx].argmax(axis=1)
        normal[idx, axis] = -np.sign(d[idx, axis])
    return t, normal


def _quadratic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    disc = b * b - 4 * a * c
    ok = (disc >= 0) & (np.abs(a) > 1e-12)
    sq = np.sqrt(np.where(ok, disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, np.float32(0.5) / a, np.float32(0))
    t0 = np.where(ok, (-b - sq) * inv, _INF)
    t1 = np.where(ok, (-b + sq) * inv, _INF)
    return np.fmin(t0, t1), np.fmax(t0, t1)


def hit_frustum(o: np.ndarray, d: np.ndarray, r_base: float, r_top: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertical frustum (a cylinder when the radii are equal, a cone when
    ``r_top`` is 0) standing on the ground, with its top cap."""
    n = d.shape[0]
    k = np.float32((r_top - r_base) / height)
    ox, oy, oz = _bcast(o, n)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    rb = np.float32(r_base) + k * oy
    a = dx * dx + dz * dz - (k * dy) ** 2
    b = 2 * (ox * dx + oz * dz - rb * k * dy)
    c = ox * ox + oz * oz - rb * rb
    t = np.full(n, _INF, np.float32)
    with np.errstate(invalid="ignore"):
        for root in _quadratic_roots(a, b, c):
            y = oy + root * dy
            ok = (root > 0) & (y >= 0) & (y <= height) & (root < t)
            t = np.where(ok, root, t)
        cap = np.zeros(n, bool)
        if r_top > 0:
            with np.errstate(divide="ignore"):
                tc = (np.float32(height) - oy) / dy
            px, pz = ox + tc * dx, oz + tc * dz
            cap = (tc > 0) & (px * px + pz * pz <= r_top * r_top) & (tc < t)
            t = np.where(cap, tc, t)
    normal = np.zeros((n, 3), np.float32)
    idx = np.flatnonzero(np.isfinite(t))
    if idx.size:
        ti = t[idx]
        px, pz = ox[idx] + ti * dx[idx], oz[idx] + ti * dz[idx]
        r = np.maximum(np.hypot(px, pz), 1e-6)
        nv = np.stack([px / r, np.full_like(px, -k), pz / r], axis=1)
        nv /= np.linalg.norm(nv, axis=1, keepdims=True)
        nv[cap[idx]] = (0.0, 1.0, 0.0)
        normal[idx] = nv
    return t, normal


def hit_cylinder(o: np.ndarray, d: np.ndarray, radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    return hit_frustum(o, d, radius, radius, height)


def hit_ellipsoid(o: np.ndarray, d: np.ndarray, axes: tuple[float, float, float], centre_y: float) -> tuple[np.ndarray, np.ndarray]:
    """Ellipsoid with semi-axes ``axes`` (x, y, z) centred ``centre_y`` above the
    ground, cut by the ground (a bag, a stone half sunk into the ground)."""
    n = d.shape[0]
    s = np.array([1 / axes[0], 1 / axes[1], 1 / axes[2]], np.float32)
    oc = np.broadcast_to(np.asarray(o, np.float32) - np.array([0.0, centre_y, 0.0], np.float32), (n, 3))
    os_, ds = oc * s, d * s
    a = np.einsum("ij,ij->i", ds, ds)
    b = 2 * np.einsum("ij,ij->i", os_, ds)
    c = np.einsum("ij,ij->i", os_, os_) - 1
    t = np.full(n, _INF, np.float32)
    with np.errstate(invalid="ignore"):
        for root in _quadratic_roots(a, b, c):
            y = oc[:, 1] + root * d[:, 1] + np.float32(centre_y)
            t = np.where((root > 0) & (y >= 0) & (root < t), root, t)
    normal = np.zeros((n, 3), np.float32)
    idx = np.flatnonzero(np.isfinite(t))
    if idx.size:
        p = oc[idx] + t[idx, None] * d[idx]
        nv = p * (s * s)
        normal[idx] = nv / np.maximum(np.linalg.norm(nv, axis=1, keepdims=True), 1e-9)
    return t, normal
