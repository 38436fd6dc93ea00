"""Which way up a camera is mounted, judged on the frames it recorded.

A camera hanging under a bracket is often mounted upside down (rolled 180 deg);
one on its side (rolled 90 or 270 deg) sees more of the ground before it and
above it.  Taken as upright, its ground lies at the top or at one side of the
frame, which no ground line of Eq. 5 draws (the disparity of the ground grows
with the row): a hanging camera's frames are mostly refused as no ground (17.1 %
mIoU on twelve D435 scenes, 93.8 when it is said to be upside down); a camera on
its side has its ground found by the 3-D fit, rolled by 90 deg, and its anomalies
lost (57.7, against 93.8).  Turned upright, the same frames show the ground line.

:func:`judge_orientation` labels each of a few frames as taken and turned by 180
deg and by a quarter either way (:func:`judge_frame`), and counts the frames that
show their ground at one turn far more than at any other (:class:`OrientationVote`).
``label`` takes the camera as mounted the way most of them show, unless its
orientation is given (``--upside-down``, ``--upright``, ``--mounted-roll``,
``mounted_roll`` in its camera file).

A wall or a hedge beside the camera is a plane like the ground, and turned by a
quarter (or, for a camera on its side, as taken) it is found as one; but the ground
before a camera fills far more of its view than a wall at its side seen edge-on
(0.4-0.6 of a synthetic frame, against 0.04-0.1), and a frame is counted for a turn
only where every other turn shows under :data:`DOMINANCE` of its ground.  A
ground found at a roll far from the turn's (a plane the 3-D fit tilted towards the
true ground, seen the wrong way up) shows none (:func:`ground_share`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from .geometry import CameraModel, FrameError, FrameGeometry

__all__ = ["OrientationVote", "FrameJudgement", "judge_frame", "judge_orientation", "ground_share", "roll_off_mounting", "turned_camera",
           "TURNED_MIN_SHARE", "DOMINANCE", "TURNED_MAJORITY", "LIVE_JUDGED_FRAMES", "NO_GROUND_SHARE", "TURNS", "turn_words", "orientation_flag"]

TURNED_MIN_SHARE = 0.05
"""A frame shows its ground at a turn where the ground found gives at least this
share of the frame drivable (and every other turn under :data:`DOMINANCE` of it)."""
DOMINANCE = 0.5
"""A frame is counted for the turn that shows its ground where every other turn
shows under half as much drivable: the ground before the camera, not a wall beside it."""
NO_GROUND_SHARE = 0.01
"""A result that labels under 1 % of the frame drivable shows no ground to judge by:
the sliver a plane found on no ground leaves (the foot of an object or a railing in
a hanging camera's sky half)."""
TURNED_MAJORITY = 0.6
"""A camera is taken as turned where at least this share of the frames looked at
that show a ground some way (and two of them) are counted for that turn, and none
for the camera as taken."""
LIVE_JUDGED_FRAMES = 15
"""A live camera is judged on its first 15 frames (half a second at 30 fps), each
labelled as taken and turned (:func:`judge_frame`, four times the cost) and given
the label of the way that shows its ground."""
TURNS = (0, 180, 90, 270)
"""The turns every judged frame is labelled at (degrees clockwise, relative to the camera as taken)."""


def turned_camera(camera: CameraModel, turn: int) -> CameraModel:
    """``camera`` taken as mounted rolled by ``turn`` degrees more (clockwise, seen
    from behind it; see :data:`~drivable.geometry.MOUNTED_ROLLS`).

    >>> turned_camera(CameraModel(mounted_roll=270), 180).mounted_roll
    90
    """
    return replace(camera, mounted_roll=(camera.mounted_roll + turn) % 360)


def turn_words(roll: int) -> str:
    """How a camera mounted at ``roll`` is said.

    >>> turn_words(180), turn_words(90)
    ('upside down', 'on its right side (rolled 90 deg)')
    """
    return {0: "upright", 90: "on its right side (rolled 90 deg)", 180: "upside down",
            270: "on its left side (rolled 270 deg)"}[roll % 360]


def orientation_flag(roll: int) -> str:
    """The flag of ``label`` (and every command that reads frames) that says a camera is mounted at ``roll``.

    >>> orientation_flag(0), orientation_flag(270)
    ('--upright', '--mounted-roll 270')
    """
    return {0: "--upright", 180: "--upside-down"}.get(roll % 360, f"--mounted-roll {roll % 360}")


def roll_off_mounting(pose: dict, camera: CameraModel) -> float:
    """How far (degrees, -180..180) the camera's roll above the ground found
    (``pose["roll_deg"]``) lies from the roll it is taken as mounted with.

    >>> from drivable.geometry import D415
    >>> roll_off_mounting({"roll_deg": -85.0}, D415), roll_off_mounting({"roll_deg": -85.0}, turned_camera(D415, 270))
    (-85.0, 5.0)
    """
    return (pose.get("roll_deg", 0.0) - camera.mounted_roll + 180.0) % 360.0 - 180.0


def ground_share(result, camera: CameraModel) -> float:
    """The share of the frame labelled drivable, where the ground was found and the
    camera's roll above it agrees with the way it was taken as mounted (within 45
    deg of its ``mounted_roll``); else 0.  ``result``: the label generator's
    (:class:`~drivable.sslg.SSLGResult`), or its ``summary()`` (as a live engine
    gives it)."""
    if isinstance(result, dict):
        ok, pose = result.get("status") == "ok", result.get("camera") or {}
        share = float(result.get("class_fractions", {}).get("drivable", 0.0)) if ok else 0.0
    else:
        ok, pose = result.ok, result.camera_pose
        share = float(np.count_nonzero(result.label == 1)) / result.label.size if ok else 0.0
    if not ok:
        return 0.0
    if abs(roll_off_mounting(pose, camera)) > 45.0:  # (the ground found says the camera is mounted another way than taken)
        return 0.0
    return share


@dataclass(frozen=True)
class FrameJudgement:
    """One frame labelled at some turns of the camera (degrees relative to the
    camera as taken): the share of the frame each shows drivable
    (:func:`ground_share`) and each result."""

    shares: dict[int, float]
    results: dict[int, object] = field(repr=False, compare=False)

    @property
    def only(self) -> int | None:
        """The turn at which the frame shows its ground: at least
        :data:`TURNED_MIN_SHARE` drivable, every other turn under :data:`DOMINANCE`
        of that; else None."""
        best = max(self.shares, key=self.shares.get)
        others = [s for t, s in self.shares.items() if t != best]
        top = self.shares[best]
        return best if top > TURNED_MIN_SHARE and all(s < DOMINANCE * top for s in others) else None

    @property
    def shown(self) -> bool:
        """Whether some turn shows a ground at all (:data:`NO_GROUND_SHARE` drivable
        or more).  A frame that shows none any way (a camera on a cart whose trusted
        ground ends before its view of the ground begins) tells nothing."""
        return max(self.shares.values()) >= NO_GROUND_SHARE

    @property
    def best(self) -> int:
        """The turn whose label the frame is given: :attr:`only`, else as taken (0)."""
        only = self.only
        return 0 if only is None else only


def judge_frame(label_at: Callable[[int], object], camera: CameraModel,
                summary: Callable[[object], object] | None = None) -> FrameJudgement:
    """A frame labelled by ``label_at(turn)`` (with ``camera`` turned by ``turn``
    degrees: :func:`turned_camera`) at each of the :data:`TURNS`.  ``label_at`` gives
    the label generator's result, or what ``summary`` makes one of (a live engine's
    output: its summary)."""
    results = {t: label_at(t) for t in TURNS}
    shares = {t: ground_share(r if summary is None else summary(r), turned_camera(camera, t)) for t, r in results.items()}
    return FrameJudgement(shares, results)


@dataclass(frozen=True)
class OrientationVote:
    """Of ``frames`` frames judged (:func:`judge_frame`), those counted for each turn
    (``only``: turn -> frames; :attr:`FrameJudgement.only`), and those that show a
    ground some way (``shown``)."""

    frames: int = 0
    only: dict[int, int] = field(default_factory=dict)
    shown: int = 0

    def counted(self, judgement: FrameJudgement) -> "OrientationVote":
        """This vote with one more frame."""
        only = dict(self.only)
        if judgement.only is not None:
            only[judgement.only] = only.get(judgement.only, 0) + 1
        return OrientationVote(self.frames + 1, only, self.shown + judgement.shown)

    @property
    def turned(self) -> int:
        """The frames counted for a turn other than as taken."""
        return sum(n for t, n in self.only.items() if t)

    @property
    def leading_turn(self) -> int:
        """The turn other than as taken that most frames are counted for (0: none)."""
        turns = [t for t in self.only if t]
        return max(turns, key=lambda t: self.only[t]) if turns else 0

    @property
    def as_taken(self) -> int:
        """The frames counted for the camera as taken."""
        return self.only.get(0, 0)

    @property
    def turn(self) -> int:
        """The turn (degrees relative to the camera as taken) at which the camera is
        mounted: one for which at least :data:`TURNED_MAJORITY` of the frames that
        show a ground some way (and two of them) are counted, and none for the camera
        as taken; else 0."""
        if self.as_taken:
            return 0
        need = max(2, TURNED_MAJORITY * self.shown)
        return next((t for t in TURNS if t and self.only.get(t, 0) >= need), 0)

    @property
    def other_way_up(self) -> bool:
        """Whether the camera is mounted another way than taken (:attr:`turn`)."""
        return self.turn != 0


def judge_orientation(frames: Iterable[tuple[np.ndarray, np.ndarray]], camera: CameraModel, geometry: FrameGeometry) -> OrientationVote:
    """Label each ``(rgb, depth_mm)`` frame in default mode with ``camera`` as taken
    and turned (:func:`judge_frame`), and count the frames that show their ground
    at one turn, and those that show one at all.  Frames that cannot be labelled are
    passed over."""
    from .sslg import generate_label, params_for_mode

    params = params_for_mode("default")
    vote = OrientationVote()
    for rgb, depth_mm in frames:
        try:
            judgement = judge_frame(lambda t: generate_label(rgb, depth_mm, params, turned_camera(camera, t), geometry), camera)
        except (FrameError, ValueError):
            continue
        vote = vote.counted(judgement)
    return vote
