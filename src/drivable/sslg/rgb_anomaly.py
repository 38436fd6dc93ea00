"""Stages I and II of Fig. 3: the RGB anomaly map (Algorithm 1) and its final form.

Pixels whose Lab colour differs from a strongly blurred version of the image
stand out from their surroundings; inside the drivable area those are road
anomaly candidates.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from ..masks import check_map, check_mask
from . import matlab_compat as mc
from ..kernels import clipped_inside, squared_distance

__all__ = ["lab_image", "gaussian_kernel_1d", "rgb_anomaly_original", "rgb_anomaly_map", "rgb_anomaly_final"]


def lab_image(rgb: np.ndarray, exact: bool = True) -> np.ndarray:
    """CIE Lab (D65) of a uint8 RGB image as float32.

    ``exact`` follows MATLAB ``rgb2lab``; otherwise OpenCV's 8-bit conversion is
    used and rescaled (L 0..100, a/b centred), about 10x faster and within about
    0.5 units.
    """
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an HxWx3 uint8 RGB image, got {rgb.dtype} {rgb.shape}")
    if exact:
        return mc.rgb2lab(rgb)
    return cv2.LUT(cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB), _LAB8_TO_FLOAT)


# OpenCV's 8-bit Lab stores L * 255 / 100 and a + 128, b + 128.
_LAB8_TO_FLOAT = np.stack(
    [np.arange(256) * (100.0 / 255.0), np.arange(256) - 128.0, np.arange(256) - 128.0], axis=-1
).astype(np.float32).reshape(256, 1, 3)


MIN_SURROUND_WEIGHT = np.float32(1e-3)
"""Normalised convolution: a pixel with less drivable area around it than this
(as a blurred share) is compared with this much, not divided by ~0."""


def gaussian_kernel_1d(size: int, sigma: float) -> np.ndarray:
    """MATLAB ``fspecial('gaussian', [1 size], sigma)`` (even sizes allowed)."""
    x = np.arange(size, dtype=np.float64) - (size - 1) / 2.0
    h = np.exp(-(x**2) / (2 * sigma**2))
    h[h < np.finfo(np.float64).eps * h.max()] = 0
    return h / h.sum()


def _blur(image: np.ndarray, sigma: float, ksize: int) -> np.ndarray:
    k = gaussian_kernel_1d(ksize, sigma).astype(np.float32)
    anchor = (ksize + 1) // 2 - 1  # MATLAB imfilter's centre for even kernels
    return cv2.sepFilter2D(image, cv2.CV_32F, k, k, anchor=(anchor, anchor), borderType=cv2.BORDER_REPLICATE)


def rgb_anomaly_original(
    lab: np.ndarray,
    *,
    sigma_scale: float = 12.0,
    kernel_factor: float = 3.0,
    downsample: int = 1,
    surround: np.ndarray | None = None,
) -> np.ndarray:
    """Algorithm 1: ``R_o = ||L - G(L)||^2`` with ``sigma = min(h, w) / sigma_scale``
    (rounded, as the reference) and a ``kernel_factor * sigma`` wide Gaussian.

    ``downsample > 1`` computes the blur G(L) on an area-averaged image that
    much smaller (sigma and kernel shrunk alike) and interpolates it back: the
    blur is so wide that this changes R_o by well under 1 %, at a fraction of the
    cost.  The difference itself is always taken at full resolution.

    ``surround`` (a mask) makes G(L) a normalised convolution over the masked
    pixels only, ``G(L * m) / G(m)``: each pixel is compared with the colour of
    the surrounding drivable area instead of everything around it (sky and
    walls next to the far edge of the ground would otherwise stand out).
    """
    if lab.ndim != 3 or lab.shape[2] != 3:
        raise ValueError(f"expected an HxWx3 Lab image, got shape {lab.shape}")
    h, w = lab.shape[:2]
    sigma = max(int(mc.round_half_away(min(h, w) / sigma_scale)), 1)
    size = (w // downsample, h // downsample) if downsample > 1 else (w, h)
    src = cv2.resize(lab, size, interpolation=cv2.INTER_AREA) if downsample > 1 else lab
    s = sigma / downsample
    ksize = max(int(round(kernel_factor * s)), 1)
    if surround is not None:
        m = surround.astype(np.float32)
        if downsample > 1:
            m = cv2.resize(m, size, interpolation=cv2.INTER_AREA)
        weight = _blur(m, s, ksize)
        blurred = _blur(src * m[..., None], s, ksize) / np.maximum(weight, MIN_SURROUND_WEIGHT)[..., None]
    else:
        blurred = _blur(src, s, ksize)
    if downsample > 1:
        blurred = cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR)
    return squared_distance(lab, blurred)


def rgb_anomaly_map(
    rgb: np.ndarray,
    *,
    sigma_scale: float = 12.0,
    kernel_factor: float = 3.0,
    exact_lab: bool = True,
    work_scale: int = 1,
    blur_downsample: int = 1,
    surround: np.ndarray | None = None,
) -> np.ndarray:
    """Algorithm 1 on a uint8 RGB image, optionally computed ``work_scale`` times
    smaller (sigma follows the image size, as the algorithm defines it) and
    interpolated back to the input size; ``surround`` as in
    :func:`rgb_anomaly_original`.

    Examples
    --------
    A red square on grey stands out, the grey far from it does not:

    >>> rgb = np.full((96, 128, 3), 128, np.uint8); rgb[40:50, 60:70] = (200, 30, 30)
    >>> ro = rgb_anomaly_map(rgb)
    >>> bool(ro[45, 65] > 1000), bool(ro[5, 5] < 1)
    (True, True)
    """
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an HxWx3 uint8 RGB image, got {getattr(rgb, 'dtype', type(rgb))} {getattr(rgb, 'shape', '')}")
    h, w = rgb.shape[:2]
    if work_scale > 1:
        size = (w // work_scale, h // work_scale)
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
        if surround is not None:
            surround = cv2.resize(surround.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    ro = rgb_anomaly_original(
        lab_image(rgb, exact_lab), sigma_scale=sigma_scale, kernel_factor=kernel_factor, downsample=blur_downsample, surround=surround
    )
    if work_scale > 1:
        ro = cv2.resize(ro, (w, h), interpolation=cv2.INTER_LINEAR)
    return ro


def rgb_anomaly_final(
    original: np.ndarray,
    region: np.ndarray,
    *,
    normalisation: Literal["global", "row", "colour"] = "global",
    delta_e: float = 30.0,
) -> np.ndarray:
    """Stage II: R_f, the original map kept inside ``region`` and normalised to [0, 1].

    ``"global"`` min-max normalises the whole map (the paper); ``"row"`` every row
    on its own (MATLAB ``mapminmax``, the reference demo's quirk);
    ``"colour"`` divides by ``delta_e ** 2`` and clips: R_f = 1 for a colour
    difference of ``delta_e`` CIELAB units or more, whatever else the frame
    holds (min-max normalisation makes the most contrasting pixel of every
    frame, even one without any anomaly, equal to 1).

    Examples
    --------
    >>> ro = np.array([[0.0, 800.0, 3200.0]], np.float32); inside = np.array([[True, True, False]])
    >>> rgb_anomaly_final(ro, inside, normalisation="colour", delta_e=40.0).tolist()
    [[0.0, 0.5, 0.0]]
    >>> rgb_anomaly_final(ro, inside).tolist()
    [[0.0, 1.0, 0.0]]
    """
    region = check_mask(region, "region", check_map(original, "R_o").shape)
    if normalisation == "colour":
        return clipped_inside(original, region, 1.0 / delta_e**2)
    original = np.asarray(original, np.float32)
    if normalisation == "row":
        return mc.mapminmax_rows(original, region)
    r = np.where(region, original, np.float32(0))
    lo, hi = r.min(), r.max()
    return (r - lo) / (hi - lo) if hi > lo else np.zeros_like(r)
