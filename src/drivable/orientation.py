"""Which way up a camera is mounted, judged on the frames it recorded.

A camera hanging under a bracket is often mounted upside down (rolled 180 deg).
Taken as upright, its ground lies at the top of the frame with its disparity growing
upwards, which no ground line of Eq. 5 does: its frames are mostly refused as no
ground (17.1 % mIoU on twelve D435 scenes, 93.8 when it is said to be upside down).
Turned by 180 deg, the same frames show the ground line.  :func:`judge_orientation`
labels each of a few frames both ways up and counts the frames that show their
ground only one way; ``label`` takes a camera whose frames show it only turned as
mounted upside down, unless its orientation is given (``--upside-down``,
``--upright``, ``upside_down`` in its camera file).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from .geometry import CameraModel, FrameError, FrameGeometry

__all__ = ["OrientationVote", "judge_orientation", "shows_ground_only_turned", "TURNED_MIN_SHARE", "TURNED_MAJORITY",
           "LIVE_JUDGED_FRAMES", "NO_GROUND_SHARE", "shows_ground"]

TURNED_MIN_SHARE = 0.05
"""A frame turned by 180 deg shows its ground where the ground found gives at least
this share of the frame drivable (and the frame as taken shows none)."""
NO_GROUND_SHARE = 0.01
"""A result that labels under 1 % of the frame drivable shows no ground to judge by:
the sliver a plane found on no ground leaves (the foot of an object or a railing in
a hanging camera's sky half)."""
TURNED_MAJORITY = 0.6
"""A camera is taken as the other way up where at least this share of the frames
looked at that show a ground either way (and two of them) show it only turned, and
none only as taken."""


def _drivable_share(result, camera: CameraModel) -> float:
    """The share of the frame labelled drivable, where the ground was found and the
    camera's roll above it agrees with the way up it was taken (within 90 deg of
    0, or of 180 deg for a camera taken as upside down); else 0.  ``result``: the
    label generator's (:class:`~drivable.sslg.SSLGResult`), or its ``summary()``
    (as a live engine gives it)."""
    if isinstance(result, dict):
        ok, pose = result.get("status") == "ok", result.get("camera") or {}
        share = float(result.get("class_fractions", {}).get("drivable", 0.0)) if ok else 0.0
    else:
        ok, pose = result.ok, result.camera_pose
        share = float(np.count_nonzero(result.label == 1)) / result.label.size if ok else 0.0
    if not ok:
        return 0.0
    roll = abs(pose.get("roll_deg", 0.0))
    if (roll > 90.0) != camera.upside_down:  # (the ground found says the camera is the other way up)
        return 0.0
    return share


def shows_ground_only_turned(as_taken, turned, camera: CameraModel) -> bool:
    """Whether the label generator's result (or its summary) on a frame ``turned``
    by 180 deg (the ``camera`` as taken, turned) shows the ground (at least :data:`TURNED_MIN_SHARE`
    of the frame drivable) where the result ``as_taken`` shows none (under
    :data:`NO_GROUND_SHARE`): the ground of a camera mounted the other way up than
    taken.  A result whose ground says the camera is the other way up than it was
    taken for (its roll) shows none.  (A frame that shows a ground both ways, an
    upright camera's floor as taken and its ceiling turned, tells nothing.)"""
    flipped = replace(camera, upside_down=not camera.upside_down)
    share, turned_share = _drivable_share(as_taken, camera), _drivable_share(turned, flipped)
    return share < NO_GROUND_SHARE and turned_share > TURNED_MIN_SHARE


LIVE_JUDGED_FRAMES = 15
"""A live camera is judged on its first 15 frames (half a second at 30 fps), each
labelled both ways up and given the label of the way that shows its ground."""


def shows_ground(as_taken, turned, camera: CameraModel) -> bool:
    """Whether either result (``as_taken`` with ``camera``, ``turned`` with it turned)
    shows a ground at all: :data:`NO_GROUND_SHARE` of the frame drivable or more,
    the camera's roll agreeing with the way up.  A frame that shows none either way
    (a camera on a cart whose trusted ground ends before its view of the ground
    begins) tells nothing of the way up."""
    flipped = replace(camera, upside_down=not camera.upside_down)
    return max(_drivable_share(as_taken, camera), _drivable_share(turned, flipped)) >= NO_GROUND_SHARE


@dataclass(frozen=True)
class OrientationVote:
    """Of ``frames`` frames labelled both ways up, those whose ground shows only
    turned by 180 deg (``turned``), only as the camera is taken (``as_taken``), and
    either way at all (``shown``; ``frames`` where not counted)."""

    frames: int
    turned: int
    as_taken: int
    shown: int | None = None

    @property
    def other_way_up(self) -> bool:
        """Whether the camera is mounted the other way up than taken: at least
        :data:`TURNED_MAJORITY` of the frames that show a ground either way (and two
        of them) show it only turned, and none only as taken."""
        shown = self.frames if self.shown is None else self.shown
        return self.turned >= max(2, TURNED_MAJORITY * shown) and self.as_taken == 0


def judge_orientation(frames: Iterable[tuple[np.ndarray, np.ndarray]], camera: CameraModel, geometry: FrameGeometry) -> OrientationVote:
    """Label each ``(rgb, depth_mm)`` frame in default mode as ``camera`` is taken and
    turned by 180 deg (``upside_down`` the other way), and count the frames whose
    ground shows only one way (:func:`shows_ground_only_turned`, both ways round)
    and those that show one at all (:func:`shows_ground`).  Frames that cannot be
    labelled are passed over."""
    from .sslg import generate_label, params_for_mode

    params, flipped = params_for_mode("default"), replace(camera, upside_down=not camera.upside_down)
    frames_seen = turned = as_taken = shown = 0
    for rgb, depth_mm in frames:
        try:
            taken, other = (generate_label(rgb, depth_mm, params, c, geometry) for c in (camera, flipped))
        except (FrameError, ValueError):
            continue
        frames_seen += 1
        turned += shows_ground_only_turned(taken, other, camera)
        as_taken += shows_ground_only_turned(other, taken, flipped)
        shown += shows_ground(taken, other, camera)
    return OrientationVote(frames_seen, turned, as_taken, shown)
