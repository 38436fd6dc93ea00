"""Stage VII of Fig. 3: fusion of the anomaly maps (Eq. 7) and the final
segmentation label generator (Algorithm 2).
"""

from __future__ import annotations

import numpy as np

from . import matlab_compat as mc
from .ground import hysteresis

__all__ = ["UNKNOWN", "DRIVABLE", "ANOMALY", "CLASS_NAMES", "fuse_anomaly_maps", "final_label"]

UNKNOWN, DRIVABLE, ANOMALY = 0, 1, 2
CLASS_NAMES = ("unknown", "drivable", "anomaly")


def fuse_anomaly_maps(rgb_final: np.ndarray, depth_final: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """Eq. (7): ``M_A = alpha * R_f + (1 - alpha) * D_f``."""
    return np.float32(alpha) * np.asarray(rgb_final, np.float32) + np.float32(1.0 - alpha) * np.asarray(
        depth_final, np.float32
    )


def final_label(
    fused: np.ndarray,
    drivable: np.ndarray,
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
    """
    anomaly = fused >= kappa if inclusive else fused > kappa
    if median_size > 1:
        anomaly = mc.medfilt2_binary(anomaly, median_size)
    if seed is not None:
        anomaly = hysteresis(anomaly, fused >= seed)
    label = np.full(fused.shape, UNKNOWN, np.uint8)
    label[drivable] = DRIVABLE
    label[anomaly] = ANOMALY
    return label, anomaly
