"""Cameras, frames and poses: the camera model, the frame geometry, pixel rays,
camera poses, and the checks every entry point makes of an RGB-D frame.

The GMRPD frames are 1280x720.  The authors' processing (and every stage of
this package) works on the crop rows 0..689, columns 180..1099 (end exclusive),
resized to 640x480: the *processing geometry*.  Ground truth is compared in the
same geometry, and labels can be mapped back to the full frame on request.

Disparity follows Eq. (4) of the paper with the camera looking straight ahead:
``disparity = f * b / depth``, in pixels of the *full-resolution* sensor, as in
the authors' reference implementation (the disparity is not rescaled when the
crop is resized).
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass, replace
from typing import Literal

import cv2
import numpy as np

__all__ = [
    "CameraModel",
    "MOUNTED_ROLLS",
    "DepthNoise",
    "UNKNOWN_SENSOR_NOISE",
    "RANGE_ERROR_FACTOR",
    "FrameGeometry",
    "CameraPose",
    "FrameError",
    "D415",
    "GMRPD_GEOMETRY",
    "PROCESSING_WIDTH",
    "whole_frame_geometry",
    "processing_shape",
    "default_geometry",
    "disparity_camera",
    "camera_rotation",
    "pixel_rays",
    "normalised_depth",
    "check_rgbd",
]


class FrameError(ValueError):
    """A frame that cannot be processed (bad dtype or size, no valid depth...)."""


DepthNoiseKind = Literal["stereo", "quadratic", "tof", "lidar", "none"]


@dataclass(frozen=True)
class DepthNoise:
    """How a depth sensor's random error grows with distance.

    ``stereo`` (active or passive stereo, structured light): a constant disparity
    error ``disparity_px`` of the depth camera, so ``sigma_Z = Z^2 sigma_d / (f b)``
    (Eq. 4 differentiated); ``quadratic``: the same law given directly,
    ``sigma_Z = quadratic_mm_per_m2 * Z^2`` (no baseline needed); ``tof`` (time of
    flight) and ``lidar``: ``sigma_Z = offset_mm + relative * Z``; ``none``: no
    error model (no range limit).

    Examples
    --------
    GMRPD's D415 (f b = 75340 px mm, 0.25 px measured on its frames): the error
    reaches 12.5 cm (2.5 anomaly heights, :data:`RANGE_ERROR_FACTOR`) at 6.1 m.

    >>> round(D415.noise.max_range_mm(RANGE_ERROR_FACTOR * 50.0, D415))
    6138
    >>> DepthNoise("tof", offset_mm=17.0, relative=0.001).max_range_mm(50.0, D415)
    33000.0
    """

    kind: DepthNoiseKind = "stereo"
    disparity_px: float = 0.25
    quadratic_mm_per_m2: float = 0.0
    offset_mm: float = 0.0
    relative: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in DepthNoiseKind.__args__:
            raise ValueError(f"depth noise kind must be one of {', '.join(DepthNoiseKind.__args__)}, got {self.kind!r}")
        if min(self.disparity_px, self.quadratic_mm_per_m2, self.offset_mm, self.relative) < 0:
            raise ValueError("depth noise parameters must not be negative")

    def sigma_mm(self, z_mm: float | np.ndarray, camera: "CameraModel") -> np.ndarray:
        """The depth error (one standard deviation, mm) at depth ``z_mm``."""
        z = np.asarray(z_mm, np.float64)
        if self.kind == "stereo":
            return z**2 * (self.disparity_px / camera.fb)
        if self.kind == "quadratic":
            return z**2 * (self.quadratic_mm_per_m2 * 1e-6)
        if self.kind == "none":
            return np.zeros_like(z)
        return self.offset_mm + self.relative * z

    def disparity_sigma(self, disparity: float | np.ndarray, camera: "CameraModel", fb: float) -> np.ndarray:
        """The error (one standard deviation) of a disparity ``fb / Z`` in its own
        units: ``fb sigma_Z / Z^2`` (``d(fb / Z) = fb dZ / Z^2``); NaN where there is none.

        >>> float(DepthNoise("stereo", 0.25).disparity_sigma(50.0, D415, D415.fb))
        0.25
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            z = fb / np.asarray(disparity, np.float64)
            return fb * self.sigma_mm(z, camera) / (z * z)

    def max_range_mm(self, error_mm: float, camera: "CameraModel") -> float:
        """The depth at which the error reaches ``error_mm`` (inf if it never does)."""
        if self.kind == "none" or (self.kind == "stereo" and self.disparity_px == 0):
            return float("inf")
        if self.kind == "stereo":
            return float(np.sqrt(error_mm * camera.fb / self.disparity_px))
        if self.kind == "quadratic":
            return float(np.sqrt(error_mm / (self.quadratic_mm_per_m2 * 1e-6))) if self.quadratic_mm_per_m2 > 0 else float("inf")
        if self.offset_mm >= error_mm:
            return 0.0
        return float("inf") if self.relative == 0 else (error_mm - self.offset_mm) / self.relative

    def height_range_mm(self, error_mm: float, camera_height_mm: float, camera: "CameraModel") -> float:
        """The depth out to which the error of a pixel's *height* above the ground
        stays within ``error_mm``.  Along a viewing ray ``height = h (1 - d_g / d)``,
        so a depth error ``sigma_Z`` moves a ground pixel's height by about
        ``h sigma_Z / Z``: small for a low camera, not for a high one.

        Examples
        --------
        >>> round(D415.noise.height_range_mm(50 / 3, 1500.0, D415))
        3340
        """
        z = _depth_samples(max(camera.min_depth_mm, 100.0), max(camera.max_depth_mm, 200.0))
        ok = camera_height_mm * self.sigma_mm(z, camera) / z <= error_mm
        if ok.all():
            return float("inf")
        if not ok.any():
            return 0.0
        first = int(np.argmax(ok))  # (very near pixels of a ToF camera may be too noisy: skipped)
        bad = np.flatnonzero(~ok[first:])
        return float("inf") if bad.size == 0 else float(z[first + bad[0] - 1])


@functools.lru_cache(maxsize=16)
def _depth_samples(near_mm: float, far_mm: float) -> np.ndarray:
    """400 depths from ``near_mm`` to ``far_mm``, evenly spaced in log (read-only:
    shared by every frame of a camera; ``np.geomspace`` costs a frame 60 us)."""
    z = np.geomspace(near_mm, far_mm, 400)
    z.flags.writeable = False
    return z


RANGE_ERROR_FACTOR = 2.5
"""The ground is trusted out to where the sensor's depth error (one sigma) reaches
this many anomaly heights: for GMRPD's D415 (0.25 px measured on its frames) 6.1 m,
where its hand labels end the drivable area (6.0-6.5 m in all five frames)."""
UNKNOWN_SENSOR_NOISE = DepthNoise("quadratic", quadratic_mm_per_m2=3.3183)
"""For a camera of which only the intrinsics are known: the error law of most
RGB-D cameras (stereo, structured light: growing with Z^2), as large as GMRPD's
D415 has it (0.25 px at f b = 75340 px mm: 3.3 mm at 1 m, 12.5 cm at 6.1 m)."""


def _millimetres(raw: np.ndarray, scale_mm: float) -> np.ndarray:
    """``raw * scale_mm`` rounded to uint16 millimetres; 0 where not finite or out of range."""
    mm = raw * scale_mm
    mm[~np.isfinite(mm) | (mm > np.iinfo(np.uint16).max) | (mm < 0)] = 0
    return np.rint(mm).astype(np.uint16)


@functools.lru_cache(maxsize=8)
def _millimetres_of_u16(scale_mm: float) -> np.ndarray:
    """:func:`_millimetres` of every uint16 value, a table (half the time of the arithmetic per frame)."""
    table = _millimetres(np.arange(65536, dtype=np.float64), scale_mm)
    table.flags.writeable = False
    return table


MOUNTED_ROLLS = (0, 90, 180, 270)
"""The ways a camera may be mounted about its optical axis (``CameraModel.mounted_roll``),
in degrees clockwise as seen from behind it: 0 upright; 90 on its side, its right
side down (the ground fills the right of its frames); 180 upside down (hanging
under a shelf or an arm: the ground at the top); 270 on its other side, its left side down."""


@dataclass(frozen=True)
class CameraModel:
    """A pinhole RGB-D camera whose depth is registered to its colour image, in
    full-resolution pixels and millimetres.

    ``fy`` defaults to ``fx``, ``cx``/``cy`` to the image centre (the D415's
    principal point is not published with GMRPD).  ``baseline_mm`` is the stereo
    baseline of a stereo depth camera; it is only needed for a stereo noise
    model (the label generator works from depth alone).  Raw depth images hold
    ``depth_scale_mm`` millimetres per unit (1 for mm, 1000/256 for metres*256,
    0.2 for TUM's 5000 per metre); depth outside ``min_depth_mm``..``max_depth_mm``
    is invalid.  ``mounted_roll``: the camera is mounted rolled by a quarter turn
    (:data:`MOUNTED_ROLLS`: 90 or 270 on its side, 180 upside down, hanging under a
    shelf or an arm, so that the ground fills the top of its images); the label
    generator turns such frames upright first (:meth:`upright`) and its results
    back.  The defaults are the D415 of GMRPD.
    """

    fx: float = 1367.6650
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    width: int = 1280
    height: int = 720
    baseline_mm: float | None = 55.0871
    depth_scale_mm: float = 1.0
    min_depth_mm: float = 0.0
    max_depth_mm: float = 10000.0
    noise: DepthNoise = DepthNoise()
    name: str = "d415-gmrpd"
    mounted_roll: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.mounted_roll, bool) or self.mounted_roll not in MOUNTED_ROLLS:
            raise ValueError(f"mounted_roll must be one of {', '.join(map(str, MOUNTED_ROLLS))} (degrees), got {self.mounted_roll!r}")
        if not self.fx > 0 or (self.fy is not None and not self.fy > 0):
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if self.width < 2 or self.height < 2:
            raise ValueError(f"image size must be at least 2x2, got {self.width}x{self.height}")
        if self.baseline_mm is not None and not self.baseline_mm > 0:
            raise ValueError(f"baseline must be positive (or None), got {self.baseline_mm}")
        if not self.depth_scale_mm > 0:
            raise ValueError(f"depth scale must be positive, got {self.depth_scale_mm}")
        if not 0 <= self.min_depth_mm < self.max_depth_mm:
            raise ValueError(f"need 0 <= min depth < max depth, got {self.min_depth_mm}, {self.max_depth_mm}")
        if self.noise.kind == "stereo" and self.noise.disparity_px > 0 and self.baseline_mm is None:
            raise ValueError("a stereo depth noise model needs the stereo baseline (--baseline), or choose --depth-noise tof/lidar/none")

    @property
    def upside_down(self) -> bool:
        """Whether the camera is mounted upside down (``mounted_roll`` 180)."""
        return self.mounted_roll == 180

    @property
    def focal_px(self) -> float:
        """The horizontal focal length ``fx``."""
        return self.fx

    @property
    def fy_px(self) -> float:
        return self.fx if self.fy is None else float(self.fy)

    @property
    def principal_point(self) -> tuple[float, float]:
        cx = (self.width - 1) / 2.0 if self.cx is None else float(self.cx)
        cy = (self.height - 1) / 2.0 if self.cy is None else float(self.cy)
        return cx, cy

    @property
    def fb(self) -> float:
        """Focal length times baseline (px*mm): disparity = fb / depth (Eq. 4)."""
        if self.baseline_mm is None:
            raise ValueError(f"camera {self.name!r} has no stereo baseline")
        return self.fx * self.baseline_mm

    def downscaled(self, factor: int) -> "CameraModel":
        """The same camera on a pixel grid ``factor`` times coarser (pixel centres kept).

        Examples
        --------
        >>> D415.downscaled(2).focal_px, D415.downscaled(2).width
        (683.8325, 640)
        """
        if factor == 1:
            return self
        cx, cy = self.principal_point
        return replace(self, fx=self.fx / factor, fy=None if self.fy is None else self.fy / factor,
                       width=self.width // factor, height=self.height // factor,
                       cx=(cx + 0.5) / factor - 0.5, cy=(cy + 0.5) / factor - 0.5)

    def upright(self) -> "CameraModel":
        """The camera as its frames are once turned upright (``mounted_roll``
        cleared; :func:`~drivable.sslg.mounting.turned_upright`): upside down,
        pixel ``(u, v)`` moves to ``(W-1-u, H-1-v)``; on its right side (90) the
        frame is turned clockwise, ``(u, v)`` to ``(H-1-v, u)``; on its left side
        (270) anticlockwise, ``(u, v)`` to ``(v, W-1-u)``.  The principal point
        moves with its pixel; on a side the focal lengths and the sizes swap.

        Examples
        --------
        >>> cam = CameraModel(fx=500.0, width=640, height=480, cx=300.0, cy=250.0, mounted_roll=180)
        >>> up = cam.upright(); up.principal_point, up.upside_down
        ((339.0, 229.0), False)
        >>> side = replace(cam, mounted_roll=90, fy=510.0).upright()
        >>> side.width, side.height, side.fx, side.fy, side.principal_point
        (480, 640, 510.0, 500.0, (229.0, 300.0))
        """
        roll = self.mounted_roll
        if roll == 0:
            return self
        if roll == 180:
            cx, cy = self.principal_point
            return replace(self, cx=None if self.cx is None else self.width - 1 - cx,
                           cy=None if self.cy is None else self.height - 1 - cy, mounted_roll=0)
        # (a centred principal point stays centred, None; a side's new coordinate is the other's, flipped or not)
        cx, cy = self.principal_point
        if roll == 90:
            new_cx = None if self.cy is None else self.height - 1 - cy
            new_cy = None if self.cx is None else cx
        else:
            new_cx = None if self.cy is None else cy
            new_cy = None if self.cx is None else self.width - 1 - cx
        return replace(self, fx=self.fy_px, fy=None if self.fy is None else self.fx, width=self.height, height=self.width,
                       cx=new_cx, cy=new_cy, mounted_roll=0)

    def valid_depth(self, depth_mm: np.ndarray) -> np.ndarray:
        """Depth 0 (no measurement) and depth outside the camera's range are invalid."""
        valid = (depth_mm > 0) & (depth_mm <= self.max_depth_mm)
        return valid & (depth_mm >= self.min_depth_mm) if self.min_depth_mm > 0 else valid

    def disparity_from_depth(self, depth_mm: np.ndarray) -> np.ndarray:
        """Eq. (4): disparity in pixels, 0 where the depth is invalid."""
        if isinstance(depth_mm, np.ndarray) and depth_mm.dtype == np.uint16:  # (one table lookup per pixel)
            return np.take(_disparity_table(self.fb, self.min_depth_mm, self.max_depth_mm), depth_mm)
        depth = np.asarray(depth_mm, dtype=np.float32)
        valid = self.valid_depth(depth)
        out = np.zeros(depth.shape, np.float32)
        np.divide(np.float32(self.fb), depth, out=out, where=valid)
        return out

    def depth_to_mm(self, raw: np.ndarray) -> np.ndarray:
        """A raw depth image in the camera's units -> uint16 millimetres (0 = none).

        Examples
        --------
        >>> CameraModel(depth_scale_mm=0.2).depth_to_mm(np.array([[0, 5000, 12345]], np.uint16)).tolist()
        [[0, 1000, 2469]]
        """
        if raw.dtype == np.uint16:
            return raw if self.depth_scale_mm == 1.0 else np.take(_millimetres_of_u16(self.depth_scale_mm), raw)
        return _millimetres(np.asarray(raw, np.float64), self.depth_scale_mm)

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "CameraModel":
        """The inverse of :meth:`as_dict`; also reads the first format (``focal_px``)."""
        d = dict(d)
        if "focal_px" in d:
            d.setdefault("fx", d.pop("focal_px"))
        if "upside_down" in d:  # (camera files before quarter turns: upside down or not)
            upside_down = d.pop("upside_down")
            if not isinstance(upside_down, bool):
                raise ValueError(f"upside_down must be true or false, got {upside_down!r}")
            d.setdefault("mounted_roll", 180 if upside_down else 0)
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown camera fields: {', '.join(sorted(unknown))}")
        if isinstance(d.get("noise"), dict):
            d["noise"] = DepthNoise(**d["noise"])
        return cls(**d)


D415 = CameraModel()


@dataclass(frozen=True)
class FrameGeometry:
    """Crop and resize between the full frame and the processing geometry."""

    full_height: int = 720
    full_width: int = 1280
    row_start: int = 0
    row_stop: int = 690
    col_start: int = 180
    col_stop: int = 1100
    proc_height: int = 480
    proc_width: int = 640

    def __post_init__(self) -> None:
        if not (0 <= self.row_start < self.row_stop <= self.full_height and 0 <= self.col_start < self.col_stop <= self.full_width):
            raise ValueError(f"crop rows {self.row_start}..{self.row_stop}, columns {self.col_start}..{self.col_stop} "
                             f"do not fit a {self.full_width}x{self.full_height} frame")
        if self.proc_height < 16 or self.proc_width < 16:
            raise ValueError(f"processing size {self.proc_width}x{self.proc_height} is too small (at least 16x16)")

    @property
    def crop_shape(self) -> tuple[int, int]:
        return self.row_stop - self.row_start, self.col_stop - self.col_start

    @property
    def proc_shape(self) -> tuple[int, int]:
        return self.proc_height, self.proc_width

    @property
    def full_shape(self) -> tuple[int, int]:
        return self.full_height, self.full_width

    @property
    def scale(self) -> tuple[float, float]:
        """Full-resolution pixels per processing pixel, (rows, columns)."""
        ch, cw = self.crop_shape
        return ch / self.proc_height, cw / self.proc_width

    def crop(self, image: np.ndarray) -> np.ndarray:
        """Cut the crop out of a full-size frame (checks the frame's size)."""
        if image.shape[:2] != self.full_shape:
            raise ValueError(
                f"expected a {self.full_width}x{self.full_height} frame, got "
                f"{image.shape[1]}x{image.shape[0]}"
            )
        return image[self.row_start : self.row_stop, self.col_start : self.col_stop]

    def nearest_to_proc(self, image: np.ndarray) -> np.ndarray:
        """Crop and nearest-neighbour resize to the processing size (OpenCV convention:
        source index = floor(target index * scale), the convention of the data
        README's published scores).

        Used for label maps and ground truth; a map that already has the
        processing size is returned unchanged.
        """
        if image.shape[:2] == self.proc_shape:
            return image
        crop = self.crop(image)
        return cv2.resize(crop, (self.proc_width, self.proc_height), interpolation=cv2.INTER_NEAREST)

    def area_to_proc(self, image: np.ndarray) -> np.ndarray:
        """Crop and area-average resize (for colour images)."""
        crop = self.crop(image)
        return cv2.resize(crop, (self.proc_width, self.proc_height), interpolation=cv2.INTER_AREA)

    def turned(self, mounted_roll: int = 180) -> "FrameGeometry":
        """The same crop of the frame of a camera mounted at ``mounted_roll``, turned
        upright (see :meth:`CameraModel.upright`): by 180 deg, or on a side by a
        quarter turn, the sizes swapped.

        >>> g = FrameGeometry().turned()  # (GMRPD's crop: rows 0..689, columns 180..1099 of 720x1280)
        >>> g.row_start, g.row_stop, g.col_start, g.col_stop
        (30, 720, 180, 1100)
        >>> g = FrameGeometry().turned(90)  # (clockwise: the rows become columns counted from the right)
        >>> g.full_shape, (g.row_start, g.row_stop, g.col_start, g.col_stop), g.proc_shape
        ((1280, 720), (180, 1100, 30, 720), (640, 480))
        """
        h, w = self.full_shape
        if mounted_roll == 0:
            return self
        if mounted_roll == 180:
            return replace(self, row_start=h - self.row_stop, row_stop=h - self.row_start,
                           col_start=w - self.col_stop, col_stop=w - self.col_start)
        if mounted_roll == 90:
            rows, cols = (self.col_start, self.col_stop), (h - self.row_stop, h - self.row_start)
        elif mounted_roll == 270:
            rows, cols = (w - self.col_stop, w - self.col_start), (self.row_start, self.row_stop)
        else:
            raise ValueError(f"mounted_roll must be one of {', '.join(map(str, MOUNTED_ROLLS))}, got {mounted_roll!r}")
        return FrameGeometry(full_height=w, full_width=h, row_start=rows[0], row_stop=rows[1], col_start=cols[0],
                             col_stop=cols[1], proc_height=self.proc_width, proc_width=self.proc_height)

    def label_to_full(self, label: np.ndarray) -> np.ndarray:
        """Map a processing-size label back to the full frame; unknown (0) outside the crop."""
        if label.shape[:2] != self.proc_shape:
            raise ValueError(f"expected a {self.proc_width}x{self.proc_height} label, got {label.shape[1]}x{label.shape[0]}")
        ch, cw = self.crop_shape
        full = np.zeros(self.full_shape, dtype=label.dtype)
        full[self.row_start : self.row_stop, self.col_start : self.col_stop] = cv2.resize(
            label, (cw, ch), interpolation=cv2.INTER_NEAREST
        )
        return full


GMRPD_GEOMETRY = FrameGeometry()

PROCESSING_WIDTH = 640
"""Frames other than GMRPD's are processed whole with their longer side (their width,
but for frames taller than wide) this long, their aspect kept (the paper's processing
size is 640x480): a camera on its side is processed as finely as upright."""


def processing_shape(height: int, width: int, longest: int = PROCESSING_WIDTH) -> tuple[int, int]:
    """``(height, width)`` with the longer side ``longest``, the aspect kept.

    >>> processing_shape(480, 848), processing_shape(1280, 720)
    ((362, 640), (640, 360))
    """
    if height > width:
        return longest, max(int(round(longest * width / height)), 2)
    return max(int(round(longest * height / width)), 2), longest


def whole_frame_geometry(width: int, height: int, proc_width: int | None = None, proc_height: int | None = None) -> FrameGeometry:
    """The whole frame, resized to ``proc_width`` with its aspect kept (or to
    ``proc_height``); neither given, its longer side to :data:`PROCESSING_WIDTH`.

    Examples
    --------
    >>> g = whole_frame_geometry(1242, 375)
    >>> g.proc_shape, g.crop_shape
    ((193, 640), (375, 1242))
    >>> whole_frame_geometry(720, 1280).proc_shape  # (taller than wide: the frame of a camera on its side, say)
    (640, 360)
    """
    if proc_width is None and proc_height is None:
        proc_height, proc_width = processing_shape(height, width)
    if proc_height is None:
        proc_height = max(int(round(proc_width * height / width)), 2)
    if proc_width is None:
        proc_width = max(int(round(proc_height * width / height)), 2)
    return FrameGeometry(height, width, 0, height, 0, width, proc_height, proc_width)


def default_geometry(camera: CameraModel, width: int | None = None, height: int | None = None) -> FrameGeometry:
    """The processing geometry of ``camera``'s frames: GMRPD's crop (rows 0..689,
    columns 180..1099 -> 640x480) for 1280x720 frames of the GMRPD D415, so that
    reference mode keeps its parity with the authors' demo; the whole frame with its
    longer side 640 for any other camera or size."""
    width = camera.width if width is None else width
    height = camera.height if height is None else height
    gmrpd = (camera.fx, camera.fy_px, camera.principal_point) == (D415.fx, D415.fy_px, D415.principal_point)
    if gmrpd and (width, height) == GMRPD_GEOMETRY.full_shape[::-1]:
        return GMRPD_GEOMETRY
    return whole_frame_geometry(width, height)



@functools.lru_cache(maxsize=16)
def _disparity_table(fb: float, min_depth_mm: float, max_depth_mm: float) -> np.ndarray:
    """Eq. (4) for every uint16 depth: ``fb / Z`` in float32, 0 where Z is invalid
    (the same numbers :meth:`CameraModel.disparity_from_depth` computes pixel by pixel)."""
    depth = np.arange(65536, dtype=np.float32)
    valid = (depth > 0) & (depth <= max_depth_mm) & (depth >= min_depth_mm)
    table = np.zeros(depth.shape, np.float32)
    np.divide(np.float32(fb), depth, out=table, where=valid)
    table.flags.writeable = False
    return table

def disparity_camera(camera: CameraModel, geometry: FrameGeometry) -> CameraModel:
    """The camera as the label generator sees it, whatever its own disparity scale.

    The v-disparity stages (their sigma 3, threshold 30, +-3 px band, Hough gaps)
    were set for GMRPD's D415 at 640x480.  Every camera is therefore given the
    *virtual baseline* that makes its disparity ``f b / Z`` per processing pixel
    that of GMRPD's D415 in its crop: ``b = 55.0871 mm * 1.4375 / s`` with ``s``
    the camera's full-resolution pixels per processing pixel.  Then a ground
    plane at a given height and pitch draws the same line in every camera's
    v-disparity map (Eq. 5: its slope is ``b s cos(theta) / h`` per processing
    row).  For GMRPD's D415 in its crop this is the D415 itself.

    Examples
    --------
    >>> disparity_camera(D415, GMRPD_GEOMETRY).baseline_mm
    55.0871
    >>> kinect = CameraModel(fx=525.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"))
    >>> round(disparity_camera(kinect, whole_frame_geometry(640, 480)).baseline_mm, 2)
    79.19
    """
    ratio = GMRPD_GEOMETRY.scale[1] / geometry.scale[1]
    return replace(camera, baseline_mm=GMRPD_BASELINE_MM * ratio, noise=DepthNoise("none"))


GMRPD_BASELINE_MM = 55.0871
"""The stereo baseline of GMRPD's D415: the unit of the label generator's disparity."""


@dataclass(frozen=True)
class CameraPose:
    """Where the camera sits over the ground: height (m), pitch down and roll (degrees)."""

    height_m: float
    pitch_deg: float
    roll_deg: float = 0.0


def camera_rotation(pose: CameraPose) -> np.ndarray:
    """The camera's axes in the ground frame (columns x, y, z).

    Ground frame: X right, Y down, Z forward along the ground; the camera is
    pitched down by ``pose.pitch_deg`` and rolled by ``pose.roll_deg``.

    Examples
    --------
    >>> np.allclose(camera_rotation(CameraPose(0.4, 0.0)), np.eye(3))
    True
    """
    t, r = np.deg2rad(pose.pitch_deg), np.deg2rad(pose.roll_deg)
    pitch = np.array([[1, 0, 0], [0, np.cos(t), np.sin(t)], [0, -np.sin(t), np.cos(t)]])
    roll = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return pitch @ roll


def pixel_rays(camera: CameraModel, rotation: np.ndarray | None = None, dtype: type = np.float32) -> np.ndarray:
    """The viewing ray of every pixel, ``H x W x 3``, scaled to camera-frame z = 1
    (so a ray's parameter at a hit is the camera-frame depth), rotated into the
    ground frame by ``rotation`` (:func:`camera_rotation`) when given.

    Examples
    --------
    >>> cam = CameraModel(fx=100.0, baseline_mm=50.0, width=4, height=2)
    >>> pixel_rays(cam, dtype=np.float64)[0, 0].tolist()
    [-0.015, -0.005, 1.0]
    """
    cx, cy = camera.principal_point
    u = ((np.arange(camera.width) - cx) / camera.focal_px).astype(dtype)[None, :]
    v = ((np.arange(camera.height) - cy) / camera.focal_px).astype(dtype)[:, None]
    R = np.eye(3) if rotation is None else np.asarray(rotation)
    rays = np.empty((camera.height, camera.width, 3), dtype)
    for i in range(3):
        rays[..., i] = dtype(R[i, 0]) * u + dtype(R[i, 1]) * v + dtype(R[i, 2])
    return rays


def normalised_depth(depth_mm: np.ndarray, camera: CameraModel = D415) -> np.ndarray:
    """Depth divided by the frame's largest valid depth, 0 where invalid (float32):
    GMRPD's ``depth_u8`` is ``round(255 *`` this ``)``.

    Examples
    --------
    >>> normalised_depth(np.array([[0, 1000, 4000]], np.uint16)).tolist()
    [[0.0, 0.25, 1.0]]
    """
    valid = camera.valid_depth(depth_mm)
    d = np.asarray(depth_mm, np.float32)
    top = np.float32(d[valid].max()) if valid.any() else np.float32(1.0)
    return np.where(valid, d / top, np.float32(0)).astype(np.float32)


UNREGISTERED_HINT = ("the depth must be registered to the colour image pixel for pixel (a RealSense: depth aligned "
                     "to colour, realsense-ros align_depth.enable or rs-align; a bag whose depth is in the depth camera's "
                     "own frame is registered by label, run and extract from its camera_info and transforms)")


def size_mismatch(rgb_shape: tuple[int, ...], depth_shape: tuple[int, ...]) -> str:
    """What is wrong where colour and depth differ in size (a folder's depth of the
    colour's shape is put on its grid before this is asked: these cannot be), with
    :data:`UNREGISTERED_HINT`.

    >>> size_mismatch((720, 1280), (480, 848))[:49]
    'RGB is 1280x720 but depth is 848x480: the depth m'
    """
    return f"RGB is {rgb_shape[1]}x{rgb_shape[0]} but depth is {depth_shape[1]}x{depth_shape[0]}: {UNREGISTERED_HINT}"


def check_rgbd(rgb: np.ndarray, depth_mm: np.ndarray, geometry: FrameGeometry | None = None) -> None:
    """Raise :class:`FrameError` unless ``rgb`` is HxWx3 uint8 and ``depth_mm`` HxW
    uint16 of the same size (and, with ``geometry``, of its full frame size)."""
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FrameError(f"RGB must be an HxWx3 uint8 array, got {getattr(rgb, 'dtype', type(rgb))} {getattr(rgb, 'shape', '')}")
    if not isinstance(depth_mm, np.ndarray) or depth_mm.ndim != 2:
        raise FrameError(f"depth must be an HxW array, got shape {getattr(depth_mm, 'shape', '')}")
    if depth_mm.dtype != np.uint16:
        raise FrameError(f"depth must be uint16 millimetres, got {depth_mm.dtype}")
    if rgb.shape[:2] != depth_mm.shape:
        raise FrameError(size_mismatch(rgb.shape[:2], depth_mm.shape))
    if geometry is not None and rgb.shape[:2] != geometry.full_shape:
        raise FrameError(
            f"frame is {rgb.shape[1]}x{rgb.shape[0]} but the camera's frames are {geometry.full_width}x{geometry.full_height} "
            "(give this camera with --camera FILE, or its intrinsics)"
        )
