"""A camera mounted upside down (rolled by 180 deg, ``CameraModel.upside_down``):
its frames are turned upright before they are labelled, and the results turned
back, so that every label, map and anomaly box lies on the frame as recorded.

The v-disparity map of Fig. 3 wants the ground in the lower rows (Eq. 5: the
disparity of the ground grows with the image row), and a camera hanging under a
shelf or an arm sees it in the upper ones.  Turning its frame by 180 deg moves
pixel ``(u, v)`` to ``(W-1-u, H-1-v)``: the view of an upright camera whose
principal point moved alike (:meth:`~drivable.geometry.CameraModel.upright`),
in the same crop of the turned frame (:meth:`~drivable.geometry.FrameGeometry.turned`).
What the frame's ground is said in (the v-disparity maps and lines, the plane's
coefficients per processing pixel) stays that of the upright frame; the camera's
roll is given as mounted (near 180 deg).
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass

import cv2
import numpy as np

from ..geometry import CameraModel, FrameGeometry, check_rgbd

__all__ = ["turned_half", "upright_frame", "turned_back"]

NEW_ARRAYS = frozenset({"label", "rgb"})
"""What :func:`turned_back` turns into new arrays (written out, drawn on); the other
maps become views."""
UPRIGHT_MAPS = frozenset({"vdisparity", "steer_spread", "vdisparity_filtered", "enhanced_vdisparity"})
"""Maps over the upright frame's rows and the disparity, not over its pixels: left as they are."""


def turned_half(image: np.ndarray) -> np.ndarray:
    """``image`` (2-D, or 2-D with channels) turned by 180 deg, as a new array.

    >>> turned_half(np.array([[1, 2, 3], [4, 5, 6]], np.uint16)).tolist()
    [[6, 5, 4], [3, 2, 1]]
    """
    if image.dtype == bool:
        return turned_half(image.view(np.uint8)).view(bool)
    if image.dtype in (np.uint8, np.uint16, np.int16, np.int32, np.float32, np.float64) and image.ndim in (2, 3):
        return cv2.flip(np.ascontiguousarray(image), -1)
    return np.ascontiguousarray(image[::-1, ::-1])


def upright_frame(rgb: np.ndarray, depth_mm: np.ndarray, camera: CameraModel,
                  geometry: FrameGeometry) -> tuple[np.ndarray, np.ndarray, CameraModel, FrameGeometry]:
    """A frame of an upside-down camera turned upright, with the camera and the
    frame geometry that see it so (checked first: errors name the frame as recorded)."""
    check_rgbd(rgb, depth_mm, geometry)
    return turned_half(rgb), turned_half(depth_mm), camera.upright(), geometry.turned()


def turned_back(result):
    """A result of a frame labelled upright (an ``SSLGResult`` or a
    ``BaselineResult``) turned back onto the frame as recorded, in place: every
    map of the label's size, those of its prepared frame and of its ``maps``, the
    anomalies' boxes; the camera's roll as mounted.  The label and the colour
    image are new arrays, the other maps views of the upright ones (turning them
    all cost 3 ms a frame here).  Returns ``result``."""
    shape = result.label.shape
    _turn_fields(result, shape)
    h, w = shape
    for record in getattr(result, "anomalies", None) or ():
        x, y, bw, bh = record["bbox_xywh"]
        record["bbox_xywh"] = [w - x - bw, h - y - bh, bw, bh]
    pose = getattr(result, "camera_pose", None)
    if pose and "roll_deg" in pose:
        pose["roll_deg"] = (pose["roll_deg"] + 360.0) % 360.0 - 180.0  # (roll + 180, in -180..180)
    return result


def _turn_fields(obj, shape: tuple[int, int]) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.name in UPRIGHT_MAPS:
            continue
        if isinstance(value, np.ndarray) and value.shape[:2] == shape:
            setattr(obj, f.name, turned_half(value) if f.name in NEW_ARRAYS else value[::-1, ::-1])
        elif is_dataclass(value) and not isinstance(value, type) and f.name == "frame":
            _turn_fields(value, shape)
        elif isinstance(value, dict) and f.name == "maps":
            for k, v in value.items():
                if k not in UPRIGHT_MAPS and isinstance(v, np.ndarray) and v.shape[:2] == shape:
                    value[k] = v[::-1, ::-1]
