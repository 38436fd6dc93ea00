"""Camera model and the one frame geometry used everywhere.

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

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["CameraModel", "FrameGeometry", "D415", "GMRPD_GEOMETRY"]


@dataclass(frozen=True)
class CameraModel:
    """Pinhole stereo camera, in full-resolution pixels and millimetres.

    ``cx``/``cy`` default to the image centre (the D415's principal point is not
    published with the dataset).
    """

    focal_px: float = 1367.6650
    baseline_mm: float = 55.0871
    width: int = 1280
    height: int = 720
    cx: float | None = None
    cy: float | None = None
    max_depth_mm: float = 10000.0

    @property
    def principal_point(self) -> tuple[float, float]:
        cx = (self.width - 1) / 2.0 if self.cx is None else float(self.cx)
        cy = (self.height - 1) / 2.0 if self.cy is None else float(self.cy)
        return cx, cy

    @property
    def fb(self) -> float:
        """Focal length times baseline (px*mm): disparity = fb / depth."""
        return self.focal_px * self.baseline_mm

    def valid_depth(self, depth_mm: np.ndarray) -> np.ndarray:
        """Depth 0 (no measurement) and depth beyond the camera's range are invalid."""
        return (depth_mm > 0) & (depth_mm <= self.max_depth_mm)

    def disparity_from_depth(self, depth_mm: np.ndarray) -> np.ndarray:
        """Eq. (4): disparity in pixels, 0 where the depth is invalid."""
        depth = np.asarray(depth_mm, dtype=np.float32)
        valid = self.valid_depth(depth)
        out = np.zeros(depth.shape, np.float32)
        np.divide(np.float32(self.fb), depth, out=out, where=valid)
        return out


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
