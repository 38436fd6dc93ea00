"""The self-supervised label generator (SSLG, Fig. 3), stage by stage.

``generate_label`` runs the whole pipeline on one full-size RGB-D frame and
returns an :class:`SSLGResult` holding the label and every intermediate map, so
that figures and debugging need no second run.  Each stage is a plain function
of its own module; this module only wires them together.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry import D415, GMRPD_GEOMETRY, RANGE_ERROR_FACTOR, CameraModel, FrameGeometry, disparity_camera
from ..labels import ANOMALY, CLASS_NAMES, DRIVABLE, UNKNOWN
from ..masks import bounding_slices
from .mounting import turned_back, upright_frame
from .anomalies import describe_anomalies
from .boundaries import drop_boundary_anomalies, raised_structures
from .depth_anomaly import depth_anomaly_map, height_evidence, hole_components, plane_anomaly_region
from .depth_smoothing import DepthSmoother
from .drivable_area import anomaly_lines_mask, band_mask, drivable_from_line, drivable_from_plane
from .fusion import drop_unmeasured_anomalies, extend_to_ground_contact, final_label, fuse_anomaly_maps
from ..kernels import ground_and_height
from .ground import (
    FIT_STRIDE, PROFILE_MIN_PIXELS, GroundPlane, fit_ground_plane, ground_profile, height_above_ground, plane_support, ransac_ground_plane, refine_metric,
    trusted_min_disparity,
)
from .markings import drop_ground_markings
from .lines import LineReading, VDisparityLine, dominant_line_reference, read_lines_paper
from .params import DEFAULT, SSLGParams
from .prepare import PreparedFrame, prepare_frame
from .rgb_anomaly import rgb_anomaly_final, rgb_anomaly_map
from .tracking import GroundTracker, Prior, with_prior
from .vdisparity import filter_vdisparity, vdisparity_map

__all__ = ["SSLGResult", "generate_label", "generate_label_in_stream", "generate_label_prepared"]

NO_GROUND = "no_ground_line"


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
    """The band around the ground line (Eq. 5); in default mode only on the pixels the
    plane fit reads (every ``FIT_STRIDE``-th per axis), False elsewhere."""
    drivable: np.ndarray | None = None
    anomaly_region: np.ndarray | None = None
    drivable_label: np.ndarray | None = None
    """What Algorithm 2 labels drivable where no anomaly is (M_D, or M_D with its holes)."""
    depth_anomaly: np.ndarray | None = None
    rgb_anomaly_original: np.ndarray | None = None
    rgb_anomaly: np.ndarray | None = None
    fused: np.ndarray | None = None
    height_mm: np.ndarray | None = None
    ground_disparity: np.ndarray | None = None
    """Default mode: the ground's disparity under every pixel (the plane's, bent by the ground profile)."""
    boundary: np.ndarray | None = None
    """Default mode: the raised structures that bound the drivable area."""
    markings: np.ndarray | None = None
    """Default mode: the pixels that colour made anomalies and that were dropped as
    markings on the ground (:mod:`~drivable.sslg.markings`)."""
    unmeasured: np.ndarray | None = None
    """Default mode: the anomaly pixels dropped because the depth camera hardly
    measured the ground around them (:func:`~drivable.sslg.fusion.drop_unmeasured_anomalies`)."""
    height_min_disparity: float | None = None
    """Default mode: the smallest disparity at which heights are trusted (the
    camera's depth range, or nearer where a high camera's height error reaches a
    third of the anomaly height)."""
    camera_pose: dict[str, float] = field(default_factory=dict)
    ground_method: str | None = None
    """How the ground was found: ``v-disparity`` (the line of Eq. 5), ``plane-fit-3d``
    (the fallback), or None when it was not."""
    anomalies: list[dict] = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def fail(self, message: str) -> "SSLGResult":
        """Mark the frame as one without a usable ground (labelled all unknown)."""
        self.status, self.message = NO_GROUND, message
        return self

    def summary(self) -> dict:
        """The per-frame JSON record written next to the label."""
        counts = [np.count_nonzero(self.label == k) for k in range(len(CLASS_NAMES))]  # (a fifth of bincount's time)
        rec: dict = {
            "status": self.status,
            "message": self.message,
            "class_fractions": {n: round(float(c) / self.label.size, 5) for n, c in zip(CLASS_NAMES, counts)},
            "camera": {k: round(v, 4) for k, v in self.camera_pose.items()},
            "ground_method": self.ground_method,
            "anomalies": self.anomalies,
            "timings_ms": {k: round(v, 2) for k, v in self.timings_ms.items()},
        }
        if self.lines is not None and self.lines.drivable is not None:
            rec["ground_line"] = self.lines.drivable.as_dict()
            rec["infinity_line"] = self.lines.infinity.as_dict() if self.lines.infinity else None
            rec["anomaly_lines"] = [ln.as_dict() for ln in self.lines.anomalies]
        if self.plane is not None:
            p = self.plane
            residual = None if not np.isfinite(p.residual_px) else round(p.residual_px, 4)
            rec["ground_plane"] = {"a": p.a, "b": p.b, "c": p.c, "residual_px": residual}
        if self.markings is not None:  # (default mode: what colour alone made anomalies and lies flat, long, on the ground)
            rec["marking_fraction"] = round(float(np.count_nonzero(self.markings)) / self.label.size, 5)
        if self.unmeasured is not None:  # (default mode: anomalies on ground the depth camera hardly measured)
            rec["unmeasured_fraction"] = round(float(np.count_nonzero(self.unmeasured)) / self.label.size, 5)
        return rec


class _Timer:
    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + (now - self._t) * 1000.0
        self._t = now


def _read_lines(result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry) -> None:
    """Stages III-IV: v-disparity map, steerable filter, Hough lines and their reading."""
    result.vdisparity = vdisparity_map(result.frame.disparity_int, column_step=params.vdisparity_column_step)
    result.steer_spread, result.vdisparity_filtered = filter_vdisparity(
        result.vdisparity, sigma=params.steer_sigma, angles_deg=params.steer_angles_deg, threshold=params.steer_threshold
    )
    hough = {"fill_gap": params.hough_fill_gap, "min_length": params.hough_min_length, "detector": params.edge_detector}
    if params.line_reading == "paper":
        result.lines = read_lines_paper(
            result.vdisparity_filtered,
            baseline_mm=camera.baseline_mm,
            row_scale=geometry.scale[0],
            min_height_mm=params.anomaly_height_mm,
            max_lines=params.max_lines,
            **hough,
        )
        return
    min_slope = params.min_ground_slope if params.ground_line == "sloped" else None
    line, _ = dominant_line_reference(result.vdisparity_filtered, min_slope=min_slope, **hough)
    result.lines = LineReading(line, all_lines=(line,) if line else ())


def _drivable_by_line(result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry) -> None:
    """Stages V-VI of the paper: band around the ground line, holes, anomaly lines."""
    frame, line = result.frame, result.lines.drivable
    result.drivable_initial, result.drivable = drivable_from_line(
        frame.disparity_int, line, band_px=params.drivable_band_px, median_size=params.drivable_median, offset_px=params.band_offset_px
    )
    holes = hole_components(result.drivable, min_size=params.hole_min, max_size=params.hole_max)
    lines_mask = anomaly_lines_mask(frame.disparity_int, result.lines.anomalies, band_px=params.drivable_band_px)
    result.depth_anomaly = depth_anomaly_map(holes, lines_mask)
    result.anomaly_region = result.drivable | (result.depth_anomaly > 0)
    result.drivable_label = result.anomaly_region if params.drivable_includes_holes else result.drivable
    result.plane = plane = GroundPlane.from_line(line)
    _, cam_h = plane.normal_and_height(camera, geometry)
    _, result.height_mm = ground_and_height(frame.disparity, (plane.a, plane.b, plane.c), cam_h)


def _ground_plane(result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry, d_min: float) -> GroundPlane | None:
    """Default mode's ground: the robust plane seeded by the v-disparity line, or
    (``params.ground_fallback``) a 3-D plane fit where that fails."""
    frame, line = result.frame, result.lines.drivable
    plane = None
    if line is not None and line.slope > params.min_ground_slope:
        result.drivable_initial = _seed_band(frame.disparity_int, line, params.plane_seed_band_px)
        plane = fit_ground_plane(frame.disparity, result.drivable_initial, iterations=params.plane_iterations)
        if plane is not None and params.plane_refine_mm:
            plane = _checked(plane, refine_metric(plane, frame.disparity, camera, geometry, tolerance_mm=params.plane_refine_mm,
                                                  min_disparity=d_min), camera, geometry)
        result.ground_method = "v-disparity"
    if not params.ground_fallback:
        return plane
    support = 0.0 if plane is None else plane_support(plane, frame.disparity, camera, geometry, min_disparity=d_min)
    if support >= params.min_ground_support:
        return plane
    fitted = ransac_ground_plane(frame.disparity, camera, geometry)  # all depth: the ground may lie beyond the trusted range
    fitted_support = 0.0 if fitted is None else plane_support(fitted, frame.disparity, camera, geometry, min_disparity=d_min)
    if fitted is not None and fitted_support > support and fitted_support >= params.min_fallback_support:
        result.ground_method = "plane-fit-3d"
        return fitted
    return plane


def _seed_band(disparity_int: np.ndarray, line: VDisparityLine, band_px: float) -> np.ndarray:
    """The band around the ground line that seeds the plane fit, on the pixels the
    fit reads (every ``FIT_STRIDE``-th per axis; the others are left False)."""
    grid = disparity_int[::FIT_STRIDE, ::FIT_STRIDE]
    seed = np.zeros(disparity_int.shape, bool)
    seed[::FIT_STRIDE, ::FIT_STRIDE] = band_mask(grid, line, band_px, rows=np.arange(0, disparity_int.shape[0], FIT_STRIDE))
    return seed


REFIT_MOVES = {"height_m": 0.015, "pitch_deg": 0.4, "roll_deg": 0.4}
"""A line-seeded plane whose metric refit moves the camera this much had taken in
pixels that are not ground (the foot of a wall in the disparity band)."""


def _checked(plane: GroundPlane, refit: GroundPlane, camera: CameraModel, geometry: FrameGeometry) -> GroundPlane:
    """``refit`` where it moves the camera pose by more than ``REFIT_MOVES``, else ``plane``."""
    a, b = plane.camera_pose(camera, geometry), refit.camera_pose(camera, geometry)
    moved = any(abs(a[k] - b[k]) > limit for k, limit in REFIT_MOVES.items())
    return refit if moved and np.isfinite(b["height_m"]) else plane


def _drivable_by_plane(
    result: SSLGResult, params: SSLGParams, camera: CameraModel, geometry: FrameGeometry, d_min: float, camera_real: CameraModel,
    prior: Prior | None = None,
) -> None:
    """Default mode, stages V-VI: robust ground plane (with a previous frame's,
    ``prior``), metric heights, holes closed by far and lower ground, height as
    depth evidence, neutral missing depth."""
    frame = result.frame
    plane = _ground_plane(result, params, camera, geometry, d_min)
    if prior is not None:
        plane, method = with_prior(plane, prior, camera, geometry)
        result.ground_method = method or result.ground_method
    if plane is None:
        result.ground_method = None
        result.fail("no ground plane found (v-disparity line and 3-D plane fit); labelled all unknown")
        return
    result.plane = plane
    _, cam_h = plane.normal_and_height(camera, geometry)
    if not np.isfinite(cam_h) or cam_h <= 0:
        result.fail("the fitted ground plane is degenerate; labelled all unknown")
        return
    d_depth, d_min = d_min, max(d_min, _height_noise_disparity(params, camera_real, camera, cam_h))  # (depth; heights)
    result.height_min_disparity = d_min
    lift = _ground_profile_lift(frame.disparity, plane, camera.fb, d_min, cam_h) if params.ground_profile else None
    ground_disp, height = ground_and_height(frame.disparity, (plane.a, plane.b, plane.c), cam_h, lift, PROFILE_LUT_STEP)
    result.height_mm, result.ground_disparity = height, ground_disp
    metric = {"min_ground_disparity": d_min, "anomaly_height_mm": params.anomaly_height_mm}
    result.drivable = drivable_from_plane(height, ground_disp, median_size=params.drivable_median, **metric)
    region = plane_anomaly_region(result.drivable, frame.disparity, ground_disp, height, min_contact=params.hole_contact, **metric)
    if params.boundaries:
        result.boundary, standing = raised_structures(height, frame.disparity, result.drivable, plane, camera, geometry,
                                                      min_disparity=d_min, anomaly_height_mm=params.anomaly_height_mm,
                                                      support_min_disparity=d_depth, region=region)
        region = (region | standing) & ~result.boundary
    result.anomaly_region = region
    result.drivable_label = region & (ground_disp > d_min)  # holes that are no anomaly: ground with missing depth
    result.depth_anomaly = height_evidence(
        height, region, anomaly_height_mm=params.anomaly_height_mm, missing_evidence=params.missing_depth_evidence
    )


PROFILE_STEP = 3
"""The ground profile is taken on every 3rd row and column (some 34 000 pixels of a
640x480 frame: a depth bin's median needs tens of them, not thousands; a far bin a
few rows deep is still seen)."""
PROFILE_LUT_STEP = 0.02
"""Disparity step of the ground profile's lookup table (10 mm of depth at GMRPD's
6 m range limit, less nearer)."""


def _ground_profile_lift(disparity: np.ndarray, plane: GroundPlane, fb: float, d_min: float,
                         camera_height_mm: float) -> np.ndarray | None:
    """Where the ground bends along the view: the table of ``d P(Z) / h`` by the
    pixel's disparity ``d`` (in ``PROFILE_LUT_STEP`` steps; entry 0 for no depth)
    that raises the plane's ``d_g`` to the bent ground's, with ``P(Z)`` the
    slope-limited profile of :func:`~drivable.sslg.ground.ground_profile` (taken
    on every ``PROFILE_STEP``-th pixel per axis); None where the ground does not
    bend.  The heights above the bent ground
    (:func:`~drivable.kernels.ground_and_height`) are the plane's minus ``P(Z)``,
    and the trusted range and the holes are judged on it too.  A function of the
    pixel's disparity alone, looked up (no division per pixel)."""
    step = PROFILE_STEP
    sub = disparity[::step, ::step]
    sub_height = height_above_ground(sub, plane.disparity(disparity.shape, step), camera_height_mm)
    with np.errstate(divide="ignore", invalid="ignore"):
        sub_depth = np.float32(fb) / sub
        max_depth = fb / d_min if d_min > 0 else float(np.nanmax(np.where(np.isfinite(sub_depth), sub_depth, np.nan), initial=0.0))
        top = float(np.nanmax(sub, initial=0.0))
    centres, profile = ground_profile(sub_height, sub_depth, max_depth_mm=max_depth, min_pixels=PROFILE_MIN_PIXELS // step**2)
    if not np.any(profile != 0) or not top > 0:
        return None
    lut_d = np.arange(1, int(top / PROFILE_LUT_STEP) + 2) * PROFILE_LUT_STEP
    lift = np.zeros(lut_d.size + 1, np.float32)  # index 0: no depth, no correction
    lift[1:] = lut_d * np.interp(fb / lut_d, centres, profile) / camera_height_mm
    return lift


def _rgb_anomaly(result: SSLGResult, params: SSLGParams) -> None:
    """Stages I-II: Algorithm 1, kept inside the anomaly region and normalised."""
    result.rgb_anomaly_original = rgb_anomaly_map(
        result.frame.rgb,
        sigma_scale=params.rgb_sigma_scale,
        kernel_factor=params.rgb_kernel_factor,
        exact_lab=params.exact_lab,
        work_scale=params.rgb_work_scale,
        blur_downsample=params.rgb_blur_downsample,
        surround=result.drivable if params.rgb_surround == "drivable" else None,
    )
    result.rgb_anomaly = rgb_anomaly_final(
        result.rgb_anomaly_original, result.anomaly_region, normalisation=params.rgb_normalisation, delta_e=params.rgb_delta_e
    )


def _fusion(result: SSLGResult, params: SSLGParams) -> np.ndarray:
    """Stage VII: Eq. 7 and Algorithm 2; returns the anomaly mask."""
    result.fused = fuse_anomaly_maps(result.rgb_anomaly, result.depth_anomaly, alpha=params.alpha)
    result.label, anomaly = final_label(
        result.fused,
        result.drivable_label,
        kappa=params.kappa,
        inclusive=params.kappa_inclusive,
        median_size=params.anomaly_median,
        seed=params.anomaly_seed,
    )
    if result.boundary is not None:
        kept = drop_boundary_anomalies(anomaly, result.boundary, result.frame.disparity)
        _unmark(result, anomaly & ~kept)
        anomaly = kept
    return anomaly


def _unmark(result: SSLGResult, dropped: np.ndarray) -> None:
    """The pixels ``dropped`` from the anomaly mask, labelled as Algorithm 2 labels
    what is no anomaly (drivable where M_D, else unknown)."""
    result.label[dropped] = np.where(result.drivable_label[dropped], DRIVABLE, UNKNOWN)


def _measured_only(result: SSLGResult, anomaly: np.ndarray, params: SSLGParams) -> np.ndarray:
    """The anomaly mask without what stands on ground the depth camera hardly measured
    (:func:`~drivable.sslg.fusion.drop_unmeasured_anomalies`)."""
    ground_view = result.ground_disparity > (result.height_min_disparity or 0.0)
    kept = drop_unmeasured_anomalies(anomaly, result.frame.disparity_int >= 0, ground_view, min_share=params.min_measured_around)
    result.unmeasured = anomaly & ~kept if kept is not anomaly else np.zeros(anomaly.shape, bool)
    _unmark(result, result.unmeasured)
    return kept


def _without_markings(result: SSLGResult, anomaly: np.ndarray, params: SSLGParams, view: CameraModel,
                      geometry: FrameGeometry) -> np.ndarray:
    """The anomaly mask without the markings on the ground (:mod:`~drivable.sslg.markings`)."""
    kept = drop_ground_markings(anomaly, result.height_mm, result.frame.disparity, result.plane, view, geometry,
                                min_disparity=result.height_min_disparity or 0.0, anomaly_height_mm=params.anomaly_height_mm)
    if kept is anomaly:  # (nothing dropped)
        result.markings = np.zeros(anomaly.shape, bool)
        return anomaly
    result.markings = anomaly & ~kept
    _unmark(result, result.markings)
    return kept


def _to_ground_contact(result: SSLGResult, anomaly: np.ndarray, params: SSLGParams, camera: CameraModel, view: CameraModel,
                       geometry: FrameGeometry) -> np.ndarray:
    """Every anomaly carried down to where it stands on the ground; returns the anomaly mask."""
    extended = extend_to_ground_contact(anomaly, result.frame.disparity, result.ground_disparity, camera, fb=view.fb,
                                        row_focal_px=view.fy_px / geometry.scale[0], anomaly_height_mm=params.anomaly_height_mm)
    roi = bounding_slices(extended, margin=0)  # (the anomalies' box: a fraction of the frame)
    if roi is not None:
        result.label[roi][extended[roi]] = ANOMALY
    return extended


def generate_label(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
    prior: Prior | None = None,
    smoother: DepthSmoother | None = None,
) -> SSLGResult:
    """Label one full-size frame (Fig. 3 end to end).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    depth_mm : (H, W) uint16 array
        Millimetres, 0 where there is no measurement.
    params : SSLGParams
        The mode (:func:`~drivable.sslg.params.params_for_mode`).
    camera, geometry
        The camera (Eq. 4) and the frame geometry (crop and processing size).
        A camera mounted rolled (``mounted_roll``: upside down, on its side) has
        its frame turned upright first and the results turned back (:mod:`~drivable.sslg.mounting`).
    prior : Prior, optional
        The ground of the stream's previous frames (default mode; see
        :mod:`~drivable.sslg.tracking`): blended with this frame's, or standing
        in for it where this frame's is missing or moved farther than a camera
        moves in one frame.
    smoother : DepthSmoother, optional
        The stream's depth filter over time (:mod:`~drivable.sslg.depth_smoothing`),
        applied to the frame once it is in the processing geometry.

    Returns
    -------
    SSLGResult
        The label (processing size, 0 unknown, 1 drivable, 2 anomaly) and every
        intermediate map.  A frame where no ground is found is labelled all
        unknown with ``status == "no_ground_line"``.

    Raises
    ------
    FrameError
        For unusable input (dtype, size, no valid depth).
    """
    if camera.mounted_roll:  # (turned upright, labelled, and the results turned back onto the frame as recorded)
        rgb, depth_mm, upright, upright_geometry = upright_frame(rgb, depth_mm, camera, geometry)
        return turned_back(generate_label(rgb, depth_mm, params, upright, upright_geometry, prior, smoother), camera.mounted_roll)
    t0 = time.perf_counter()
    frame = prepare_frame(rgb, depth_mm, params, camera, geometry)
    if smoother is not None:
        frame = smoother(frame)
    result = generate_label_prepared(frame, params, camera, geometry, prior)
    prepare_ms = (time.perf_counter() - t0) * 1000.0 - sum(result.timings_ms.values())
    result.timings_ms = {"prepare": prepare_ms, **result.timings_ms}
    return result


def generate_label_in_stream(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    params: SSLGParams,
    camera: CameraModel,
    geometry: FrameGeometry,
    tracker: GroundTracker | None,
) -> SSLGResult:
    """:func:`generate_label` on the next frame of a stream: with the ``tracker``'s
    prior and depth smoother (:func:`~drivable.sslg.tracking.stream_tracker`), which
    it then updates with the result; every frame on its own where ``tracker`` is None."""
    if tracker is None:
        return generate_label(rgb, depth_mm, params, camera, geometry)
    result = generate_label(rgb, depth_mm, params, camera, geometry, prior=tracker.prior(), smoother=tracker.smoother)
    tracker.after(result)
    return result


def generate_label_prepared(
    frame: PreparedFrame,
    params: SSLGParams = DEFAULT,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
    prior: Prior | None = None,
) -> SSLGResult:
    """The pipeline of Fig. 3 on a frame already in the processing geometry
    (:func:`~drivable.sslg.prepare.prepare_frame` with the same camera and geometry)."""
    timer = _Timer()
    view = disparity_camera(camera, geometry)
    result = SSLGResult(np.full(frame.disparity.shape, UNKNOWN, np.uint8), "ok", "", frame, params)
    result.timings_ms = timer.times
    _read_lines(result, params, view, geometry)
    timer.lap("lines")
    line = result.lines.drivable
    has_line = line is not None and line.slope > params.min_ground_slope
    if params.ground_model == "plane":
        _drivable_by_plane(result, params, view, geometry, _min_ground_disparity(params, camera, view), camera, prior)
    elif has_line:
        _drivable_by_line(result, params, view, geometry)
        result.ground_method = "v-disparity"
    else:
        result.fail("no ground line found in the v-disparity map; labelled all unknown")
    timer.lap("drivable+depth")
    if not result.ok:
        return result
    _rgb_anomaly(result, params)
    timer.lap("rgb")
    anomaly = _fusion(result, params)
    if params.ground_markings and result.height_mm is not None:
        anomaly = _without_markings(result, anomaly, params, view, geometry)
    if params.anomaly_to_contact and result.ground_disparity is not None:
        anomaly = _to_ground_contact(result, anomaly, params, camera, view, geometry)
    if params.min_measured_around > 0 and result.ground_disparity is not None:
        anomaly = _measured_only(result, anomaly, params)
    timer.lap("fusion")
    result.anomalies = describe_anomalies(
        anomaly,
        result.height_mm,
        frame.disparity,
        view,
        min_height_mm=params.anomaly_height_mm,
        large_height_mm=params.large_anomaly_height_mm,
    )
    result.camera_pose = result.plane.camera_pose(view, geometry)
    timer.lap("describe")
    return result


HEIGHT_NOISE_SIGMAS = 3.0
"""The ground is trusted where a pixel's height error is within a third of the
anomaly height (a 5 cm anomaly stands 3 sigma above the noise)."""


def _height_noise_disparity(params: SSLGParams, camera: CameraModel, view: CameraModel, camera_height_mm: float) -> float:
    """The disparity out to which a camera this high measures heights well enough
    (:meth:`~drivable.geometry.DepthNoise.height_range_mm`); 0 = no limit."""
    if not params.range_limit:
        return 0.0
    reach = camera.noise.height_range_mm(params.anomaly_height_mm / HEIGHT_NOISE_SIGMAS, camera_height_mm, camera)
    return trusted_min_disparity(fb=view.fb, max_range_mm=reach) if reach > 0 else float("inf")


def _min_ground_disparity(params: SSLGParams, camera: CameraModel, view: CameraModel) -> float:
    """The ground's smallest trusted disparity (in the label generator's units):
    where the sensor's error reaches the anomaly height, or its largest depth."""
    if not params.range_limit:
        return 0.0
    reach = min(camera.noise.max_range_mm(RANGE_ERROR_FACTOR * params.anomaly_height_mm, camera), camera.max_depth_mm)
    return trusted_min_disparity(fb=view.fb, max_range_mm=reach)
