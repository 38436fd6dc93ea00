"""A camera mounted rolled by a quarter turn (``CameraModel.mounted_roll``: upside
down, 180 deg, or on its side, 90 or 270): its frames are turned upright before
they are labelled, and the results turned back, so that every label, map and
anomaly box lies on the frame as recorded.

The v-disparity map of Fig. 3 wants the ground in the lower rows (Eq. 5: the
disparity of the ground grows with the image row); a camera hanging under a
shelf or an arm sees it in the upper ones, a camera on its side in the columns
at one side.  Turning its frame by 180 deg moves pixel ``(u, v)`` to
``(W-1-u, H-1-v)``; a camera on its right side (90) has its frame turned a
quarter clockwise, ``(u, v)`` to ``(H-1-v, u)``, one on its left side (270)
anticlockwise.  Each is the view of an upright camera whose principal point
(and, on a side, focal lengths and size) moved alike
(:meth:`~drivable.geometry.CameraModel.upright`), in the same crop of the
turned frame (:meth:`~drivable.geometry.FrameGeometry.turned`).  What the
frame's ground is said in (the v-disparity maps and lines, the plane's
coefficients per processing pixel) stays that of the upright frame; the
camera's roll is given as mounted (near the mounted roll).
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass

import cv2
import numpy as np

from ..geometry import CameraModel, FrameGeometry, check_rgbd

__all__ = ["turned", "turned_box", "upright_frame", "turned_back"]

NEW_ARRAYS = frozenset({"label", "rgb"})
"""What :func:`turned_back` turns into new arrays (written out, drawn on); the other
maps become views."""
UPRIGHT_MAPS = frozenset({"vdisparity", "steer_spread", "vdisparity_filtered", "enhanced_vdisparity"})
"""Maps over the upright frame's rows and the disparity, not over its pixels: left as they are."""
_CV2_TURNS = {90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}
_CV2_DTYPES = (np.uint8, np.uint16, np.int16, np.int32, np.float32, np.float64)


def _quarter(degrees: int) -> int:
    if degrees % 90:
        raise ValueError(f"frames are turned by quarter turns, not {degrees} deg")
    return degrees % 360


def turned(image: np.ndarray, degrees: int) -> np.ndarray:
    """``image`` (2-D, or 2-D with channels) turned clockwise by ``degrees`` (a
    multiple of 90; negative: anticlockwise), as a new array.  A camera mounted
    at ``mounted_roll`` has its frames turned upright by ``turned(image, mounted_roll)``
    and back by ``turned(image, -mounted_roll)``.

    >>> a = np.array([[1, 2, 3], [4, 5, 6]], np.uint16)
    >>> turned(a, 90).tolist(), turned(a, -90).tolist()
    ([[4, 1], [5, 2], [6, 3]], [[3, 6], [2, 5], [1, 4]])
    """
    degrees = _quarter(degrees)
    if degrees == 0:
        return image.copy()
    if image.dtype == bool:
        return turned(image.view(np.uint8), degrees).view(bool)
    if image.dtype in _CV2_DTYPES and image.ndim in (2, 3) and (image.ndim == 2 or image.shape[2] <= 4):
        return cv2.rotate(np.ascontiguousarray(image), _CV2_TURNS[degrees])
    return np.ascontiguousarray(_turned_view(image, degrees))


def _turned_view(image: np.ndarray, degrees: int) -> np.ndarray:
    """:func:`turned` as a view (``np.rot90`` turns anticlockwise)."""
    return np.rot90(image, k=-(_quarter(degrees) // 90))


def upright_frame(rgb: np.ndarray, depth_mm: np.ndarray, camera: CameraModel,
                  geometry: FrameGeometry) -> tuple[np.ndarray, np.ndarray, CameraModel, FrameGeometry]:
    """A frame of a camera mounted at a roll (``camera.mounted_roll``) turned
    upright, with the camera and the frame geometry that see it so (checked first:
    errors name the frame as recorded)."""
    check_rgbd(rgb, depth_mm, geometry)
    roll = camera.mounted_roll
    return turned(rgb, roll), turned(depth_mm, roll), camera.upright(), geometry.turned(roll)


def turned_box(box: list[int], shape: tuple[int, int], degrees: int) -> list[int]:
    """An ``[x, y, w, h]`` box of a frame of ``shape`` (rows, columns) once the
    frame is turned clockwise by ``degrees`` (see :func:`turned`).

    >>> turned_box([1, 0, 2, 1], (2, 3), 90)  # (the top row's right two pixels: the right column's lower two)
    [1, 1, 1, 2]
    """
    x, y, bw, bh = box
    h, w = shape
    degrees = _quarter(degrees)
    if degrees == 90:
        return [h - y - bh, x, bh, bw]
    if degrees == 180:
        return [w - x - bw, h - y - bh, bw, bh]
    if degrees == 270:
        return [y, w - x - bw, bh, bw]
    return [x, y, bw, bh]


def turned_back(result, mounted_roll: int = 180):
    """A result of a frame labelled upright (an ``SSLGResult`` or a
    ``BaselineResult``) turned back onto the frame as recorded by a camera mounted
    at ``mounted_roll``, in place: every map of the label's size, those of its
    prepared frame and of its ``maps``, the anomalies' boxes; the camera's roll as
    mounted.  The label and the colour image are new arrays, the other maps views
    of the upright ones (turning them all cost 3 ms a frame here).  Returns ``result``."""
    back = -mounted_roll
    shape = result.label.shape
    _turn_fields(result, shape, back)
    for record in getattr(result, "anomalies", None) or ():
        record["bbox_xywh"] = turned_box(record["bbox_xywh"], shape, back)
    pose = getattr(result, "camera_pose", None)
    if pose and "roll_deg" in pose:
        pose["roll_deg"] = (pose["roll_deg"] + mounted_roll + 180.0) % 360.0 - 180.0  # (the roll as mounted, in -180..180)
    return result


def _turn_fields(obj, shape: tuple[int, int], degrees: int) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.name in UPRIGHT_MAPS:
            continue
        if isinstance(value, np.ndarray) and value.shape[:2] == shape:
            setattr(obj, f.name, turned(value, degrees) if f.name in NEW_ARRAYS else _turned_view(value, degrees))
        elif is_dataclass(value) and not isinstance(value, type) and f.name == "frame":
            _turn_fields(value, shape, degrees)
        elif isinstance(value, dict) and f.name == "maps":
            for k, v in value.items():
                if k not in UPRIGHT_MAPS and isinstance(v, np.ndarray) and v.shape[:2] == shape:
                    value[k] = _turned_view(v, degrees)
