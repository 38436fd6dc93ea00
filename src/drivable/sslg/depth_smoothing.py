"""Over time, in the sensor's units: an edge-preserving exponential filter of a
stream's disparity (beyond the paper).

A depth camera's random error is new in every frame, while what a pixel sees
changes little in 33 ms: the ground below a driving camera stays where it is in
the image, an object's face comes a few centimetres closer.  So each pixel's
disparity (inverse depth: the unit in which a stereo camera's error is constant)
is blended with its filtered value of the frame before,
``d = alpha d_now + (1 - alpha) d_before``, where the two differ by less than
``delta_sigmas`` of the camera's own error there (its
:class:`~drivable.geometry.DepthNoise`); a larger change is taken as it is (an
object's edge passing, a camera that turns), and so is a pixel without depth in
either frame.  This is the temporal filter the RealSense SDK offers
(``rs2::temporal_filter``: alpha 0.4, a threshold in disparity, here without
its persistence of missing depth), with the threshold taken from the camera's
error law so that it means the same for every camera.  A camera without an
error law (``DepthNoise("none")``) is passed through.  It works on the frame in
the processing geometry (:class:`~drivable.sslg.prepare.PreparedFrame`), in
default mode's disparity.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry import CameraModel, FrameGeometry, disparity_camera
from .prepare import PreparedFrame

__all__ = ["DepthSmoother"]


@dataclass
class DepthSmoother:
    """The filter over one stream, frame by frame (:meth:`__call__`), for frames of
    ``camera`` (its own error law) in ``geometry``.

    ``alpha``: the new frame's share (1 = no smoothing; 0.4 the SDK's default);
    ``delta_sigmas``: the largest change, in the camera's error (one sigma) at that
    depth, that is still taken for noise (1.5: on the synthetic drives of
    ``benchmarks/sequence.py`` 2 and 3 lowered the flicker more but made the
    rocking camera's pose shake more and, at 3, cost mIoU: the larger the
    tolerance, the more of a real change, an object coming closer, lags)."""

    camera: CameraModel
    geometry: FrameGeometry
    alpha: float = 0.4
    delta_sigmas: float = 1.5
    _previous: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0 or self.delta_sigmas < 0:
            raise ValueError(f"depth smoothing needs alpha in (0, 1] and delta_sigmas >= 0, got {self.alpha} and {self.delta_sigmas}")

    def reset(self) -> None:
        """Forget the previous frames (a new stream, or a gap in this one)."""
        self._previous = None

    def tolerance(self, disparity: np.ndarray) -> np.ndarray | np.float32:
        """The largest change of each disparity still taken for noise (NaN where there is
        none); one number for the error laws that are constant in disparity."""
        fb = disparity_camera(self.camera, self.geometry).fb
        if self.camera.noise.kind in ("stereo", "quadratic", "none"):
            return np.float32(self.delta_sigmas * fb * float(self.camera.noise.sigma_mm(1000.0, self.camera)) / 1e6)
        return (self.delta_sigmas * self.camera.noise.disparity_sigma(disparity, self.camera, fb)).astype(np.float32)

    def __call__(self, frame: PreparedFrame) -> PreparedFrame:
        """The stream's next frame with its disparity smoothed.

        Examples
        --------
        >>> from drivable.geometry import D415, GMRPD_GEOMETRY
        >>> smooth = DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.5)
        >>> rgb = np.zeros((1, 3, 3), np.uint8)
        >>> first = smooth(PreparedFrame(rgb, np.array([[20.0, 20.0, np.nan]], np.float32), np.array([[20, 20, -1]], np.int32)))
        >>> later = smooth(PreparedFrame(rgb, np.array([[20.3, 25.0, 30.0]], np.float32), np.array([[20, 25, 30]], np.int32)))
        >>> later.disparity.tolist(), later.disparity_int.tolist()  # noise (0.25 px is one sigma), a step, new depth
        ([[20.149999618530273, 25.0, 30.0]], [[20, 25, 30]])
        """
        d = frame.disparity
        previous = self._previous
        if previous is None or previous.shape != d.shape or self.alpha == 1.0:
            self._previous = d
            return frame
        change = d - previous
        with np.errstate(invalid="ignore"):  # (NaN: no depth in either frame; never blended)
            blend = np.abs(change) < self.tolerance(d)
            change *= np.float32(1.0 - self.alpha)
            smoothed = np.where(blend, d - change, d)
            rounded = np.where(blend, (smoothed + np.float32(0.5)).astype(np.int32), frame.disparity_int)
        self._previous = smoothed
        return replace(frame, disparity=smoothed, disparity_int=rounded)
