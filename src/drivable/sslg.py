"""The self-supervised label generator (SSLG, Fig. 3), stage by stage.

``generate_label`` runs the whole pipeline on one full-size RGB-D frame and
returns an :class:`SSLGResult` holding the label and every intermediate map, so
that figures and debugging need no second run.  Each stage is a plain function
of its own module; this module only wires them together.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from . import matlab_compat as mc
from .depth_anomaly import depth_anomaly_map, enclosed_holes, hole_components
from .drivable_area import anomaly_lines_mask, band_mask, drivable_from_line
from .fusion import CLASS_NAMES, UNKNOWN, final_label, fuse_anomaly_maps
from .geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameGeometry
from .ground import GroundPlane, describe_anomalies, fit_ground_plane, height_above_ground
from .params import DEFAULT, SSLGParams
from .rgb_anomaly import rgb_anomaly_final, rgb_anomaly_map
from .vdisparity import LineReading, dominant_line_reference, filter_vdisparity, read_lines_paper, vdisparity_map

__all__ = ["FrameError", "PreparedFrame", "SSLGResult", "prepare_frame", "generate_label", "generate_label_prepared"]


class FrameError(ValueError):
    """A frame that cannot be labelled (bad dtype or size, no valid depth...)."""


@dataclass
class PreparedFrame:
    """A frame in the processing geometry."""

    rgb: np.ndarray
    """uint8 RGB, processing size."""
    disparity: np.ndarray
    """float32 disparity (full-resolution pixels), NaN where invalid."""
    disparity_int: np.ndarray
    """int32 disparity for the v-disparity map and the line band; -1 where ignored."""


@dataclass
class SSLGResult:
    """The label and every intermediate result of one frame."""

    label: np.ndarray
    status: str
    message: str
    frame: PreparedFrame
    params: SSLGParams
    vdisparity: np.ndarray | None = None
    steer_spread: np.ndarray | None = None
    vdisparity_filtered: np.ndarray | None = None
    lines: LineReading | None = None
    plane: GroundPlane | None = None
    drivable_initial: np.ndarray | None = None
    drivable: np.ndarray | None = None
    anomaly_region: np.ndarray | None = None
    drivable_label: np.ndarray | None = None
    """What Algorithm 2 labels drivable where no anomaly is (M_D, or M_D with its holes)."""
    depth_anomaly: np.ndarray | None = None
    rgb_anomaly_original: np.ndarray | None = None
    rgb_anomaly: np.ndarray | None = None
    fused: np.ndarray | None = None
    height_mm: np.ndarray | None = None
    camera_pose: dict[str, float] = field(default_factory=dict)
    anomalies: list[dict] = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def summary(self) -> dict:
        """The per-frame JSON record written next to the label."""
        counts = np.bincount(self.label.ravel(), minlength=len(CLASS_NAMES))
        rec: dict = {
            "status": self.status,
            "message": self.message,
            "class_fractions": {n: round(float(c) / self.label.size, 5) for n, c in zip(CLASS_NAMES, counts)},
            "camera": {k: round(v, 4) for k, v in self.camera_pose.items()},
            "anomalies": self.anomalies,
            "timings_ms": {k: round(v, 2) for k, v in self.timings_ms.items()},
        }
        if self.lines is not None and self.lines.drivable is not None:
            rec["ground_line"] = self.lines.drivable.as_dict()
            rec["infinity_line"] = self.lines.infinity.as_dict() if self.lines.infinity else None
            rec["anomaly_lines"] = [ln.as_dict() for ln in self.lines.anomalies]
        if self.plane is not None:
            rec["ground_plane"] = {
                "a": self.plane.a,
                "b": self.plane.b,
                "c": self.plane.c,
                "residual_px": None if not np.isfinite(self.plane.residual_px) else round(self.plane.residual_px, 4),
            }
        return rec


# --------------------------------------------------------------------------- preprocessing
def _rounded(disparity: np.ndarray) -> np.ndarray:
    """int32 rounded disparity; -1 where the disparity is NaN or not positive."""
    ok = disparity > 0
    return np.where(ok, np.rint(np.where(ok, disparity, 0)), -1).astype(np.int32)


def _check_inputs(rgb: np.ndarray, depth_mm: np.ndarray, geometry: FrameGeometry) -> None:
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FrameError(f"RGB must be an HxWx3 uint8 array, got {getattr(rgb, 'dtype', type(rgb))} {getattr(rgb, 'shape', '')}")
    if not isinstance(depth_mm, np.ndarray) or depth_mm.ndim != 2:
        raise FrameError(f"depth must be an HxW array, got shape {getattr(depth_mm, 'shape', '')}")
    if depth_mm.dtype != np.uint16:
        raise FrameError(f"depth must be uint16 millimetres, got {depth_mm.dtype}")
    if rgb.shape[:2] != depth_mm.shape:
        raise FrameError(
            f"RGB is {rgb.shape[1]}x{rgb.shape[0]} but depth is {depth_mm.shape[1]}x{depth_mm.shape[0]}"
        )
    if rgb.shape[:2] != geometry.full_shape:
        raise FrameError(
            f"frames must be {geometry.full_width}x{geometry.full_height} (the frame geometry), "
            f"got {rgb.shape[1]}x{rgb.shape[0]}"
        )


def prepare_frame(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
) -> PreparedFrame:
    """Validate a full-size frame, crop it and resize it to the processing geometry.

    Depth 0 and depth beyond ``camera.max_depth_mm`` are invalid.  Raises
    :class:`FrameError` for bad input or a frame without any valid depth.
    """
    _check_inputs(rgb, depth_mm, geometry)
    depth = geometry.crop(depth_mm)
    out_shape = geometry.proc_shape
    if params.resize == "fast":
        size = (geometry.proc_width, geometry.proc_height)
        rgb_p = cv2.resize(geometry.crop(rgb), size, interpolation=cv2.INTER_LINEAR)
        disparity = camera.disparity_from_depth(cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST))
        invalid = disparity == 0
        if invalid.all():
            raise FrameError("all depth is invalid (0 or beyond the camera's range)")
        d_int = (disparity + 0.5).astype(np.int32)
        d_int[invalid] = -1
        disparity[invalid] = np.nan
        return PreparedFrame(rgb_p, disparity, d_int)
    valid = camera.valid_depth(depth)
    if not valid.any():
        raise FrameError("all depth is invalid (0 or beyond the camera's range)")
    if params.resize == "matlab":
        rgb_p = mc.imresize_bicubic(geometry.crop(rgb), out_shape)
        with np.errstate(divide="ignore"):
            disp_full = np.where(valid, camera.fb / depth.astype(np.float64), np.inf)
        d = mc.imresize_bicubic(disp_full, out_shape)
        d[np.isinf(d)] = 0.0  # the demo's quirk: -inf/inf -> disparity 0, NaN stays
        d_int = np.where(np.isnan(d), -1, mc.round_half_away(np.nan_to_num(d))).astype(np.int32)
        disparity = np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)
    elif params.resize == "area":
        rgb_p = geometry.area_to_proc(rgb)
        disp_full = camera.disparity_from_depth(depth)
        size = (geometry.proc_width, geometry.proc_height)
        s = cv2.resize(disp_full, size, interpolation=cv2.INTER_AREA)
        w = cv2.resize(valid.astype(np.float32), size, interpolation=cv2.INTER_AREA)
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = np.where(w > 0.5, s / w, np.nan).astype(np.float32)
        d_int = _rounded(disparity)
    if not np.isfinite(disparity).any():
        raise FrameError("no valid depth left in the processing crop")
    return PreparedFrame(rgb_p, disparity, d_int)


# --------------------------------------------------------------------------- pipeline
class _Timer:
    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + (now - self._t) * 1000.0
        self._t = now


def _read_lines(d_int: np.ndarray, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry) -> tuple:
    vdis = vdisparity_map(d_int)
    spread, vmask = filter_vdisparity(vdis, params.steer_sigma, params.steer_angles_deg, params.steer_threshold)
    if params.line_reading == "paper":
        reading = read_lines_paper(
            vmask,
            camera.baseline_mm,
            geometry.scale[0],
            params.anomaly_height_mm,
            params.max_lines,
            params.hough_fill_gap,
            params.hough_min_length,
            params.edge_detector,
        )
    else:
        line, _ = dominant_line_reference(
            vmask,
            params.hough_fill_gap,
            params.hough_min_length,
            params.edge_detector,
            params.min_ground_slope if params.ground_line == "sloped" else None,
        )
        reading = LineReading(line, all_lines=(line,) if line else ())
    return vdis, spread, vmask, reading


def generate_label(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
) -> SSLGResult:
    """Label one full-size frame (uint8 RGB, uint16 depth in mm).

    Raises :class:`FrameError` for unusable input.  A frame where no ground line
    is found is labelled all unknown with ``status == "no_ground_line"``.
    """
    t0 = time.perf_counter()
    frame = prepare_frame(rgb, depth_mm, params, camera, geometry)
    result = generate_label_prepared(frame, params, camera, geometry)
    result.timings_ms = {"prepare": (time.perf_counter() - t0) * 1000.0 - sum(result.timings_ms.values()), **result.timings_ms}
    return result


def generate_label_prepared(
    frame: PreparedFrame,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
) -> SSLGResult:
    """The pipeline of Fig. 3 on a frame already in the processing geometry."""
    timer = _Timer()
    shape = frame.disparity.shape
    vdis, spread, vmask, reading = _read_lines(frame.disparity_int, params, camera, geometry)
    timer.lap("lines")
    result = SSLGResult(
        np.full(shape, UNKNOWN, np.uint8), "ok", "", frame, params, vdis, spread, vmask, reading
    )
    if reading.drivable is None or not reading.drivable.slope > params.min_ground_slope:
        result.status, result.message = "no_ground_line", "no ground line found in the v-disparity map; labelled all unknown"
        result.timings_ms = timer.times
        return result

    if params.ground_model == "plane":
        ok = _drivable_by_plane(result, params, camera, geometry)
    else:
        ok = _drivable_by_line(result, params, camera, geometry)
    timer.lap("drivable+depth")
    if not ok:
        result.timings_ms = timer.times
        return result

    result.rgb_anomaly_original = rgb_anomaly_map(
        frame.rgb,
        params.rgb_sigma_scale,
        params.rgb_kernel_factor,
        params.exact_lab,
        params.rgb_work_scale,
        params.rgb_blur_downsample,
        result.drivable if params.rgb_surround == "drivable" else None,
    )
    result.rgb_anomaly = rgb_anomaly_final(
        result.rgb_anomaly_original, result.anomaly_region, params.rgb_normalisation, delta_e=params.rgb_delta_e
    )
    timer.lap("rgb")

    result.fused = fuse_anomaly_maps(result.rgb_anomaly, result.depth_anomaly, params.alpha)
    result.label, anomaly = final_label(
        result.fused, result.drivable_label, params.kappa, params.kappa_inclusive, params.anomaly_median, params.anomaly_seed
    )
    timer.lap("fusion")

    result.anomalies = describe_anomalies(
        anomaly, result.height_mm, frame.disparity, camera, params.anomaly_height_mm, params.large_anomaly_height_mm
    )
    result.camera_pose = result.plane.camera_pose(camera, geometry)
    timer.lap("describe")
    result.timings_ms = timer.times
    return result


def _drivable_by_line(result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry) -> bool:
    """Stages V-VI of the paper: band around the ground line, holes, anomaly lines."""
    frame, line = result.frame, result.lines.drivable
    result.drivable_initial, result.drivable = drivable_from_line(
        frame.disparity_int, line, params.drivable_band_px, params.drivable_median, params.band_offset_px
    )
    holes = hole_components(result.drivable, params.hole_min, params.hole_max, params.hole_measure)
    lines_mask = anomaly_lines_mask(frame.disparity_int, result.lines.anomalies, params.drivable_band_px)
    result.depth_anomaly = depth_anomaly_map(holes, lines_mask)
    result.anomaly_region = result.drivable | (result.depth_anomaly > 0)
    result.drivable_label = result.anomaly_region if params.drivable_includes_holes else result.drivable
    result.plane = GroundPlane.from_line(line)
    _, cam_h = result.plane.normal_and_height(camera, geometry)
    result.height_mm = height_above_ground(frame.disparity, result.plane.disparity(frame.disparity.shape), cam_h)
    return True


def max_ground_disparity_range(params: SSLGParams, camera: CameraModel) -> float:
    """Smallest ground disparity trusted: where the depth error reaches the anomaly height.

    The depth error of a stereo camera is ``Z^2 * noise / (f b)``; setting it
    equal to the anomaly height gives ``Z_max = sqrt(h_a * f b / noise)``.
    """
    if params.disparity_noise_px <= 0:
        return 0.0
    z_max = np.sqrt(params.anomaly_height_mm * camera.fb / params.disparity_noise_px)
    return float(camera.fb / z_max)


def _drivable_by_plane(result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry) -> bool:
    """Default mode: robust ground plane, metric heights, neutral missing depth."""
    frame = result.frame
    shape = frame.disparity.shape
    result.drivable_initial = band_mask(frame.disparity_int, result.lines.drivable, params.plane_seed_band_px)
    plane = fit_ground_plane(frame.disparity, result.drivable_initial, params.plane_iterations)
    if plane is None:
        result.status = "no_ground_line"
        result.message = "too few pixels near the ground line to fit a ground plane; labelled all unknown"
        return False
    result.plane = plane
    _, cam_h = plane.normal_and_height(camera, geometry)
    if not np.isfinite(cam_h) or cam_h <= 0:
        result.status, result.message = "no_ground_line", "the fitted ground plane is degenerate; labelled all unknown"
        return False
    ground_disp = plane.disparity(shape)
    height = height_above_ground(frame.disparity, ground_disp, cam_h)
    result.height_mm = height
    d_min = max_ground_disparity_range(params, camera)
    in_range = ground_disp > d_min
    with np.errstate(invalid="ignore"):
        ground = (np.abs(height) < params.anomaly_height_mm) & in_range
        near = frame.disparity >= d_min
    result.drivable = mc.medfilt2_binary(ground, params.drivable_median) if params.drivable_median > 1 else ground
    # Holes of the drivable area (stage VI).  Far or unmeasured pixels where the
    # ground lies beyond the trusted range, and points below the ground (lower
    # ground seen beyond an edge), close the area, so that an object standing in
    # range but rising above the range limit in the image is still enclosed,
    # as long as it touches the drivable area enough; only pixels in range (by
    # the ground or their own depth) count.
    with np.errstate(invalid="ignore"):
        below = height < -params.anomaly_height_mm  # lower ground seen beyond an edge
    beyond = ((ground_disp > 0) & ~in_range & ~near) | (below & ~result.drivable)
    holes = enclosed_holes(result.drivable, beyond, params.hole_contact)
    region = result.drivable | (holes & (in_range | near))
    result.anomaly_region = region
    result.drivable_label = region & in_range  # holes that are no anomaly: ground with missing depth
    with np.errstate(invalid="ignore"):
        evidence = np.clip(height * np.float32(1.0 / params.anomaly_height_mm), 0.0, 1.0)
    evidence[np.isnan(height)] = params.missing_depth_evidence
    evidence[~region] = 0.0
    result.depth_anomaly = evidence
    return True
