"""What the RealSense D415 makes of a scene: depth with its noise and holes, and
a colour image with blur and noise.

Depth (all constants measured on the five real frames, see the README):
* disparity noise: spatially correlated, sigma about 0.25 px (the real ground
  deviates from a plane by 0.2-0.4 px MAD at every distance, so depth error
  grows with the square of the distance);
* disparity quantisation: adjacent depth codes 5-7 m away are 1/22 px apart;
* invalid bands: left (about the disparity of the row plus 25 px wide),
  right (ragged, 70-180 px) and the bottom 24 rows;
* stereo occlusion: background pixels the right imager cannot see, left of
  near objects, have no depth; depth edges are smeared or dropped;
* dropouts on dark and glossy surfaces; nothing beyond 10 m (either 0 or, as the
  real camera also does, a value above 10000 that readers treat as invalid).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Literal

import cv2
import numpy as np

from ..cameras import CAMERAS
from ..geometry import CameraModel

__all__ = ["DepthSensor", "SYNTH_SENSORS", "sensor_for", "depth_view", "sensor_depth", "sensor_rgb", "camera_response"]


@dataclass(frozen=True)
class DepthSensor:
    """How a depth camera degrades exact depth.  ``stereo`` (the defaults: GMRPD's
    D415, measured on its frames; see the module docstring) works in the
    camera's disparity: correlated noise, quantisation, invalid bands and
    stereo occlusion.  ``gaussian`` (time of flight, and any camera known only
    by its error law): depth noise of the camera's :class:`~drivable.geometry.DepthNoise`
    (times ``noise_gain``), pixels at depth edges dropped (the flying pixels ToF
    cameras filter out), dropouts on dark surfaces, nothing outside the range;
    ``elliptic_view`` drops what lies outside the ellipse inscribed in the image
    (the round field of view of the Azure Kinect's narrow mode)."""

    kind: Literal["stereo", "gaussian"] = "stereo"
    noise_px: float = 0.25
    white_noise_px: float = 0.03
    correlation_px: float = 12.0
    quantisation_px: float = 1.0 / 22.0
    left_band: tuple[float, float] = (25.0, 0.9)
    """Left band width = a + b * (median disparity of the row), in full-resolution pixels."""
    right_band: tuple[float, float] = (70.0, 0.6)
    band_ragged_px: float = 12.0
    bottom_rows: float = 24.0
    edge_jump_px: float = 1.5
    """A disparity step larger than this between neighbours is a depth edge."""
    speckle_share: float = 0.003
    far_garbage_share: tuple[float, float] = (0.0, 0.8)
    noise_gain: float = 1.0
    elliptic_view: bool = False
    bands_unknown: bool = True
    """The exact labels' drivable area leaves out the bands the depth camera never
    measures (scored frames are whole); GMRPD's crop cuts its D415's bands away, so
    its sensor keeps them as its hand labels do."""


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], corr: float) -> np.ndarray:
    """Unit-variance Gaussian noise, correlated over about ``corr`` pixels
    (drawn on a grid ``corr / 3`` times coarser and interpolated)."""
    h, w = shape
    f = max(int(corr // 3), 1)
    small = rng.standard_normal((h // f + 3, w // f + 3), dtype=np.float32)
    small = cv2.GaussianBlur(small, (0, 0), 1.0)
    small /= max(float(small.std()), 1e-6)
    big = cv2.resize(small, ((w // f + 3) * f, (h // f + 3) * f), interpolation=cv2.INTER_LINEAR)
    return big[f : f + h, f : f + w]


def _stereo_occlusion(disp: np.ndarray, seen: np.ndarray, pixel_scale: int) -> np.ndarray:
    """Pixels the right imager cannot see: pixel u lands at u - d in the right
    image; it is hidden when a pixel to its right lands at or left of that position."""
    w = disp.shape[1]
    xr = np.arange(w, dtype=np.float32)[None, :] - disp / np.float32(pixel_scale)
    suffix_min = np.minimum.accumulate(xr[:, ::-1], axis=1)[:, ::-1]
    occluded = np.zeros(disp.shape, bool)
    occluded[:, :-1] = seen[:, :-1] & (suffix_min[:, 1:] < xr[:, :-1] - 0.5)
    return occluded


def _depth_edges(disp: np.ndarray, noisy: np.ndarray, coins: np.ndarray, jump_px: float) -> np.ndarray:
    """At depth edges half the pixels take the foreground's disparity (in place
    in ``noisy``); returns the edge pixels that lose their depth."""
    jump = np.zeros(disp.shape, np.uint8)
    jump[:, 1:] |= np.abs(disp[:, 1:] - disp[:, :-1]) > jump_px
    jump[1:, :] |= np.abs(disp[1:, :] - disp[:-1, :]) > jump_px
    edge = cv2.dilate(jump, np.ones((3, 3), np.uint8)) > 0
    fatten = edge & ((coins & 1) == 0)
    noisy[fatten] = cv2.dilate(noisy, np.ones((3, 3), np.uint8))[fatten]
    return edge & ((coins & 3) == 1)


def _invalid_bands(noisy: np.ndarray, valid: np.ndarray, rng: np.random.Generator, sensor: DepthSensor, pixel_scale: int) -> np.ndarray:
    """The invalid bands at the left, right and bottom, following the row's disparity."""
    h, w = noisy.shape
    ps = np.float32(pixel_scale)
    sample = np.where(valid, noisy, np.nan)[:, :: max(16 // pixel_scale, 1)]
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        row_disp = np.nan_to_num(np.nanmedian(sample, axis=1), nan=30.0)
    ragged = sensor.band_ragged_px * _smooth_noise(rng, (h, 8), 4.0 / pixel_scale)
    left = (sensor.left_band[0] + sensor.left_band[1] * row_disp + ragged[:, 0]) / ps
    right = (sensor.right_band[0] + sensor.right_band[1] * row_disp + 1.5 * ragged[:, 4]) / ps
    cols = np.arange(w, dtype=np.float32)[None, :]
    band = (cols < left[:, None]) | (cols >= (w - right)[:, None])
    bottom = h - np.round((sensor.bottom_rows + 2 * _smooth_noise(rng, (8, w), 6.0 / pixel_scale)[0]) / ps)
    return band | (np.arange(h)[:, None] >= bottom[None, :])


def sensor_depth(
    depth_m: np.ndarray,
    dropout_prone: np.ndarray,
    camera: CameraModel,
    rng: np.random.Generator,
    sensor: DepthSensor = DepthSensor(),
    pixel_scale: int = 1,
    coverage: np.ndarray | None = None,
) -> np.ndarray:
    """uint16 millimetres as the D415 would deliver them, from exact depth in metres
    (``inf`` where nothing is hit); ``dropout_prone`` marks dark or glossy pixels.

    ``camera`` is the full-resolution camera; the maps may be ``pixel_scale``
    times smaller than its image (noise and quantisation stay in full-resolution
    disparity units, shifts and band widths shrink with the pixels).  ``coverage``
    (a bool array of the maps' shape), when given, receives where the camera
    measures at all: outside its invalid bands (stereo) or its view (gaussian)."""
    if sensor.kind == "gaussian":
        if coverage is not None:
            coverage[:] = depth_view(depth_m.shape, sensor)
        return _gaussian_depth(depth_m, dropout_prone, camera, rng, sensor, pixel_scale)
    h, w = depth_m.shape
    fb = np.float32(camera.fb)
    seen = np.isfinite(depth_m) & (depth_m > 0.05)
    disp = np.zeros((h, w), np.float32)
    np.divide(fb / np.float32(1000.0), depth_m, out=disp, where=seen)
    coins = rng.integers(0, 256, (h, w), dtype=np.uint8)  # one random byte per pixel, used bit by bit
    occluded = _stereo_occlusion(disp, seen, pixel_scale)

    noisy = disp + np.float32(sensor.noise_px) * _smooth_noise(rng, (h, w), sensor.correlation_px / pixel_scale)
    noisy += np.float32(sensor.white_noise_px / 40.0) * (coins.astype(np.float32) - np.float32(127.5))
    q = np.float32(1.0 / sensor.quantisation_px)
    noisy = np.round(noisy * q) / q
    invalid = ~seen | occluded | _depth_edges(disp, noisy, coins, sensor.edge_jump_px)
    # dropouts: dark/glossy surfaces in blobs, and sparse speckle everywhere
    invalid |= dropout_prone & (_smooth_noise(rng, (h, w), 20.0 / pixel_scale) > -0.3)
    invalid |= _smooth_noise(rng, (h, w), 12.0 / pixel_scale) > 2.75 - 10 * sensor.speckle_share
    bands = _invalid_bands(noisy, seen & ~invalid, rng, sensor, pixel_scale)
    invalid |= bands
    if coverage is not None:
        coverage[:] = ~bands

    mm = np.zeros((h, w), np.float32)
    np.divide(fb, noisy, out=mm, where=(noisy > 0) & ~invalid)
    far = mm > camera.max_depth_mm
    garbage_share = rng.uniform(*sensor.far_garbage_share)
    garbage = far & (coins < int(256 * garbage_share))
    mm[far] = 0
    mm[garbage] = camera.max_depth_mm + 1 + (coins[garbage].astype(np.float32) * 200)
    if camera.min_depth_mm > 0:
        mm[mm < camera.min_depth_mm] = 0
    return (np.minimum(mm, 65535.0) + 0.5).astype(np.uint16)


def _gaussian_depth(
    depth_m: np.ndarray, dropout_prone: np.ndarray, camera: CameraModel, rng: np.random.Generator, sensor: DepthSensor, pixel_scale: int
) -> np.ndarray:
    """Depth with the camera's error law as noise (half correlated, half white)."""
    h, w = depth_m.shape
    seen = np.isfinite(depth_m) & (depth_m > 0.05)
    z = np.where(seen, depth_m * np.float32(1000.0), np.float32(0)).astype(np.float32)
    sigma = (camera.noise.sigma_mm(z, camera) * sensor.noise_gain).astype(np.float32)
    noise = _smooth_noise(rng, (h, w), sensor.correlation_px / pixel_scale) + rng.standard_normal((h, w), dtype=np.float32)
    mm = z + sigma * noise * np.float32(np.sqrt(0.5))
    jump = np.zeros((h, w), np.uint8)  # flying pixels at depth edges are filtered out
    rel = np.where(seen, z, 1e9)
    jump[:, 1:] |= np.abs(rel[:, 1:] - rel[:, :-1]) > 0.04 * np.minimum(rel[:, 1:], rel[:, :-1])
    jump[1:, :] |= np.abs(rel[1:, :] - rel[:-1, :]) > 0.04 * np.minimum(rel[1:, :], rel[:-1, :])
    invalid = ~seen | (cv2.dilate(jump, np.ones((3, 3), np.uint8)) > 0)
    invalid |= dropout_prone & (_smooth_noise(rng, (h, w), 20.0 / pixel_scale) > -0.3)
    invalid |= _smooth_noise(rng, (h, w), 12.0 / pixel_scale) > 2.75 - 10 * sensor.speckle_share
    if sensor.elliptic_view:
        invalid |= ~depth_view((h, w), sensor)
    invalid |= (mm < max(camera.min_depth_mm, 1.0)) | (mm > camera.max_depth_mm)
    mm[invalid] = 0
    return (np.minimum(mm, 65535.0) + 0.5).astype(np.uint16)


def depth_view(shape: tuple[int, int], sensor: DepthSensor) -> np.ndarray:
    """Where the depth sensor sees at all: everywhere, or inside the ellipse
    inscribed in the image (``elliptic_view``)."""
    h, w = shape
    if not sensor.elliptic_view:
        return np.ones(shape, bool)
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - (w - 1) / 2) / (w / 2)) ** 2 + ((yy - (h - 1) / 2) / (h / 2)) ** 2 <= 1.0


SYNTH_SENSORS: dict[str, DepthSensor] = {
    "d415-gmrpd": DepthSensor(bands_unknown=False),
    # the other presets: the D400 family's processing (bands scaled to each camera's
    # width) with the preset's own error law as its noise
    # (the D435's depth aligned to its narrower colour view: its imager's 0.25 px, in colour pixels)
    "d435": DepthSensor(noise_px=CAMERAS["d435"].noise.disparity_px, left_band=(17.0, 0.9), right_band=(8.0, 0.0), band_ragged_px=8.0,
                        bottom_rows=0.0),
    "d435-depth": DepthSensor(noise_px=0.25, left_band=(17.0, 0.9), right_band=(8.0, 0.0), band_ragged_px=8.0, bottom_rows=0.0),
    "d455": DepthSensor(noise_px=CAMERAS["d455"].noise.disparity_px, left_band=(25.0, 0.9), right_band=(12.0, 0.0),
                        band_ragged_px=12.0, bottom_rows=0.0),
    "d455-depth": DepthSensor(noise_px=0.25, left_band=(25.0, 0.9), right_band=(12.0, 0.0), band_ragged_px=12.0, bottom_rows=0.0),
    # passive stereo: no projector (more dropouts)
    "zed2": DepthSensor(noise_px=0.35, left_band=(25.0, 0.9), right_band=(12.0, 0.0), band_ragged_px=12.0, bottom_rows=0.0,
                        speckle_share=0.01),
    # structured light: disparity in 1/8 pixel steps (the Kinect's)
    "kinect": DepthSensor(noise_px=0.056, quantisation_px=0.125, left_band=(8.0, 0.9), right_band=(8.0, 0.0),
                          band_ragged_px=6.0, bottom_rows=0.0),
    "azure-kinect-nfov": DepthSensor(kind="gaussian", elliptic_view=True),
}
"""The synthetic sensor of every camera preset (by camera name)."""


def sensor_for(camera: CameraModel) -> DepthSensor:
    """The synthetic depth sensor of ``camera``: its preset's (with the camera's own
    stereo error where it has another), else one built from its error law (stereo:
    scaled like the presets; any other: ``gaussian``)."""
    if camera.name in SYNTH_SENSORS:
        sensor = SYNTH_SENSORS[camera.name]
        if sensor.kind == "stereo" and camera.noise.kind == "stereo" and camera.noise.disparity_px != sensor.noise_px:
            return replace(sensor, noise_px=camera.noise.disparity_px)  # (the camera's own law: a camera file may give another)
        return sensor
    if camera.noise.kind == "stereo" and camera.baseline_mm is not None:
        w = camera.width
        return DepthSensor(noise_px=camera.noise.disparity_px, left_band=(0.02 * w, 0.9), right_band=(0.01 * w, 0.0),
                           band_ragged_px=0.01 * w, bottom_rows=0.0)
    return DepthSensor(kind="gaussian")


def camera_response(
    linear: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    frame_shape: tuple[int, int],
    exposure: float,
    white_balance: tuple[float, float, float],
) -> np.ndarray:
    """Exposure, white balance, vignetting and the sRGB-like gamma: linear
    radiance (``... x 3``) of the pixels at ``rows, cols`` of a frame of
    ``frame_shape`` -> display values in [0, 255] (float32)."""
    h, w = frame_shape
    vign = 1.0 - 0.18 * (((cols - w / 2) / (w / 2)) ** 2 + ((rows - h / 2) / (h / 2)) ** 2)
    gain = np.asarray(white_balance, np.float32) * np.float32(exposure)
    img = np.clip(linear * (vign[..., None].astype(np.float32) * gain), 0.0, 1.0)
    if img.ndim == 2:
        return np.power(img, np.float32(1 / 2.2)) * np.float32(255.0)
    return cv2.pow(img, 1 / 2.2) * np.float32(255.0)


def sensor_rgb(display: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """uint8 colour image from display values: optical blur and sensor noise
    (roughly Gaussian, from the sum of two uniform random bytes)."""
    h, w = display.shape[:2]
    u8 = cv2.convertScaleAbs(display)
    u8 = cv2.GaussianBlur(u8, (0, 0), float(rng.uniform(0.5, 1.1)))
    sigma = float(rng.uniform(1.0, 3.0))
    pair = rng.integers(0, 256, (2, h, w), dtype=np.uint8)
    noise = (pair[0].astype(np.int16) + pair[1] - 255) * np.float32(sigma / 104.0)
    return cv2.add(u8, cv2.merge([noise, noise, noise]), dtype=cv2.CV_8U)
