"""The depth camera's error and range, measured on the frames it recorded.

Default mode trusts the ground out to where the camera's error law
(:class:`~drivable.geometry.DepthNoise`) still tells a 5 cm anomaly from it, and
no farther than the camera measures.  A camera known only by its intrinsics
(``--fx``, a ROS ``camera_info`` without a baseline) gets
:data:`~drivable.geometry.UNKNOWN_SENSOR_NOISE`, the D415's law at its full size,
and any depth a 16-bit image holds.  A noisier sensor then has its ground trusted
too far, and the noise of its far ground becomes anomalies; a time-of-flight
camera that measures nothing beyond 4 m has its ground there taken for holes.
The frames say both: the drivable ground of a labelled frame scatters about the
fitted ground by the camera's disparity error (Eq. 4 differentiated:
``sigma_Z = Z^2 sigma_d / (f b)``), and the farthest depths they hold pile up at
the camera's range.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

import numpy as np

from .labels import ANOMALY_HEIGHT_MM
from .geometry import RANGE_ERROR_FACTOR, UNKNOWN_SENSOR_NOISE, CameraModel, DepthNoise, FrameError, FrameGeometry, disparity_camera

__all__ = ["ground_noise", "NoiseMeasurement", "labelled_frames", "measure_noise", "noise_of", "measured_range_mm", "unmeasured_beyond",
           "Calibration", "calibrated_camera", "noise_unknown", "folder_sample", "NOISIER_THAN_LAW", "RANGE_CUT_SHARE",
           "SAMPLE_FRAMES", "MEASURE_PASSES"]

NOISE_BINS_M = ((0.5, 1.5), (1.5, 2.5), (2.5, 4.0), (4.0, 6.0))
"""Distance bins in which :func:`ground_noise` measures the ground's scatter (each
needs ``NOISE_MIN_PIXELS`` pairs of drivable pixels)."""
NOISE_MIN_PIXELS = 500
PAIR_SPACING_PX = 48
"""The scatter is measured between drivable pixels this far apart along a row (in the
processing geometry, 7.5 % of a 640-pixel-wide frame).  Pixels nearer each other
share their errors: a stereo camera's over the pixels it matches and filters
together, a real one's farther still, and the ground's own unevenness (what the
fitted ground does not follow) is an error to the height test too.  On GMRPD's real
D415 ground the scatter grows with the spacing (0.29, 0.48, 0.62, 0.83, 0.96, 1.09
times the D415's law, 0.25 px, at 4, 8, 16, 32, 48, 64 px), and its labels are best
at that law (92.1 mIoU; 88.0 with the 2.1 mm at 1 m that 16 px measured, 92.0 with
the 3.6 of 64 px).  Synthetic cameras, whose errors are alike over fewer pixels,
measure their own laws from 16 px on (a D435, 11.2 mm at 1 m: 10.5-11.1 at 48 px;
a ZED 2, 6.5: 6.2-6.8, and 8.0 on a robot, whose low view sees the synthetic ground's
undulation; a D415, 3.3: 3.3)."""
NOISIER_THAN_LAW = 1.5
"""The measured error must be this many times the camera's law (and above the generic
law) to be taken instead of it (and ``info`` warns from here).  Measured on
synthetic frames at their own laws it comes out 0.96-1.15 times them, on GMRPD's
real ground 0.97 times the D415's; a Kinect's small law (1.4 mm at 1 m) measures
3.1, the depth's millimetre steps and the ground's roughness, under the generic 3.3
and kept; an Azure Kinect's time-of-flight law (2 mm + 0.1 %) measures 1.5-2 times
it where the synthetic ground undulates, under the generic law.  Taken with the
generic law (as a camera known only by its intrinsics is), a D435 measures about
three times it, a ZED 2 twice."""
SAMPLE_FRAMES = 5
"""Frames, spread over a folder (a bag's first ones), on which ``label`` measures the
depth of a camera known only by its intrinsics; the median of theirs is taken."""


def ground_noise(result, camera: CameraModel, geometry: FrameGeometry) -> tuple[float, float] | None:
    """The depth error on the drivable ground of a labelled frame, measured and as
    the camera's error law has it: ``(measured, law)``, millimetres at 1 m as a
    law growing with the square of the distance, the median over ``NOISE_BINS_M``;
    None where too little ground is drivable.  In each bin the error is the robust
    sigma (1.4826 MAD) of the difference, over sqrt(2), between the disparities
    about the fitted ground of drivable pixels ``PAIR_SPACING_PX`` apart along a row."""
    view = disparity_camera(camera, geometry)
    if result.drivable is None or result.ground_disparity is None:
        return None
    disparity, ground, k = result.frame.disparity, result.ground_disparity, PAIR_SPACING_PX
    on = result.drivable & np.isfinite(disparity) & (ground > 0)
    pair = on[:, k:] & on[:, :-k]
    residual = disparity - ground
    difference, z_mm = (residual[:, k:] - residual[:, :-k])[pair], view.fb / ground[:, k:][pair]
    measured, law = [], []
    for lo, hi in NOISE_BINS_M:
        inside = (z_mm >= 1000 * lo) & (z_mm < 1000 * hi)
        if np.count_nonzero(inside) < NOISE_MIN_PIXELS:
            continue
        r = difference[inside]
        sigma_d = 1.4826 * float(np.median(np.abs(r - np.median(r)))) / np.sqrt(2.0)
        z = float(np.median(z_mm[inside]))
        measured.append(z * z * sigma_d / view.fb / (z / 1000) ** 2)
        law.append(float(camera.noise.sigma_mm(z, camera)) / (z / 1000) ** 2)
    if not measured:
        return None
    return float(np.median(measured)), float(np.median(law))


@dataclass(frozen=True)
class NoiseMeasurement:
    """The depth error measured on the ground of ``frames`` frames (their median),
    and the camera's law, in millimetres at 1 m."""

    measured_mm: float
    law_mm: float
    frames: int

    @property
    def ratio(self) -> float:
        return self.measured_mm / self.law_mm if self.law_mm > 0 else float("inf")

    @property
    def noisier(self) -> bool:
        """Whether the measurement says the law is far too small: it is
        :data:`NOISIER_THAN_LAW` times the law or more, and above the generic law
        (:data:`~drivable.geometry.UNKNOWN_SENSOR_NOISE`, 3.3 mm at 1 m), under which
        a ground's roughness and the depth's millimetre steps measure whatever the
        camera (a Kinect's 1.4 mm law measures 3.1): a smaller law is not judged by them."""
        return self.ratio > NOISIER_THAN_LAW and self.measured_mm > UNKNOWN_SENSOR_NOISE.quadratic_mm_per_m2


def labelled_frames(frames: Iterable[tuple[np.ndarray, np.ndarray]], camera: CameraModel, geometry: FrameGeometry) -> list:
    """The ``(rgb, depth_mm)`` frames labelled in default mode, those where ground was
    found (:class:`~drivable.sslg.SSLGResult`); frames that cannot be labelled are
    passed over (the batch names them)."""
    from .sslg import generate_label, params_for_mode

    params, results = params_for_mode("default"), []
    for rgb, depth_mm in frames:
        try:
            result = generate_label(rgb, depth_mm, params, camera, geometry)
        except (FrameError, ValueError):
            continue
        if result.ok:
            results.append(result)
    return results


def measure_noise(frames: Iterable[tuple[np.ndarray, np.ndarray]], camera: CameraModel, geometry: FrameGeometry) -> NoiseMeasurement | None:
    """:func:`ground_noise` on each ``(rgb, depth_mm)`` frame labelled in default mode,
    the median of the frames where ground was found; None where none had enough."""
    return noise_of(labelled_frames(frames, camera, geometry), camera, geometry)


def noise_of(results: Iterable, camera: CameraModel, geometry: FrameGeometry) -> NoiseMeasurement | None:
    """:func:`ground_noise` on each labelled frame of ``results``
    (:func:`labelled_frames`), the median of those with enough ground; None where none had."""
    noises = [n for n in (ground_noise(r, camera, geometry) for r in results) if n is not None]
    if not noises:
        return None
    return NoiseMeasurement(float(np.median([n[0] for n in noises])), float(np.median([n[1] for n in noises])), len(noises))


def folder_sample(refs, camera: CameraModel, count: int = SAMPLE_FRAMES) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``count`` frames spread evenly over a folder's (its first and its last among
    them), as ``(rgb, depth_mm)``; those that cannot be read are passed over."""
    from .dataset import DatasetError, read_frame

    paired = [r for r in refs if r.depth is not None]
    taken = min(count, len(paired))
    for i in sorted({k * (len(paired) - 1) // max(taken - 1, 1) for k in range(taken)}):
        try:
            rgb, depth = read_frame(paired[i])
        except (DatasetError, OSError):
            continue
        yield rgb, camera.depth_to_mm(depth)


def noise_unknown(camera: CameraModel) -> bool:
    """Whether ``camera``'s error law is the one taken for a sensor known only by its
    intrinsics (:data:`~drivable.geometry.UNKNOWN_SENSOR_NOISE`), not its own."""
    return camera.noise == UNKNOWN_SENSOR_NOISE


RANGE_PERCENTILE = 99.9
"""A frame's farthest depth: this percentile of its valid depths (a few stray far
pixels do not count)."""
RANGE_MIN_PIXELS = 1000


def measured_range_mm(frames: Iterable[tuple[np.ndarray, np.ndarray]], camera: CameraModel) -> float | None:
    """The farthest depth the ``(rgb, depth_mm)`` frames hold, millimetres: the
    largest of their :data:`RANGE_PERCENTILE` percentiles of valid depth (None
    where no frame has :data:`RANGE_MIN_PIXELS` valid pixels).

    >>> depth = np.full((50, 50), 3000, np.uint16); depth[:20] = 3860; depth[0, 0] = 9000
    >>> from drivable.cameras import CAMERAS
    >>> measured_range_mm([(None, depth)], CAMERAS["d415"])
    3860.0
    """
    farthest = []
    for _, depth_mm in frames:
        valid = depth_mm[camera.valid_depth(depth_mm)]
        if valid.size >= RANGE_MIN_PIXELS:
            farthest.append(float(np.percentile(valid, RANGE_PERCENTILE)))
    return max(farthest) if farthest else None


RANGE_BEYOND = (1.1, 2.0)
"""Where the ground in view lies this many times farther than the farthest depth the
frames hold, :func:`unmeasured_beyond` looks whether the camera measured it."""
RANGE_CUT_SHARE = 0.5
"""The farthest depth is the camera's range only where at least this share of the
ground's pixels beyond it (:data:`RANGE_BEYOND`) has no depth: a camera whose range
ends there measures none of them (a time-of-flight camera's ground past 3.9 m), while
a view that ends at a wall has them all measured, on the wall (synthetic D415 frames,
their view closed 4 m ahead by a wall: 0.0-0.01 unmeasured)."""


def unmeasured_beyond(results: Iterable, farthest_mm: float, camera: CameraModel, geometry: FrameGeometry) -> float | None:
    """The share of the pixels with no depth among those whose ground, in the
    labelled frames ``results`` (:func:`labelled_frames`), lies :data:`RANGE_BEYOND`
    times farther than ``farthest_mm``: where the ground goes on beyond the
    farthest depth measured, whether the camera measured what is there (a wall, a
    building: a scene that ends there) or nothing (its range ends there).  None
    where fewer than :data:`RANGE_MIN_PIXELS` such pixels are in view (the frames
    do not see the ground that far)."""
    view = disparity_camera(camera, geometry)
    far, near = view.fb / (RANGE_BEYOND[1] * farthest_mm), view.fb / (RANGE_BEYOND[0] * farthest_mm)
    pixels = missing = 0
    for result in results:
        if result.ground_disparity is None:
            continue
        beyond = (result.ground_disparity >= far) & (result.ground_disparity <= near)
        pixels += int(np.count_nonzero(beyond))
        missing += int(np.count_nonzero(beyond & ~np.isfinite(result.frame.disparity)))
    return missing / pixels if pixels >= RANGE_MIN_PIXELS else None


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrated_camera` measured: the first noise measurement (under
    the camera's own law), the law taken (None: the camera's kept), the range taken
    (None: the camera's kept), and what decided the range: the farthest depth the
    frames hold and the share of the ground beyond it they left unmeasured (None
    where not looked at)."""

    noise: NoiseMeasurement | None
    law_mm: float | None
    range_mm: float | None
    farthest_mm: float | None = None
    unmeasured_beyond: float | None = None


MEASURE_PASSES = 3
"""At most this many noise measurements: a law far too small trusts the ground far
out, and its noisiest pixels, more than 5 cm off, are no drivable ground to measure
on, so the first measurement comes out low (a D435 on a cart, 11.2 mm at 1 m: 10.0);
measured again with the law it gave, it is within a few per cent (11.2, then 11.1)."""
SETTLED = 0.05
"""Measurements that move the law by less than this share of it are settled."""


def calibrated_camera(camera: CameraModel, frames: Iterable[tuple[np.ndarray, np.ndarray]], geometry: FrameGeometry,
                      *, error_law: bool = True, depth_range: bool = True) -> tuple[CameraModel, Calibration]:
    """``camera`` with what ``frames`` say of its depth, for a camera known only by its
    intrinsics (:func:`noise_unknown`).

    ``depth_range``: where the farthest depth the frames hold
    (:func:`measured_range_mm`) is nearer than the camera's error law would trust
    the ground, and the ground beyond it went unmeasured (:func:`unmeasured_beyond`,
    :data:`RANGE_CUT_SHARE`: the camera's range ends there, not the scene), it
    becomes the camera's ``max_depth_mm`` (rounded up to 10 mm).
    ``error_law``: where the error measured on their drivable ground says the law is far
    too small (:attr:`NoiseMeasurement.noisier`), the measured law (quadratic, its
    millimetres at 1 m rounded to 0.1 mm) is taken, measured again with the law it
    gave until it settles (:data:`MEASURE_PASSES`, :data:`SETTLED`)."""
    frames = list(frames)
    taken_range = farthest = unmeasured = results = None
    if depth_range:
        farthest = measured_range_mm(frames, camera)
        reach = min(camera.noise.max_range_mm(RANGE_ERROR_FACTOR * ANOMALY_HEIGHT_MM, camera), camera.max_depth_mm)
        if farthest is not None and farthest < reach:
            results = labelled_frames(frames, camera, geometry)
            unmeasured = unmeasured_beyond(results, farthest, camera, geometry)
        if unmeasured is not None and unmeasured >= RANGE_CUT_SHARE:
            taken_range = float(np.ceil(farthest / 10.0) * 10.0)
            camera, results = replace(camera, max_depth_mm=taken_range), None  # (labelled again under the range taken)
    ranged = {"farthest_mm": farthest, "unmeasured_beyond": unmeasured}
    if not error_law:
        return camera, Calibration(None, None, taken_range, **ranged)
    first = measure_noise(frames, camera, geometry) if results is None else noise_of(results, camera, geometry)
    if first is None or not first.noisier:
        return camera, Calibration(first, None, taken_range, **ranged)
    law = round(first.measured_mm, 1)
    for _ in range(MEASURE_PASSES - 1):
        again = measure_noise(frames, replace(camera, noise=DepthNoise("quadratic", quadratic_mm_per_m2=law)), geometry)
        if again is None:  # (the law leaves too little ground trusted to measure on: taken as it is)
            break
        settled = abs(again.measured_mm - law) <= SETTLED * law
        law = round(again.measured_mm, 1)
        if settled:
            break
    return replace(camera, noise=DepthNoise("quadratic", quadratic_mm_per_m2=law)), Calibration(first, law, taken_range, **ranged)
