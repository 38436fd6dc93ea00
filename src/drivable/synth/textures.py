"""Procedural surface colours: ground textures of the kinds in the real frames
(tiles, bricks, concrete, asphalt, indoor floor), grass, walls, vegetation.

Textures are functions of metric surface coordinates, so they shrink with
distance as real ones do.  Noise comes from one tileable value-noise image
sampled with bilinear interpolation.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

__all__ = ["noise_texture", "sample_noise", "ground_albedo", "GROUND_KINDS", "hash01"]

GROUND_KINDS = ("tiles", "bricks", "concrete", "asphalt", "indoor")
NOISE_SIZE = 256


@lru_cache(maxsize=4)
def noise_texture(seed: int = 12345) -> np.ndarray:
    """A tileable fractal value-noise image in [-1, 1] (float32)."""
    rng = np.random.default_rng(seed)
    out = np.zeros((NOISE_SIZE, NOISE_SIZE), np.float32)
    amp, total = 1.0, 0.0
    for cells in (4, 8, 16, 32, 64, 128):
        grid = rng.standard_normal((cells, cells)).astype(np.float32)
        tiled = np.tile(grid, (3, 3))
        big = cv2.resize(tiled, (3 * NOISE_SIZE, 3 * NOISE_SIZE), interpolation=cv2.INTER_CUBIC)
        out += amp * big[NOISE_SIZE : 2 * NOISE_SIZE, NOISE_SIZE : 2 * NOISE_SIZE]
        total += amp
        amp *= 0.6
    out /= total
    return np.clip(out / (3 * out.std()), -1, 1)


def sample_noise(u: np.ndarray, v: np.ndarray, scale: float, offset: float = 0.0) -> np.ndarray:
    """Noise at finite metric coordinates (u, v); one texture tile spans ``scale`` metres."""
    tex = noise_texture()
    f = np.float32(NOISE_SIZE / scale)
    mx = np.asarray(u, np.float32) * f + np.float32(offset * 97.0)
    my = np.asarray(v, np.float32) * f + np.float32(offset * 53.0)
    if mx.ndim == 2 and mx.shape[1] < 32767:  # remap takes 2-D maps narrower than 32767
        return cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    shape, n, width = mx.shape, mx.size, 2048
    pad = (-n) % width
    mx = np.pad(mx.ravel(), (0, pad)).reshape(-1, width)
    my = np.pad(my.ravel(), (0, pad)).reshape(-1, width)
    out = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.ravel()[:n].reshape(shape)


def hash01(i: np.ndarray, j: np.ndarray, salt: int = 0) -> np.ndarray:
    """A cheap deterministic hash of integer cell coordinates to [0, 1)."""
    h = (i.astype(np.int64) * 73856093) ^ (j.astype(np.int64) * 19349663) ^ (salt * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFF).astype(np.float32) / 65536.0


def _lines(coord: np.ndarray, period: float, width: float) -> np.ndarray:
    """1 on the joints of a grid of the given period (soft-edged), else 0."""
    f = np.mod(coord, period)
    dist = np.minimum(f, period - f)
    return np.clip(1.0 - dist / (width / 2), 0.0, 1.0)


def ground_albedo(kind: str, x: np.ndarray, z: np.ndarray, base: np.ndarray, p: dict) -> np.ndarray:
    """RGB albedo in [0, 1] of ground points at metric (x, z) (arrays of any
    shape); ``base`` the mean colour."""
    fine = sample_noise(x, z, 0.6, p.get("salt", 0))
    if x.ndim == 2:  # low-frequency: a 4x coarser grid is enough
        coarse = cv2.resize(sample_noise(x[::4, ::4], z[::4, ::4], 9.0, p.get("salt", 0) + 1), (x.shape[1], x.shape[0]), interpolation=cv2.INTER_LINEAR)
    else:
        coarse = sample_noise(x, z, 9.0, p.get("salt", 0) + 1)
    if kind == "tiles":
        s = p["tile"]
        i, j = np.floor(x / s), np.floor(z / s)
        jitter = (hash01(i, j, 1) - 0.5) * p["jitter"]
        alt = (hash01(i, j, 2) < p.get("alt_share", 0.0))[..., None]
        col = np.where(alt, np.asarray(p.get("alt_colour", base), np.float32), base)
        col = col * (1 + jitter[..., None] + 0.15 * fine[..., None] + 0.15 * coarse[..., None])
        joint = np.maximum(_lines(x, s, p["joint"]), _lines(z, s, p["joint"]))[..., None]
        col = col * (1 - joint) + joint * np.asarray(p["joint_colour"], np.float32)
    elif kind == "bricks":
        bw, bh = p["brick"], p["brick"] / 2
        row = np.floor(z / bh)
        xs = x + (np.mod(row, 2) * 0.5 * bw)
        col_i = np.floor(xs / bw)
        jitter = (hash01(col_i, row, 3) - 0.5) * p["jitter"]
        col = base * (1 + jitter[..., None] + 0.2 * fine[..., None] + 0.15 * coarse[..., None])
        joint = np.maximum(_lines(xs, bw, p["joint"]), _lines(z, bh, p["joint"]))[..., None]
        col = col * (1 - joint) + joint * np.asarray(p["joint_colour"], np.float32)
    elif kind == "concrete":
        streak = sample_noise(x * 0.15, z * 4.0, 1.0, p.get("salt", 0) + 2)
        col = base * (1 + 0.2 * fine[..., None] + 0.25 * coarse[..., None] + 0.12 * streak[..., None])
        joint = _lines(z, p["slab"], p["joint"])[..., None] * 0.6
        col = col * (1 - joint * 0.5)
    elif kind == "asphalt":
        speck = sample_noise(x * 4.0, z * 4.0, 0.5, p.get("salt", 0) + 3)
        col = base * (1 + 0.35 * speck[..., None] + 0.2 * coarse[..., None])
    else:  # indoor floor: large light tiles, faint
        s = p["tile"]
        i, j = np.floor(x / s), np.floor(z / s)
        jitter = (hash01(i, j, 4) - 0.5) * p["jitter"]
        col = base * (1 + 0.5 * jitter[..., None] + 0.06 * fine[..., None] + 0.1 * coarse[..., None])
        joint = np.maximum(_lines(x, s, p["joint"]), _lines(z, s, p["joint"]))[..., None]
        col = col * (1 - 0.3 * joint)
    return np.clip(col, 0.0, 1.0).astype(np.float32)
