"""Sampling a synthetic scene: what is where, in metres, before any rendering.

Ranges come from the five real GMRPD frames where they can be measured there
(see ``SceneRanges``); object sizes follow the paper's categories: small road
anomalies 5-15 cm, large ones above 15 cm, and low bumps under 5 cm that are
drivable.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..render import CameraPose
from .textures import GROUND_KINDS

__all__ = ["Part", "SceneObject", "Side", "Far", "Light", "Scene", "SceneRanges", "sample_scene", "ANOMALY_HEIGHT_M"]

ANOMALY_HEIGHT_M = 0.05


@dataclass(frozen=True)
class Part:
    """One primitive of an object, in the object's frame (y up from the ground).

    ``shape`` is ``box`` (dims = half-x, height, half-z), ``frustum`` (dims =
    base radius, height, top radius) or ``ellipsoid`` (dims = semi-axes x, y, z;
    ``lift`` is then the centre's height).  Other shapes sit ``lift`` above the
    ground, offset by ``dx, dz``.
    """

    shape: str
    dims: tuple[float, float, float]
    dx: float = 0.0
    dz: float = 0.0
    lift: float = 0.0
    colour: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class SceneObject:
    kind: str
    category: str
    """``large`` (> 15 cm), ``small`` (5-15 cm) or ``low`` (< 5 cm, drivable)."""
    x: float
    z: float
    yaw: float
    height_m: float
    size_m: tuple[float, float]
    """Footprint (width, length)."""
    colour: tuple[float, float, float]
    parts: tuple[Part, ...]
    dark: bool = False
    glossy: bool = False

    @property
    def is_anomaly(self) -> bool:
        return self.height_m >= ANOMALY_HEIGHT_M


@dataclass(frozen=True)
class Side:
    """What bounds the walkway on one side, ``distance`` metres from the camera's axis."""

    kind: str  # open | wall | grass | kerb | railing
    distance: float
    height: float = 0.0
    colour: tuple[float, float, float] = (0.6, 0.6, 0.6)
    drop: float = 0.0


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
    extras: dict = field(default_factory=dict)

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
    label_range_m: float = 6.25
    """GMRPD's hand labels end the drivable area 6.0-6.5 m away in all five frames."""
    n_anomalies: tuple[int, int] = (1, 3)
    object_distance_m: tuple[float, float] = (1.4, 4.0)
    """GMRPD's example anomalies stand 1.5-2.6 m from the camera, wholly in view."""
    max_object_pixels: float = 8000.0
    """... and cover 700-11000 pixels of the 640x480 processing image; larger
    (nearer or bigger) objects are drawn again."""
    p_bump: float = 0.3
    p_similar_colour: float = 0.25


GROUND_COLOURS = {
    "tiles": [(0.72, 0.70, 0.66), (0.62, 0.55, 0.48), (0.78, 0.76, 0.72)],
    "bricks": [(0.45, 0.40, 0.38), (0.55, 0.36, 0.30), (0.50, 0.48, 0.45)],
    "concrete": [(0.55, 0.54, 0.52), (0.48, 0.47, 0.46), (0.62, 0.60, 0.57)],
    "asphalt": [(0.25, 0.25, 0.26), (0.32, 0.31, 0.30)],
    "indoor": [(0.80, 0.78, 0.74), (0.70, 0.66, 0.60)],
}

ANOMALY_COLOURS = {
    "cone": [(0.95, 0.35, 0.05), (0.95, 0.75, 0.05), (0.10, 0.45, 0.85), (0.85, 0.10, 0.10)],
    "box": [(0.60, 0.45, 0.28), (0.70, 0.55, 0.35), (0.85, 0.85, 0.80)],
    "bag": [(0.08, 0.08, 0.08), (0.35, 0.25, 0.18), (0.85, 0.85, 0.85), (0.15, 0.20, 0.45)],
    "bottle": [(0.55, 0.65, 0.20), (0.30, 0.20, 0.10), (0.80, 0.85, 0.90)],
    "pole": [(0.35, 0.35, 0.35), (0.85, 0.70, 0.10), (0.20, 0.30, 0.20)],
    "bin": [(0.10, 0.35, 0.70), (0.15, 0.45, 0.20), (0.30, 0.30, 0.30)],
    "bricks": [(0.60, 0.30, 0.22), (0.60, 0.60, 0.60)],
    "stone": [(0.45, 0.40, 0.35), (0.35, 0.33, 0.30), (0.55, 0.50, 0.42)],
    "sign": [(0.10, 0.50, 0.90), (0.90, 0.80, 0.10), (0.90, 0.20, 0.10)],
    "step": [(0.55, 0.55, 0.52), (0.70, 0.68, 0.62)],
    "bump": [(0.30, 0.30, 0.30), (0.85, 0.75, 0.10)],
}

LARGE_KINDS = ("cone", "cone", "cone", "box", "box", "box", "bag", "bag", "bottle", "bottle", "step", "pole", "bin")
"""Weighted: poles and bins (taller than the camera, so they rise into the
background) are as rare as in GMRPD, whose large anomalies are mostly cones,
boxes, bags and bottles."""
SMALL_KINDS = ("bricks", "stone", "sign", "bottle_small", "box_small")


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi))


def _pick(rng: np.random.Generator, options: list) -> object:
    return options[int(rng.integers(len(options)))]


def _jitter(rng: np.random.Generator, c: tuple[float, float, float], amount: float = 0.06) -> tuple[float, float, float]:
    return tuple(float(np.clip(v * (1 + rng.normal(0, amount)), 0.02, 1.0)) for v in c)


def make_object(kind: str, rng: np.random.Generator, x: float, z: float, colour: tuple[float, float, float]) -> SceneObject:
    """An object of ``kind`` at (x, z) with sizes drawn from its range."""
    yaw = float(rng.uniform(0, np.pi))
    dark = glossy = False
    if kind == "cone":
        h = _u(rng, (0.18, 0.45))
        r = h * _u(rng, (0.25, 0.33))
        base = r * 1.35
        parts = (
            Part("box", (base, 0.025, base)),
            Part("frustum", (r, h - 0.025, r * 0.12), lift=0.025),
            Part("frustum", (r * 0.62, h * 0.18, r * 0.45), lift=0.025 + h * 0.45, colour=(0.92, 0.92, 0.92)),
        )
        size = (2 * base, 2 * base)
    elif kind in ("box", "box_small"):
        h = _u(rng, (0.16, 0.40)) if kind == "box" else _u(rng, (0.06, 0.14))
        w, l = _u(rng, (0.12, 0.4)), _u(rng, (0.12, 0.4))
        parts = (Part("box", (w / 2, h, l / 2)),)
        size = (w, l)
    elif kind == "bag":
        h = _u(rng, (0.16, 0.35))
        a, b = _u(rng, (0.12, 0.28)), _u(rng, (0.12, 0.25))
        parts = (Part("ellipsoid", (a, h / 1.8, b), lift=h - h / 1.8),)
        size = (2 * a, 2 * b)
        dark = colour[0] + colour[1] + colour[2] < 0.5
    elif kind in ("bottle", "bottle_small"):
        h = _u(rng, (0.16, 0.30)) if kind == "bottle" else _u(rng, (0.08, 0.14))
        r = _u(rng, (0.03, 0.045))
        parts = (Part("frustum", (r, h * 0.72, r)), Part("frustum", (r, h * 0.28, r * 0.35), lift=h * 0.72))
        size = (2 * r, 2 * r)
        glossy = True
    elif kind == "pole":
        h = _u(rng, (0.8, 1.6))
        r = _u(rng, (0.03, 0.06))
        parts = (Part("frustum", (r, h, r)),)
        size = (2 * r, 2 * r)
    elif kind == "bin":
        h = _u(rng, (0.5, 0.9))
        r = _u(rng, (0.18, 0.28))
        parts = (Part("frustum", (r * 0.9, h, r)),)
        size = (2 * r, 2 * r)
    elif kind == "step":
        h = _u(rng, (0.15, 0.22))
        w, l = _u(rng, (0.5, 1.2)), _u(rng, (0.3, 0.6))
        parts = (Part("box", (w / 2, h, l / 2)),)
        size = (w, l)
        yaw = float(rng.uniform(-0.2, 0.2))
    elif kind == "bricks":
        bw, bh, bl = 0.215, 0.065, 0.1025
        n = int(rng.integers(1, 3))
        parts = tuple(
            Part("box", (bw / 2, bh, bl / 2), dx=float(rng.normal(0, 0.01)), dz=float(rng.normal(0, 0.01)), lift=k * bh)
            for k in range(n)
        )
        if n == 1 and rng.random() < 0.5:  # two side by side
            parts = parts + (Part("box", (bw / 2, bh, bl / 2), dz=bl + 0.005),)
        h = n * bh
        size = (bw, 2 * bl)
    elif kind == "stone":
        h = _u(rng, (0.05, 0.12))
        a, b = _u(rng, (0.05, 0.12)), _u(rng, (0.04, 0.10))
        parts = (Part("ellipsoid", (a, h * 0.8, b), lift=h - h * 0.8),)
        size = (2 * a, 2 * b)
    elif kind == "sign":  # a fallen sign board lying flat
        h = _u(rng, (0.05, 0.09))
        w, l = _u(rng, (0.2, 0.4)), _u(rng, (0.15, 0.3))
        parts = (Part("box", (w / 2, h, l / 2)),)
        size = (w, l)
    elif kind == "bump":
        h = _u(rng, (0.01, 0.045))
        w, l = _u(rng, (0.3, 1.5)), _u(rng, (0.2, 0.6))
        if rng.random() < 0.5:
            parts = (Part("box", (w / 2, h, l / 2)),)
        else:
            parts = (Part("ellipsoid", (w / 2, h * 2.0, l / 2), lift=-h),)
        size = (w, l)
    else:
        raise ValueError(f"unknown object kind {kind!r}")
    category = "low" if h < ANOMALY_HEIGHT_M else ("small" if h <= 0.15 else "large")
    return SceneObject(kind.replace("_small", ""), category, x, z, yaw, h, size, colour, parts, dark, glossy)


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


def sample_scene(seed: int, ranges: SceneRanges = SceneRanges()) -> Scene:
    """A random scene, fully determined by ``seed``."""
    rng = np.random.default_rng(seed)
    pose = CameraPose(_u(rng, ranges.height_m), _u(rng, ranges.pitch_deg), _u(rng, ranges.roll_deg))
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
    left, right = _sample_side(rng), _sample_side(rng)
    far_kind = _pick(rng, ["open", "building", "building", "vegetation", "vegetation", "wall"])
    far_dist = {"building": (9.0, 30.0), "vegetation": (6.5, 15.0), "wall": (8.0, 14.0), "open": (99.0, 99.0)}[far_kind]
    far_dist = _u(rng, far_dist)
    far_colour = {
        "open": (0.5, 0.5, 0.5),
        "building": _jitter(rng, _pick(rng, [(0.75, 0.74, 0.70), (0.55, 0.50, 0.45), (0.85, 0.85, 0.88)])),
        "vegetation": _jitter(rng, (0.20, 0.35, 0.12), 0.2),
        "wall": _jitter(rng, (0.65, 0.64, 0.60)),
    }[far_kind]
    far = Far(
        far_kind,
        far_dist,
        _u(rng, (3.0, 15.0)) if far_kind == "building" else _u(rng, (1.2, 4.0)),
        far_colour,
        railing=_u(rng, (4.5, min(far_dist - 0.5, 8.0))) if rng.random() < 0.35 else None,
        railing_colour=_pick(rng, [(0.75, 0.1, 0.1), (0.6, 0.6, 0.6), (0.2, 0.2, 0.2)]),
    )

    # objects on the walkway, not overlapping, inside the sides and the label range
    x_lo = -min(left.distance, 2.0) + 0.35
    x_hi = min(right.distance, 2.0) - 0.35
    z_lo = max(ranges.object_distance_m[0], 1.2 + 2.0 * (pose.height_m - 0.35) + 0.15 * pose.pitch_deg / 10)
    z_hi = min(ranges.object_distance_m[1], ranges.label_range_m - 0.7, far.distance - 1.0, (far.railing or 99) - 0.8)
    placed: list[SceneObject] = []
    n_anom = int(rng.integers(ranges.n_anomalies[0], ranges.n_anomalies[1] + 1))
    kinds = [
        _pick(rng, list(LARGE_KINDS)) if rng.random() < 0.55 else _pick(rng, list(SMALL_KINDS)) for _ in range(n_anom)
    ]
    if rng.random() < ranges.p_bump:
        kinds.append("bump")
    # lateral limit: the object's footprint inside the processing crop's view
    # (columns 180-1099 of 1280 span +-0.34 rad; keep 0.05 rad of margin)
    half_fov = 0.29
    for k in kinds:
        for _attempt in range(30):
            z = float(rng.uniform(z_lo, max(z_lo + 0.5, z_hi)))
            reach = min(x_hi, z * np.tan(half_fov) - 0.3)
            x = float(rng.uniform(max(x_lo, -reach), max(reach, max(x_lo, -reach) + 1e-3)))
            # apart on the ground, and not hiding one another (lateral bearing apart)
            if all(
                np.hypot(x - o.x, z - o.z) > 0.45 + 0.5 * max(o.size_m) and abs(x / z - o.x / o.z) > 0.12 for o in placed
            ):
                break
        else:
            continue
        palette = ANOMALY_COLOURS[k.replace("_small", "")]
        c = colour if rng.random() < ranges.p_similar_colour else _pick(rng, palette)
        if k == "bump" and rng.random() < 0.6:
            c = colour
        for _attempt in range(10):
            obj = make_object(k, rng, x, z, _jitter(rng, c, 0.08))
            f_proc = 951.4  # focal length in processing pixels (1367.7 / 1.4375)
            rows = f_proc * (obj.height_m / z + pose.height_m * min(obj.size_m) / z**2)  # front and top faces
            area = rows * (f_proc * max(obj.size_m) / z)
            if area <= ranges.max_object_pixels or k == "bump":
                placed.append(obj)
                break

    light = Light(
        azimuth_deg=_u(rng, (-180, 180)),
        elevation_deg=_u(rng, (20, 70)),
        sun=_u(rng, (0.15, 0.6)) if rng.random() < 0.8 else 0.0,
        ambient=_u(rng, (0.18, 0.35)),
        sky_top=_jitter(rng, _pick(rng, [(0.45, 0.62, 0.90), (0.80, 0.82, 0.86), (0.60, 0.70, 0.85)]), 0.05),
        sky_horizon=_jitter(rng, (0.88, 0.90, 0.92), 0.03),
        exposure=_u(rng, (0.8, 1.2)),
        white_balance=tuple(float(v) for v in rng.normal(1.0, 0.02, 3)),
    )
    return Scene(
        seed=seed,
        pose=pose,
        ground_kind=kind,
        ground_colour=colour,
        ground_params=params,
        slope_break_m=_u(rng, (3.0, 7.0)),
        slope_deg=_u(rng, ranges.slope_deg) if rng.random() < 0.4 else 0.0,
        undulation_m=_u(rng, (0.0, 0.012)),
        left=left,
        right=right,
        far=far,
        objects=tuple(placed),
        light=light,
        label_range_m=ranges.label_range_m,
        sensor_seed=int(rng.integers(2**31)),
    )
