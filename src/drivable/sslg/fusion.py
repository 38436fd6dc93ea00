"""Stage VII of Fig. 3: fusion of the anomaly maps (Eq. 7) and the final
segmentation label generator (Algorithm 2).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..labels import ANOMALY, DRIVABLE, UNKNOWN
from ..masks import check_mask, hysteresis
from . import matlab_compat as mc

__all__ = ["fuse_anomaly_maps", "final_label"]


def fuse_anomaly_maps(rgb_final: np.ndarray, depth_final: np.ndarray, *, alpha: float = 0.5) -> np.ndarray:
    """Eq. (7): ``M_A = alpha * R_f + (1 - alpha) * D_f``.

    Examples
    --------
    >>> fuse_anomaly_maps(np.array([1.0, 0.0]), np.array([0.2, 0.6]), alpha=0.5).tolist()
    [0.6000000238418579, 0.30000001192092896]
    """
    if np.shape(rgb_final) != np.shape(depth_final):
        raise ValueError(f"R_f {np.shape(rgb_final)} and D_f {np.shape(depth_final)} differ in shape")
    fused = cv2.addWeighted(np.asarray(rgb_final, np.float32), alpha, np.asarray(depth_final, np.float32), 1.0 - alpha, 0.0)
    return fused.reshape(np.shape(rgb_final))


def final_label(
    fused: np.ndarray,
    drivable: np.ndarray,
    *,
    kappa: float = 0.3,
    inclusive: bool = False,
    median_size: int = 0,
    seed: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 2: anomaly where ``M_A > kappa``, else drivable where ``M_D``, else unknown.

    ``inclusive`` uses ``>=`` (the reference demo); ``median_size > 1`` cleans the
    anomaly mask with a zero-padded median first (the demo uses 5); ``seed``
    keeps only the anomaly components that hold a pixel with ``M_A >= seed``
    (hysteresis: a component needs one pixel that one modality is sure of).
    Returns ``(label uint8, anomaly mask)``.

    Examples
    --------
    >>> fused = np.array([[0.1, 0.4, 0.2]]); drivable = np.array([[True, True, False]])
    >>> final_label(fused, drivable, kappa=0.3)[0].tolist()
    [[1, 2, 0]]
    """
    drivable = check_mask(drivable, "drivable", np.shape(fused))
    anomaly = fused >= kappa if inclusive else fused > kappa
    if median_size > 1:
        anomaly = mc.medfilt2_binary(anomaly, median_size)
    if seed is not None:
        anomaly = hysteresis(anomaly, fused >= seed)
    label = np.full(fused.shape, UNKNOWN, np.uint8)
    label[drivable] = DRIVABLE
    label[anomaly] = ANOMALY
    return label, anomaly
