"""Sampling a synthetic scene: what is where, in metres, before any rendering.

Ranges come from the five real GMRPD frames where they can be measured there
(see ``SceneRanges``); object sizes follow the paper's categories: small road
anomalies 5-15 cm, large ones above 15 cm, and low bumps under 5 cm that are
drivable.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Literal

import numpy as np

from ..geometry import D415, GMRPD_GEOMETRY, RANGE_ERROR_FACTOR, CameraModel, CameraPose, FrameGeometry
from ..labels import ANOMALY_HEIGHT_MM
from .objects import ANOMALY_COLOURS, LARGE_KINDS, SMALL_KINDS, SceneObject, make_object
from .textures import GROUND_KINDS

__all__ = ["Side", "Far", "Light", "Marking", "Scene", "SceneRanges", "MOUNTS", "ranges_for", "sample_scene"]


@dataclass(frozen=True)
class Side:
    """What bounds the walkway on one side, ``distance`` metres from the camera's axis."""

    kind: str  # open | wall | grass | kerb | railing | hedge | bushes
    distance: float
    height: float = 0.0
    colour: tuple[float, float, float] = (0.6, 0.6, 0.6)
    drop: float = 0.0
    skirting: float = 0.0
    """A wall's skirting board: its height (m), 0 = none."""
    skirting_colour: tuple[float, float, float] = (0.9, 0.9, 0.88)
    doors: float = 0.0
    """A wall's door frames: their spacing along the wall (m), 0 = none."""


@dataclass(frozen=True)
class Far:
    """What closes the view ahead: an optional railing, then a backdrop."""

    kind: str  # open | building | vegetation | wall
    distance: float
    height: float
    colour: tuple[float, float, float]
    railing: float | None = None
    railing_colour: tuple[float, float, float] = (0.7, 0.1, 0.1)


@dataclass(frozen=True)
class Light:
    azimuth_deg: float
    elevation_deg: float
    sun: float
    ambient: float
    sky_top: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    exposure: float
    white_balance: tuple[float, float, float]


@dataclass(frozen=True)
class Marking:
    """Paint on the walkway (flat: drivable).  ``line``: a band ``width`` metres wide
    along the walkway at ``x`` metres right of the camera's axis, dashed where
    ``dash`` > 0 (``dash`` metres painted, ``gap`` not, from ``z``), a lane line or a tactile
    paving strip; ``crossing``: ``count`` bands ``width`` deep across the walkway,
    one every ``gap`` metres from ``z`` metres ahead."""

    kind: str  # line | crossing
    width: float
    colour: tuple[float, float, float]
    x: float = 0.0
    z: float = 0.0
    dash: float = 0.0
    gap: float = 0.0
    count: int = 0


@dataclass(frozen=True)
class Scene:
    seed: int
    pose: CameraPose
    ground_kind: str
    ground_colour: tuple[float, float, float]
    ground_params: dict
    slope_break_m: float
    slope_deg: float
    undulation_m: float
    left: Side
    right: Side
    far: Far
    objects: tuple[SceneObject, ...]
    light: Light
    label_range_m: float
    sensor_seed: int = 0
    glossy_floor: bool = False
    """The floor mirrors the walls: its depth shows their reflection, below the floor."""
    markings: tuple[Marking, ...] = ()
    """Paint on the walkway (``SceneRanges.ground_markings``)."""
    travel_m: float = 0.0
    """How far the camera has driven along the walkway since the scene was laid out
    (a sequence's frames: :func:`~drivable.synth.sequence.scene_at`); what repeats
    along the ground and the sides (textures, door frames, posts) stays in place."""

    def as_record(self) -> dict:
        """The per-frame JSON of the scene."""
        rec = {
            "seed": self.seed,
            "camera": {"height_m": self.pose.height_m, "pitch_deg": self.pose.pitch_deg, "roll_deg": self.pose.roll_deg},
            "ground": {"kind": self.ground_kind, "colour": self.ground_colour, "slope_break_m": self.slope_break_m, "slope_deg": self.slope_deg},
            "left": asdict(self.left),
            "right": asdict(self.right),
            "far": asdict(self.far),
            "light": asdict(self.light),
            "label_range_m": self.label_range_m,
            "markings": [asdict(m) for m in self.markings],
            "travel_m": round(self.travel_m, 4),
            "objects": [
                {
                    "id": k,
                    "kind": o.kind,
                    "class": o.category,
                    "anomaly": o.is_anomaly,
                    "x_m": round(o.x, 3),
                    "z_m": round(o.z, 3),
                    "yaw_deg": round(float(np.degrees(o.yaw)), 1),
                    "height_cm": round(100 * o.height_m, 1),
                    "footprint_m": [round(v, 3) for v in o.size_m],
                    "colour": [round(c, 3) for c in o.colour],
                }
                for k, o in enumerate(self.objects, start=1)
            ],
        }
        return rec


@dataclass(frozen=True)
class SceneRanges:
    """Sampling ranges.  Camera: the five real frames give heights of 0.344-0.367 m,
    pitch 3.6-9.7 deg and roll -1.3..0.9 deg (ground planes fitted by the label
    generator); the ranges below span them with some margin."""

    height_m: tuple[float, float] = (0.30, 0.45)
    pitch_deg: tuple[float, float] = (3.0, 11.0)
    roll_deg: tuple[float, float] = (-1.5, 1.5)
    slope_deg: tuple[float, float] = (-3.0, 3.0)
    undulation_m: tuple[float, float] = (0.0, 0.012)
    """The ground's gentle unevenness (its amplitude): a centimetre or so, as paving."""
    label_range_m: float = 6.25
    """GMRPD's hand labels end the drivable area 6.0-6.5 m away in all five frames."""
    n_anomalies: tuple[int, int] = (1, 3)
    object_distance_m: tuple[float, float] = (1.4, 4.0)
    """GMRPD's example anomalies stand 1.5-2.6 m from the camera, wholly in view."""
    max_object_pixels: float = 8000.0
    """... and cover 700-11000 pixels of the 640x480 processing image; larger
    (nearer or bigger) objects are drawn again."""
    near_rule: Literal["gmrpd", "view"] = "gmrpd"
    """How near objects may stand: the rule measured on GMRPD's wheelchair frames,
    or from the camera's view (any mount)."""
    boundary_features: bool = False
    """Scenes with the boundaries GMRPD-like frames have and an anomaly detector
    must not take for anomalies: hedges and bushes along the sides, skirting
    boards and door frames on walls, glossy indoor floors that mirror the walls.
    Drawn from a random stream of their own, so the other scenes stay as they are."""
    ground_markings: bool = False
    """Scenes with paint on the walkway, which is drivable and no anomaly: lane lines
    (white or yellow, whole or dashed), tactile paving strips, crossing bands.
    Drawn from a random stream of their own, so the other scenes stay as they are."""
    max_bearing_rad: float = 0.29
    """Objects stand within this bearing of the optical axis (and always inside
    the camera's processing view, less ``VIEW_MARGIN_RAD``)."""
    p_bump: float = 0.3
    p_similar_colour: float = 0.25


MOUNTS: dict[str, SceneRanges] = {
    "gmrpd": SceneRanges(),
    "wheelchair": SceneRanges(height_m=(0.30, 0.50), pitch_deg=(0.0, 15.0), near_rule="view"),
    "robot": SceneRanges(height_m=(0.20, 0.30), pitch_deg=(0.0, 15.0), near_rule="view"),
    "cart": SceneRanges(height_m=(0.80, 1.50), pitch_deg=(15.0, 40.0), near_rule="view", object_distance_m=(0.8, 4.0)),
}
"""Where a camera is carried: ``gmrpd`` spans the five real frames' poses (the
default); a wheelchair, a small ground robot, a cart or trolley (high, looking
down)."""


def ranges_for(
    camera: CameraModel,
    mount: str = "gmrpd",
    *,
    height_m: tuple[float, float] | None = None,
    pitch_deg: tuple[float, float] | None = None,
    roll_deg: tuple[float, float] | None = None,
) -> SceneRanges:
    """The sampling ranges of a mount, for ``camera``: the exact labels' drivable
    area ends where the camera's depth error reaches the anomaly height (GMRPD's
    hand labels end at 6.0-6.5 m, where the D415's does), and objects stand
    inside it.

    Examples
    --------
    >>> from drivable.cameras import CAMERAS
    >>> ranges_for(CAMERAS["d415"]) == SceneRanges()
    True
    >>> round(ranges_for(CAMERAS["d435"], "robot").label_range_m, 2)
    3.34
    """
    try:
        ranges = MOUNTS[mount]
    except KeyError:
        raise ValueError(f"unknown mount {mount!r}; choose one of {', '.join(MOUNTS)}") from None
    changes = {k: v for k, v in (("height_m", height_m), ("pitch_deg", pitch_deg), ("roll_deg", roll_deg)) if v is not None}
    if camera.name != D415.name:
        reach = min(camera.noise.max_range_mm(RANGE_ERROR_FACTOR * ANOMALY_HEIGHT_MM, camera), camera.max_depth_mm) / 1000.0
        label_range = reach  # (GMRPD's 6.25 m is where its D415's error grows too large: each camera has its own)
        lo, hi = ranges.object_distance_m
        changes["label_range_m"] = label_range
        changes["object_distance_m"] = (min(lo, 0.5 * label_range), max(min(hi, label_range - 0.7), min(lo, 0.5 * label_range) + 0.3))
    return replace(ranges, **changes) if changes else ranges


VIEW_MARGIN_RAD = 0.02
"""An object's bearing stays this far inside the edge of the processing view."""


GROUND_COLOURS = {
    "tiles": [(0.72, 0.70, 0.66), (0.62, 0.55, 0.48), (0.78, 0.76, 0.72)],
    "bricks": [(0.45, 0.40, 0.38), (0.55, 0.36, 0.30), (0.50, 0.48, 0.45)],
    "concrete": [(0.55, 0.54, 0.52), (0.48, 0.47, 0.46), (0.62, 0.60, 0.57)],
    "asphalt": [(0.25, 0.25, 0.26), (0.32, 0.31, 0.30)],
    "indoor": [(0.80, 0.78, 0.74), (0.70, 0.66, 0.60)],
}

def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi))


def _pick(rng: np.random.Generator, options: list) -> object:
    return options[int(rng.integers(len(options)))]


def _jitter(rng: np.random.Generator, c: tuple[float, float, float], amount: float = 0.06) -> tuple[float, float, float]:
    return tuple(float(np.clip(v * (1 + rng.normal(0, amount)), 0.02, 1.0)) for v in c)


def _sample_side(rng: np.random.Generator) -> Side:
    kind = _pick(rng, ["open", "wall", "wall", "grass", "kerb", "railing"])
    if kind == "open":
        return Side("open", 99.0)
    d = _u(rng, (1.3, 3.2))
    if kind == "wall":
        return Side("wall", d, _u(rng, (1.0, 4.0)), _jitter(rng, _pick(rng, [(0.75, 0.75, 0.72), (0.55, 0.55, 0.55), (0.7, 0.62, 0.5)])))
    if kind == "grass":
        return Side("grass", d, 0.0, _jitter(rng, (0.25, 0.42, 0.15), 0.15))
    if kind == "kerb":
        return Side("kerb", d, 0.0, (0.22, 0.22, 0.23), drop=_u(rng, (0.08, 0.18)))
    return Side("railing", d, _u(rng, (0.8, 1.1)), _pick(rng, [(0.75, 0.1, 0.1), (0.6, 0.6, 0.6), (0.15, 0.3, 0.15)]))


def _boundary_features(seed: int, left: Side, right: Side, ground_kind: str) -> tuple[Side, Side, bool]:
    """Hedges, bushes, skirting boards, door frames and a glossy floor (see
    ``SceneRanges.boundary_features``), from the scene seed's second stream."""
    rng = np.random.default_rng([seed, 7])
    sides = []
    for side in (left, right):
        r = rng.random()
        if side.kind in ("open", "grass") and r < 0.6:
            kind = "hedge" if rng.random() < 0.5 else "bushes"
            side = Side(kind, _u(rng, (1.2, 2.8)), _u(rng, (0.5, 1.4)), _jitter(rng, (0.18, 0.34, 0.12), 0.2))
        elif side.kind == "wall":
            side = replace(side, skirting=_u(rng, (0.07, 0.15)) if r < 0.6 else 0.0,
                           skirting_colour=_pick(rng, [(0.9, 0.9, 0.88), (0.35, 0.25, 0.18), (0.2, 0.2, 0.2)]),
                           doors=_u(rng, (2.5, 5.0)) if rng.random() < 0.5 else 0.0)
        sides.append(side)
    glossy = ground_kind in ("indoor", "tiles") and rng.random() < 0.7
    return sides[0], sides[1], glossy


MARKING_COLOURS = {"white": (0.88, 0.88, 0.85), "yellow": (0.85, 0.68, 0.12)}


def _ground_markings(seed: int, left: Side, right: Side) -> tuple[Marking, ...]:
    """One or two markings on the walkway between its sides (see
    ``SceneRanges.ground_markings``), from the scene seed's third stream."""
    rng = np.random.default_rng([seed, 11])
    lo, hi = -min(left.distance, 3.0) + 0.3, min(right.distance, 3.0) - 0.3
    out = []
    for _ in range(1 + int(rng.random() < 0.4)):
        kind = _pick(rng, ["line", "line", "tactile", "crossing"])
        if kind == "crossing":
            out.append(Marking("crossing", _u(rng, (0.3, 0.5)), MARKING_COLOURS["white"], z=_u(rng, (1.2, 3.5)),
                               gap=_u(rng, (0.8, 1.2)), count=int(rng.integers(2, 5))))
        elif kind == "tactile":
            out.append(Marking("line", _u(rng, (0.3, 0.4)), MARKING_COLOURS["yellow"], x=_u(rng, (lo, hi))))
        else:
            dashed = rng.random() < 0.5
            out.append(Marking("line", _u(rng, (0.08, 0.15)), MARKING_COLOURS[_pick(rng, ["white", "yellow"])], x=_u(rng, (lo, hi)),
                               dash=_u(rng, (1.0, 3.0)) if dashed else 0.0, gap=_u(rng, (1.0, 3.0)) if dashed else 0.0))
    return tuple(out)


def _sample_ground(rng: np.random.Generator) -> tuple[str, tuple[float, float, float], dict]:
    """The walkway's surface kind, colour and texture parameters."""
    kind = _pick(rng, list(GROUND_KINDS))
    colour = _jitter(rng, _pick(rng, GROUND_COLOURS[kind]), 0.08)
    params = {
        "salt": int(rng.integers(1000)),
        "tile": _u(rng, (0.25, 0.6)) if kind == "tiles" else _u(rng, (0.5, 0.9)),
        "brick": _u(rng, (0.18, 0.26)),
        "slab": _u(rng, (1.0, 2.5)),
        "joint": _u(rng, (0.008, 0.02)),
        "jitter": _u(rng, (0.10, 0.40)),
        "joint_colour": tuple(c * _u(rng, (0.55, 0.85)) for c in colour),
        "alt_share": 0.3 if (kind == "tiles" and rng.random() < 0.4) else 0.0,
        "alt_colour": _jitter(rng, (0.62, 0.50, 0.40), 0.1),
    }
    return kind, colour, params


def _sample_far(rng: np.random.Generator) -> Far:
    """What closes the view ahead."""
    far_kind = _pick(rng, ["open", "building", "building", "vegetation", "vegetation", "wall"])
    far_dist = {"building": (9.0, 30.0), "vegetation": (6.5, 15.0), "wall": (8.0, 14.0), "open": (99.0, 99.0)}[far_kind]
    far_dist = _u(rng, far_dist)
    far_colour = {  # every entry draws its colour (kept so that seeds give the same scenes)
        "open": (0.5, 0.5, 0.5),
        "building": _jitter(rng, _pick(rng, [(0.75, 0.74, 0.70), (0.55, 0.50, 0.45), (0.85, 0.85, 0.88)])),
        "vegetation": _jitter(rng, (0.20, 0.35, 0.12), 0.2),
        "wall": _jitter(rng, (0.65, 0.64, 0.60)),
    }[far_kind]
    return Far(
        far_kind,
        far_dist,
        _u(rng, (3.0, 15.0)) if far_kind == "building" else _u(rng, (1.2, 4.0)),
        far_colour,
        railing=_u(rng, (4.5, min(far_dist - 0.5, 8.0))) if rng.random() < 0.35 else None,
        railing_colour=_pick(rng, [(0.75, 0.1, 0.1), (0.6, 0.6, 0.6), (0.2, 0.2, 0.2)]),
    )


def _sample_light(rng: np.random.Generator) -> Light:
    return Light(
        azimuth_deg=_u(rng, (-180, 180)),
        elevation_deg=_u(rng, (20, 70)),
        sun=_u(rng, (0.15, 0.6)) if rng.random() < 0.8 else 0.0,
        ambient=_u(rng, (0.18, 0.35)),
        sky_top=_jitter(rng, _pick(rng, [(0.45, 0.62, 0.90), (0.80, 0.82, 0.86), (0.60, 0.70, 0.85)]), 0.05),
        sky_horizon=_jitter(rng, (0.88, 0.90, 0.92), 0.03),
        exposure=_u(rng, (0.8, 1.2)),
        white_balance=tuple(float(v) for v in rng.normal(1.0, 0.02, 3)),
    )


@dataclass(frozen=True)
class _View:
    """What the camera sees of the walkway, for placing objects: the focal length
    in processing pixels and the largest bearing (tangent) an object may have."""

    focal_px: float
    max_tan: float
    bottom_tan: float
    """Tangent of the angle between the optical axis and the bottom edge of the processing view."""

    @classmethod
    def of(cls, camera: CameraModel, geometry: FrameGeometry, ranges: SceneRanges) -> "_View":
        cx, _ = camera.principal_point
        half_px = min(cx + 0.5 - geometry.col_start, geometry.col_stop - 0.5 - cx)
        bearing = min(ranges.max_bearing_rad, float(np.arctan2(half_px, camera.focal_px)) - VIEW_MARGIN_RAD)
        _, cy = camera.principal_point
        bottom = (geometry.row_stop - 0.5 - cy) / camera.fy_px
        return cls(camera.focal_px / geometry.scale[1], float(np.tan(bearing)), float(bottom))


def _position(rng: np.random.Generator, placed: list[SceneObject], x_lim: tuple[float, float], z_lim: tuple[float, float], view: _View):
    """A spot on the walkway apart from the objects already placed, or None."""
    (x_lo, x_hi), (z_lo, z_hi) = x_lim, z_lim
    for _attempt in range(30):
        z = float(rng.uniform(z_lo, max(z_lo + 0.5, z_hi)))
        reach = min(x_hi, z * view.max_tan - 0.3)
        x = float(rng.uniform(max(x_lo, -reach), max(reach, max(x_lo, -reach) + 1e-3)))
        # apart on the ground, and not hiding one another (lateral bearing apart)
        if all(np.hypot(x - o.x, z - o.z) > 0.45 + 0.5 * max(o.size_m) and abs(x / z - o.x / o.z) > 0.12 for o in placed):
            return x, z
    return None


def _distances(ranges: SceneRanges, pose: CameraPose, far: Far, view: _View, label_range: float) -> tuple[float, float]:
    """Where objects may stand: GMRPD's wheelchair framing (``near_rule="gmrpd"``,
    measured on its frames), or from the camera's view (the bottom edge of the
    processing view meets the ground) out to the scene's label range."""
    if ranges.near_rule == "gmrpd":
        z_lo = max(ranges.object_distance_m[0], 1.2 + 2.0 * (pose.height_m - 0.35) + 0.15 * pose.pitch_deg / 10)
        z_hi = min(ranges.object_distance_m[1], ranges.label_range_m - 0.7, far.distance - 1.0, (far.railing or 99) - 0.8)
        return z_lo, z_hi
    below = np.radians(pose.pitch_deg) + np.arctan(view.bottom_tan)
    z_bottom = pose.height_m / np.tan(below) if below > 0.01 else 99.0
    z_lo = max(ranges.object_distance_m[0], z_bottom + 0.4)
    pitch = np.radians(pose.pitch_deg)  # the label range is camera depth: z cos(pitch) + h sin(pitch) on the ground
    z_reach = (label_range - pose.height_m * np.sin(pitch)) / np.cos(pitch)
    z_hi = min(ranges.object_distance_m[1], z_reach - 0.3, far.distance - 1.0, (far.railing or 99) - 0.8)
    return z_lo, z_hi


def _place_objects(rng, ranges: SceneRanges, pose: CameraPose, colour, left: Side, right: Side, far: Far, view: _View,
                   label_range: float) -> list[SceneObject]:
    """Objects on the walkway, not overlapping, inside the sides and the label range."""
    x_lim = (-min(left.distance, 2.0) + 0.35, min(right.distance, 2.0) - 0.35)
    z_lo, z_hi = _distances(ranges, pose, far, view, label_range)
    placed: list[SceneObject] = []
    n_anom = int(rng.integers(ranges.n_anomalies[0], ranges.n_anomalies[1] + 1))
    kinds = [_pick(rng, list(LARGE_KINDS)) if rng.random() < 0.55 else _pick(rng, list(SMALL_KINDS)) for _ in range(n_anom)]
    if rng.random() < ranges.p_bump:
        kinds.append("bump")
    for k in kinds:
        spot = _position(rng, placed, x_lim, (z_lo, z_hi), view)
        if spot is None:
            continue
        x, z = spot
        c = colour if rng.random() < ranges.p_similar_colour else _pick(rng, ANOMALY_COLOURS[k.replace("_small", "")])
        if k == "bump" and rng.random() < 0.6:
            c = colour
        for _attempt in range(10):
            obj = make_object(k, rng, x, z, _jitter(rng, c, 0.08))
            rows = view.focal_px * (obj.height_m / z + pose.height_m * min(obj.size_m) / z**2)  # front and top faces
            if rows * (view.focal_px * max(obj.size_m) / z) <= ranges.max_object_pixels or k == "bump":
                placed.append(obj)
                break
    return placed


def _label_range(ranges: SceneRanges, camera: CameraModel, pose: CameraPose) -> float:
    """The drivable area's reach: the mount's, and never farther than a camera this
    high measures heights to a third of the anomaly height."""
    reach = camera.noise.height_range_mm(ANOMALY_HEIGHT_MM / 3.0, 1000.0 * pose.height_m, camera) / 1000.0
    return min(ranges.label_range_m, reach)


def sample_scene(
    seed: int, ranges: SceneRanges = SceneRanges(), camera: CameraModel = D415, geometry: FrameGeometry = GMRPD_GEOMETRY
) -> Scene:
    """A random scene, fully determined by ``seed``, as ``camera`` (in ``geometry``) would see it.

    Examples
    --------
    >>> a, b = sample_scene(7), sample_scene(7)
    >>> a == b, 0.30 <= a.pose.height_m <= 0.45
    (True, True)
    """
    rng = np.random.default_rng(seed)
    pose = CameraPose(_u(rng, ranges.height_m), _u(rng, ranges.pitch_deg), _u(rng, ranges.roll_deg))
    if camera.mounted_roll:  # (hanging under a shelf or an arm, or on its side: the same scene, the camera rolled)
        pose = replace(pose, roll_deg=pose.roll_deg + camera.mounted_roll)
        camera, geometry = camera.upright(), geometry.turned(camera.mounted_roll)  # (objects placed in its view as seen upright)
    kind, colour, params = _sample_ground(rng)
    left, right = _sample_side(rng), _sample_side(rng)
    glossy = False
    if ranges.boundary_features:
        left, right, glossy = _boundary_features(seed, left, right, kind)
    far = _sample_far(rng)
    label_range = _label_range(ranges, camera, pose)
    placed = _place_objects(rng, ranges, pose, colour, left, right, far, _View.of(camera, geometry, ranges), label_range)
    light = _sample_light(rng)
    return Scene(
        seed=seed,
        pose=pose,
        ground_kind=kind,
        ground_colour=colour,
        ground_params=params,
        slope_break_m=_u(rng, (3.0, 7.0)),
        slope_deg=_u(rng, ranges.slope_deg) if rng.random() < 0.4 else 0.0,
        undulation_m=_u(rng, ranges.undulation_m),
        left=left,
        right=right,
        far=far,
        objects=tuple(placed),
        light=light,
        label_range_m=label_range,
        sensor_seed=int(rng.integers(2**31)),
        glossy_floor=glossy,
        markings=_ground_markings(seed, left, right) if ranges.ground_markings else (),
    )
