"""The paper's baselines, each a method of its own (not the label generator):
EVD (drivable area from an enhanced v-disparity map, Table II) and NLPR (RGB-D
salient objects as road anomalies, Table III).

``BASELINES`` maps a name to ``f(rgb, depth_mm, camera, geometry) ->``
:class:`BaselineResult`, the way ``drivable baseline NAME`` calls it.
"""

from __future__ import annotations

import numpy as np

from ..geometry import CameraModel, FrameGeometry
from ..sslg.mounting import turned_back, upright_frame
from .evd import EVDParams, evd_label
from .nlpr import NLPRParams, nlpr_label
from .result import BaselineResult

__all__ = ["BASELINES", "BASELINE_PARAMS", "BaselineResult", "EVDParams", "NLPRParams", "evd_label", "nlpr_label", "label_baseline"]

BASELINES = {"evd": evd_label, "nlpr": nlpr_label}
BASELINE_PARAMS = {"evd": EVDParams(), "nlpr": NLPRParams()}
"""The settings each baseline runs with (recorded in its output's manifest)."""


def label_baseline(name: str, rgb: np.ndarray, depth_mm: np.ndarray, camera: CameraModel, geometry: FrameGeometry) -> BaselineResult:
    """The baseline ``name`` on one frame, as ``drivable baseline`` runs it: a camera
    mounted rolled (upside down, on its side) has its frame turned upright first and the result turned
    back (:mod:`~drivable.sslg.mounting`), as the label generator does."""
    label = BASELINES[name]
    if not camera.mounted_roll:
        return label(rgb, depth_mm, camera, geometry)
    rgb, depth_mm, upright, upright_geometry = upright_frame(rgb, depth_mm, camera, geometry)
    return turned_back(label(rgb, depth_mm, upright, upright_geometry), camera.mounted_roll)
