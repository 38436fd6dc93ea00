"""Depth pipeline, stages III and IV of Fig. 3: the v-disparity map and its
steerable filtering.

A horizontal plane ``Y = m`` in front of a camera pitched by ``theta`` projects to
the straight line ``disparity * m / b = V cos(theta) + f sin(theta)`` of the
v-disparity map (Eq. 5); a vertical plane ``Z = n`` to the near-vertical line of
Eq. (6).  The lines themselves are found in :mod:`drivable.sslg.lines`.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..masks import check_map
from ..kernels import row_histograms

__all__ = ["vdisparity_map", "steerable_responses", "filter_vdisparity"]


def vdisparity_map(disparity: np.ndarray, n_bins: int | None = None, column_step: int = 1) -> np.ndarray:
    """Stage III of Fig. 3: the histogram of the integer disparities of every row.

    Parameters
    ----------
    disparity : (H, W) array
        Integer disparities (any numeric dtype); NaN and negative values are ignored.
    n_bins : int, optional
        Number of disparity bins (default: the largest disparity + 1).
    column_step : int
        Count every ``column_step``-th column only and multiply the counts by
        it: an estimate of the same histogram from fewer pixels.

    Returns
    -------
    (H, n_bins) float32 array
        ``V[v, d]`` = number of pixels of row ``v`` with disparity ``d``.

    Examples
    --------
    >>> vdisparity_map(np.array([[1, 1, 2], [0, -1, 2]])).tolist()
    [[0.0, 2.0, 1.0], [1.0, 0.0, 1.0]]
    """
    disparity = check_map(disparity, "disparity")
    if column_step < 1:
        raise ValueError(f"column_step must be at least 1, got {column_step}")
    if np.issubdtype(disparity.dtype, np.integer):
        d = disparity.astype(np.int32, copy=False)
    else:
        d = np.where(np.isfinite(disparity), disparity, -1).astype(np.int32)
    top = int(d.max())  # (of every column: the map is as wide whatever the step)
    if n_bins is None:
        n_bins = max(top + 1, 1)
    counts = row_histograms(d, n_bins, column_step)
    return counts * np.float32(column_step) if column_step > 1 else counts


def _g2_kernels(sigma: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Separable factors of the second-derivative-of-Gaussian basis G2a, G2b, G2c."""
    half = max(int(np.floor(4 * sigma)), 1)
    x = np.arange(-half, half + 1, dtype=np.float64)
    g = np.exp(-(x**2) / (2 * sigma**2))
    norm = 1.0 / (sigma * np.sqrt(2 * np.pi))
    gxx = g * (x**2 / sigma**4 - 1 / sigma**2)
    gx = g * x / sigma**2
    # (kernel along columns x, kernel along rows y)
    return (gxx * norm, g), (gx * norm, gx), (g * norm, gxx)


def steerable_responses(
    vdis: np.ndarray, *, sigma: float = 3.0, angles_deg: tuple[float, ...] = (0.0, 45.0, 90.0)
) -> np.ndarray:
    """Stage IV of Fig. 3: the steerable filter with second derivatives of Gaussian
    as basis (Freeman and Adelson; Gao et al., the paper's [gao2011uv]).

    The oriented response is ``cos^2 t * I2a + sin^2 t * I2c - 2 cos t sin t * I2b``
    with the basis filtered by replicated-border correlation (as the reference).

    Returns
    -------
    (len(angles_deg), H, W) float32 array
    """
    src = np.ascontiguousarray(check_map(vdis, "v-disparity map"), np.float32)
    kernels = [(kx.astype(np.float32), ky.astype(np.float32)) for kx, ky in _g2_kernels(sigma)]
    i2a, i2b, i2c = (
        cv2.sepFilter2D(src, cv2.CV_32F, kx, ky, borderType=cv2.BORDER_REPLICATE) for kx, ky in kernels
    )
    out = np.empty((len(angles_deg),) + src.shape, np.float32)
    for k, a in enumerate(angles_deg):
        t = -np.deg2rad(a)
        c, s, cs = float(np.cos(t) ** 2), float(np.sin(t) ** 2), float(2 * np.cos(t) * np.sin(t))  # (Python floats: float32 stays)
        out[k] = cv2.addWeighted(i2a, c, i2c, s, 0.0)
        out[k] -= np.float32(cs) * i2b
    return out


def filter_vdisparity(
    vdis: np.ndarray,
    *,
    sigma: float = 3.0,
    angles_deg: tuple[float, ...] = (0.0, 45.0, 90.0),
    threshold: float = 30.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Stage IV of Fig. 3: keep the cells whose max-min steerable response exceeds ``threshold``.

    Returns
    -------
    spread : (H, W) float32 array
        The max-min response over ``angles_deg``.
    mask : (H, W) bool array
        The filtered v-disparity map, ``spread > threshold``.

    Examples
    --------
    The ground of a 640-pixel-wide image, one disparity per row, survives the
    filter; isolated counts do not:

    >>> v = np.zeros((60, 40), np.float32)
    >>> v[np.arange(60), 5 + np.arange(60) // 2] = 640.0
    >>> v[10, 35] = 20.0
    >>> _, mask = filter_vdisparity(v)
    >>> bool(mask[30, 20]), bool(mask[10, 35])
    (True, False)
    """
    resp = steerable_responses(vdis, sigma=sigma, angles_deg=angles_deg)
    spread = resp.max(axis=0) - resp.min(axis=0)
    return spread, spread > threshold
