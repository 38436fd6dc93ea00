"""Bringing a full-size RGB-D frame into the processing geometry: crop, resize,
and the disparity of Eq. (4), in the way each mode's ``resize`` setting asks.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameError, FrameGeometry, check_rgbd, disparity_camera
from . import matlab_compat as mc
from ..kernels import lookup_depth, lookup_u16, rounded_disparity
from .params import DEFAULT, SSLGParams

__all__ = ["PreparedFrame", "prepare_frame"]

ALL_INVALID = "all depth is invalid (0 or beyond the camera's range)"


@dataclass
class PreparedFrame:
    """A frame in the processing geometry."""

    rgb: np.ndarray
    """uint8 RGB, processing size."""
    disparity: np.ndarray
    """float32 disparity (full-resolution pixels), NaN where invalid."""
    disparity_int: np.ndarray
    """int32 disparity for the v-disparity map and the line band; -1 where ignored."""


def _rounded(disparity: np.ndarray) -> np.ndarray:
    """int32 rounded disparity; -1 where the disparity is NaN or not positive."""
    ok = disparity > 0
    return np.where(ok, np.rint(np.where(ok, disparity, 0)), -1).astype(np.int32)


@functools.lru_cache(maxsize=16)
def _lookup_tables(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """``_prepare_fast``'s disparity (NaN where invalid) and rounded disparity
    (-1 where invalid) of every uint16 depth."""
    disparity = camera.disparity_from_depth(np.arange(65536, dtype=np.uint16))
    invalid = disparity == 0
    rounded = (disparity + 0.5).astype(np.int32)
    rounded[invalid] = -1
    disparity[invalid] = np.nan
    disparity.flags.writeable = rounded.flags.writeable = False
    return disparity, rounded


@functools.lru_cache(maxsize=16)
def _nearest_indices(in_len: int, out_len: int) -> np.ndarray:
    """The source index of every output pixel along one axis of OpenCV's
    nearest-neighbour resize (taken from OpenCV itself, on a line of indices)."""
    line = np.arange(in_len, dtype=np.float32)[None, :]  # (exact integers)
    index = cv2.resize(line, (out_len, 1), interpolation=cv2.INTER_NEAREST)[0].astype(np.int32)
    index.flags.writeable = False
    return index


def _prepare_fast(rgb: np.ndarray, depth: np.ndarray, camera: CameraModel, geometry: FrameGeometry) -> PreparedFrame:
    """Bilinear RGB, nearest-neighbour depth (no mixing across depth edges)."""
    size = (geometry.proc_width, geometry.proc_height)
    rgb_p = cv2.resize(geometry.crop(rgb), size, interpolation=cv2.INTER_LINEAR)
    if depth.dtype == np.uint16:  # (the nearest pixel's two table lookups, in one pass)
        rows, cols = _nearest_indices(depth.shape[0], size[1]), _nearest_indices(depth.shape[1], size[0])
        disparity, d_int, top = lookup_depth(depth, *_lookup_tables(camera), rows, cols)
        if top < 0:
            raise FrameError(ALL_INVALID)
        return PreparedFrame(rgb_p, disparity, d_int)
    depth_p = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
    disparity = camera.disparity_from_depth(depth_p)
    invalid = disparity == 0
    if invalid.all():
        raise FrameError(ALL_INVALID)
    d_int = (disparity + 0.5).astype(np.int32)
    d_int[invalid] = -1
    disparity[invalid] = np.nan
    return PreparedFrame(rgb_p, disparity, d_int)


@functools.lru_cache(maxsize=16)
def _matlab_disparity_table(camera: CameraModel) -> np.ndarray:
    """The demo's float64 disparity ``fb / Z`` of every uint16 depth, infinite where Z is invalid."""
    depth = np.arange(65536, dtype=np.float64)
    with np.errstate(divide="ignore"):
        table = np.where(camera.valid_depth(depth), camera.fb / depth, np.inf)
    table.flags.writeable = False
    return table


def _prepare_matlab(rgb: np.ndarray, depth: np.ndarray, valid: np.ndarray | None, camera: CameraModel, geometry: FrameGeometry) -> PreparedFrame:
    """The demo: bicubic antialiased resize of RGB and of the disparity, infinite
    where depth is invalid (NaN spreads around holes, the rest counts as 0)."""
    out_shape = geometry.proc_shape
    rgb_p = mc.imresize_bicubic(geometry.crop(rgb), out_shape)
    if depth.dtype == np.uint16:  # (the same float64 quotients, by table)
        disp_full, any_valid = lookup_u16(_matlab_disparity_table(camera), depth)
        if not any_valid:
            raise FrameError(ALL_INVALID)
    else:
        with np.errstate(divide="ignore"):
            disp_full = np.where(valid, camera.fb / depth.astype(np.float64), np.inf)
    disparity, d_int = rounded_disparity(mc.imresize_bicubic(disp_full, out_shape))  # (the demo's quirk: -inf/inf -> 0)
    return PreparedFrame(rgb_p, disparity, d_int)


def _prepare_area(rgb: np.ndarray, depth: np.ndarray, valid: np.ndarray, camera: CameraModel, geometry: FrameGeometry) -> PreparedFrame:
    """Area-averaged RGB and a valid-only area average of the disparity."""
    rgb_p = geometry.area_to_proc(rgb)
    size = (geometry.proc_width, geometry.proc_height)
    both = np.empty(depth.shape + (2,), np.float32)  # (one resize of two channels costs what one of one does)
    both[..., 0], both[..., 1] = camera.disparity_from_depth(depth), valid
    resized = cv2.resize(both, size, interpolation=cv2.INTER_AREA)
    s, w = resized[..., 0], resized[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(w > 0.5, s / w, np.nan).astype(np.float32)
    return PreparedFrame(rgb_p, disparity, _rounded(disparity))


def prepare_frame(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
) -> PreparedFrame:
    """Validate a full-size frame (as :func:`~drivable.sslg.pipeline.generate_label`
    takes it), crop it and resize it to the processing geometry, with the
    resampling ``params.resize`` picks (``fast``, ``area``, ``matlab``).
    Depth 0 and beyond ``camera.max_depth_mm`` is invalid; :class:`FrameError`
    for bad input or a frame without any valid depth."""
    check_rgbd(rgb, depth_mm, geometry)
    camera = disparity_camera(camera, geometry)
    depth = geometry.crop(depth_mm)
    if params.resize == "fast":
        return _prepare_fast(rgb, depth, camera, geometry)
    valid = None if params.resize == "matlab" and depth.dtype == np.uint16 else camera.valid_depth(depth)  # (its table says)
    if valid is not None and not valid.any():
        raise FrameError(ALL_INVALID)
    prepare = _prepare_matlab if params.resize == "matlab" else _prepare_area
    frame = prepare(rgb, depth, valid, camera, geometry)
    if not np.isfinite(frame.disparity).any():
        raise FrameError("no valid depth left in the processing crop")
    return frame
