"""Over time: the ground of a stream's previous frames as a prior for the next.

A camera on a wheelchair or a robot does not jump: between two frames 33 ms
apart its height changes by millimetres and its pitch and roll by tenths of a
degree.  The plane one frame's depth gives is noisy, and where the ground is
mostly hidden it can be wrong or missing.  So a stream's ground is filtered:
each frame's plane (Eq. 5's plane, ``d = a u + b v + c``) is blended with the
filtered plane of the frames before it, an exponential filter of the plane's
parameters; a frame whose plane would move the camera farther than
:data:`MAX_STEP` from the filtered one keeps the filtered plane instead (an
outlier: a wall taken for the ground, a frame of feet), and so does a frame
without a plane, for at most ``max_age`` frames in a row, after which the
frame's own plane is taken afresh (the camera did move: onto a ramp, over a kerb).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import CameraModel, FrameGeometry
from .depth_smoothing import DepthSmoother
from .ground import GroundPlane

__all__ = ["MAX_STEP", "PREVIOUS_FRAMES", "Prior", "with_prior", "GroundTracker", "stream_tracker"]

MAX_STEP = {"height_m": 0.03, "pitch_deg": 2.0, "roll_deg": 2.0}
"""The most a camera's pose may change from the filtered ground in one frame:
2 degrees in 33 ms is 60 degrees a second, more than any wheelchair rocks."""
PREVIOUS_FRAMES = "previous frames"
"""``ground_method`` of a frame whose ground is the filtered one of the frames before."""


@dataclass(frozen=True)
class Prior:
    """The filtered ground of the previous frames and its share in the blend
    (0: this frame's alone; 0.5: equal shares)."""

    plane: GroundPlane
    weight: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.weight < 1.0:
            raise ValueError(f"the prior's weight must be in [0, 1), got {self.weight}")


def with_prior(plane: GroundPlane | None, prior: Prior, camera: CameraModel, geometry: FrameGeometry
               ) -> tuple[GroundPlane | None, str | None]:
    """This frame's ground given the prior: ``(plane, method)``, where method is
    :data:`PREVIOUS_FRAMES` when the prior stands in for a missing or outlying
    plane, None when the frame's own plane was blended with it.

    Examples
    --------
    >>> from drivable.geometry import D415, GMRPD_GEOMETRY, disparity_camera
    >>> cam = disparity_camera(D415, GMRPD_GEOMETRY)
    >>> p0, p1 = GroundPlane(0.0, 0.25, -40.0), GroundPlane(0.0, 0.26, -41.0)
    >>> blended, method = with_prior(p1, Prior(p0, 0.5), cam, GMRPD_GEOMETRY)
    >>> round(blended.b, 3), method
    (0.255, None)
    >>> with_prior(None, Prior(p0), cam, GMRPD_GEOMETRY)[1]
    'previous frames'
    """
    if plane is None:
        return prior.plane, PREVIOUS_FRAMES
    before, now = prior.plane.camera_pose(camera, geometry), plane.camera_pose(camera, geometry)
    if not np.isfinite(now["height_m"]) or any(abs(now[k] - before[k]) > step for k, step in MAX_STEP.items()):
        return prior.plane, PREVIOUS_FRAMES
    w = prior.weight
    p = prior.plane
    blended = GroundPlane(w * p.a + (1 - w) * plane.a, w * p.b + (1 - w) * plane.b, w * p.c + (1 - w) * plane.c,
                          plane.residual_px, plane.inliers)
    return blended, None


@dataclass
class GroundTracker:
    """The filter over a stream: :meth:`prior` before a frame, :meth:`update` with
    its result after it.

    ``weight`` is the previous frames' share in each blend: the filter's time
    constant is about ``weight / (1 - weight)`` frames (0.5: one frame); 0 blends
    nothing but still keeps the previous ground for a frame without one or with
    an outlying one.  ``max_age`` is how many frames in a row the previous ground
    may stand in.  ``smoother``: the stream's depth filter
    (:mod:`~drivable.sslg.depth_smoothing`), passed to each frame with the prior."""

    weight: float = 0.0
    max_age: int = 5
    plane: GroundPlane | None = None
    age: int = 0
    smoother: DepthSmoother | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.weight < 1.0 or self.max_age < 1:
            raise ValueError(f"ground tracking needs a weight in [0, 1) and max_age >= 1, got {self.weight} and {self.max_age}")

    def prior(self) -> Prior | None:
        if self.plane is None or self.age >= self.max_age:
            return None
        return Prior(self.plane, self.weight)

    def after(self, result) -> None:
        """After a frame: what its :class:`~drivable.sslg.pipeline.SSLGResult` found."""
        self.update(result.plane if result.ok else None, result.ground_method)

    def update(self, plane: GroundPlane | None, method: str | None) -> None:
        """After a frame: its (blended) plane and how it was found."""
        if plane is not None and method != PREVIOUS_FRAMES:
            self.plane, self.age = plane, 0
        elif self.plane is not None:
            self.age += 1


def stream_tracker(camera: CameraModel, geometry: FrameGeometry, ground_tracking: float | None = None,
                   depth_smoothing: float | None = None) -> GroundTracker | None:
    """The state of a stream of ``camera``'s frames in ``geometry``: the ground tracked
    with weight ``ground_tracking`` and the depth smoothed with ``alpha = depth_smoothing``
    (either alone: the other off, a ground tracker of weight 0 holding the ground
    of a frame without one); None when both are None (every frame on its own)."""
    if ground_tracking is None and depth_smoothing is None:
        return None
    smoother = None if depth_smoothing is None else DepthSmoother(camera, geometry, alpha=depth_smoothing)
    return GroundTracker(weight=0.0 if ground_tracking is None else ground_tracking, smoother=smoother)
