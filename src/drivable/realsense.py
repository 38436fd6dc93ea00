"""RealSense SDK recordings and live RealSense cameras.

The RealSense Viewer and ``rs2::recorder`` write their own layout of a bag:
a ROS 1 ``.bag`` (SDK 2.56 and earlier) or a ROS 2 sqlite3 ``.db3`` (2.58 and
later), with topics ``/device_<d>/sensor_<s>/<Stream>_<i>/...`` holding each
stream's images, intrinsics (``info/camera_info`` or a ``camera_info`` string),
extrinsics to a common reference (``tf/<ref>``: ``p_stream = R p_ref + t``,
metres) and the depth sensor's ``Depth Units`` option (metres per unit).  The
depth there is *not* aligned to colour: :func:`align_depth_to_colour` does it
from the recorded calibration the way the SDK's ``rs2::align`` does (each depth
pixel's corners projected into the colour image, the rectangle between them
filled with its depth, the nearest depth kept where several land), vectorised.
As the SDK's, the aligned image holds the depth camera's own Z.

Live cameras go through ``pyrealsense2`` (the optional extra ``[realsense]``),
whose ``rs.align`` aligns on the camera's own calibration.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from .cameras import CAMERAS, UNKNOWN_SENSOR_NOISE
from .dataset import DatasetError
from .geometry import CameraModel
from .streams import BagStream, RGBDFrame

__all__ = ["Intrinsics", "Calibration", "align_depth_to_colour", "realsense_camera", "is_realsense_recording", "RealSenseBag",
           "open_realsense_bag", "LiveRealSense", "LiveStats", "open_live_camera"]

_STREAM = r"^(/device_\d+/sensor_\d+/{}_\d+)/image/data(/compressed|/compressedDepth)?$"
DEPTH_TOPIC = re.compile(_STREAM.format("Depth"))
COLOUR_TOPIC = re.compile(_STREAM.format("Color"))
DEFAULT_DEPTH_UNITS_M = 0.001
"""The D400 series' default depth unit (the L500 series records 0.00025)."""


@dataclass(frozen=True)
class Intrinsics:
    """One stream's pinhole intrinsics (pixels) and its distortion, as the SDK records them."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "none"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def distorts_projection(self) -> bool:
        """Whether projecting into this stream applies the Brown-Conrady distortion
        (the SDK's inverse model only undistorts when deprojecting)."""
        return any(self.coeffs) and "inverse" not in self.model.lower()


@dataclass(frozen=True)
class Calibration:
    """What aligning depth to colour needs: both intrinsics, the rigid motion from
    the depth camera to the colour camera (``p_c = rotation @ p_d + translation_m``)
    and the depth unit."""

    depth: Intrinsics
    colour: Intrinsics
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    depth_units_m: float = DEFAULT_DEPTH_UNITS_M


def align_depth_to_colour(depth_raw: np.ndarray, calib: Calibration) -> np.ndarray:
    """Depth registered to the colour image (uint16, in the recording's depth units,
    0 = none), the method of the SDK's ``rs2::align``: the top-left and bottom-right
    corners of every valid depth pixel are deprojected at its depth (Eq. 4),
    moved into the colour camera and projected; every colour pixel of the
    rectangle between them (rounded as the SDK rounds) takes that depth, the
    nearest one where several depth pixels land; rectangles reaching outside the
    colour image are dropped.

    Examples
    --------
    Two identical cameras side by side (10 cm apart) see a wall at 2 m shifted by
    ``f b / Z`` = 5 pixels:

    >>> i = Intrinsics(40, 30, 100.0, 100.0, 19.5, 14.5)
    >>> cal = Calibration(i, i, translation_m=np.array([-0.1, 0.0, 0.0]))
    >>> a = align_depth_to_colour(np.full((30, 40), 2000, np.uint16), cal)
    >>> int(a[15, 20]), bool(a[15, 36:].any()), bool(a[15, :34].all())
    (2000, False, True)
    """
    d, c = calib.depth, calib.colour
    if depth_raw.shape != (d.height, d.width):
        raise ValueError(f"depth image is {depth_raw.shape[1]}x{depth_raw.shape[0]}, its stream info says {d.width}x{d.height}")
    flat = np.flatnonzero(depth_raw)
    raw = depth_raw.ravel()[flat]
    v, u = np.divmod(flat.astype(np.int32), np.int32(d.width))
    z = raw.astype(np.float32) * np.float32(calib.depth_units_m)
    (x0, y0), (x1, y1) = _corners(u, v, z, calib)
    inside = (x0 >= 0) & (y0 >= 0) & (x1 < c.width) & (y1 < c.height)
    x0, y0, x1, y1, raw = x0[inside], y0[inside], x1[inside], y1[inside], raw[inside]
    out = np.full(c.height * c.width, np.iinfo(np.uint16).max, np.uint16)
    if raw.size:
        base = y0 * np.int32(c.width) + x0
        wide, tall = x1 - x0, y1 - y0
        np.minimum.at(out, base, raw)  # every rectangle's top-left pixel
        for dx in range(int(wide.max(initial=0)) + 1):  # the rest of the rectangles: a few pixels on a side
            across = wide >= dx
            for dy in range(int(tall.max(initial=0)) + 1):
                if dx or dy:
                    hit = across & (tall >= dy)
                    np.minimum.at(out, base[hit] + np.int32(dy * c.width + dx), raw[hit])
    out[out == np.iinfo(np.uint16).max] = 0
    return out.reshape(c.height, c.width)


def _corners(u: np.ndarray, v: np.ndarray, z: np.ndarray, calib: Calibration):
    """Colour pixels (rounded half up, truncated as C casts) of the top-left and
    bottom-right corners of depth pixels ``u, v`` at depth ``z``: the pixel's
    centre ray is rotated once, its half-pixel offsets are one constant vector."""
    d = calib.depth
    rot = calib.rotation.astype(np.float32)
    xn = (u.astype(np.float32) - np.float32(d.ppx)) / np.float32(d.fx)
    yn = (v.astype(np.float32) - np.float32(d.ppy)) / np.float32(d.fy)
    centre = rot[:, 0:1] * xn + rot[:, 1:2] * yn + rot[:, 2:3]  # R (x, y, 1)
    half = rot @ np.array([0.5 / d.fx, 0.5 / d.fy, 0.0], np.float32)  # R (half a pixel, half a pixel, 0)
    t = calib.translation_m.astype(np.float32)[:, None]
    return (_project(z * (centre - half[:, None]) + t, calib.colour), _project(z * (centre + half[:, None]) + t, calib.colour))


def _project(q: np.ndarray, c: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    x, y = q[0] / q[2], q[1] / q[2]
    if c.distorts_projection():
        k1, k2, p1, p2, k3 = (np.float32(k) for k in (tuple(c.coeffs) + (0.0,) * 5)[:5])
        r2 = x * x + y * y
        f = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        x, y = x * f + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * f + 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
    return (x * np.float32(c.fx) + np.float32(c.ppx + 0.5)).astype(np.int32), (y * np.float32(c.fy) + np.float32(c.ppy + 0.5)).astype(np.int32)


def realsense_camera(name: str, fx: float, fy: float, cx: float, cy: float, width: int, height: int) -> CameraModel:
    """A RealSense colour camera of these intrinsics, with the depth noise of its
    model where drivable has a preset for it (``Intel RealSense D435`` -> ``d435``),
    else an unknown sensor's."""
    preset = next((cam for key, cam in CAMERAS.items() if key.startswith("d4") and key in name.lower()), None)
    extra = {"baseline_mm": preset.baseline_mm, "noise": preset.noise} if preset else {"baseline_mm": None, "noise": UNKNOWN_SENSOR_NOISE}
    return CameraModel(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height, name=name or "realsense", **extra)


def is_realsense_recording(topics: dict[str, str]) -> bool:
    """Whether a bag's topics are the RealSense SDK's layout (``/file_version`` and a
    ``/device_*/sensor_*/Depth_*/image/data`` stream)."""
    return "/file_version" in topics and any(DEPTH_TOPIC.match(t) for t in topics)


# --------------------------------------------------------------------------- reading the recording
def _quaternion_matrix(q) -> np.ndarray:
    x, y, z, w = (float(getattr(q, k)) for k in "xyzw")
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _fields(text: str) -> dict[str, str]:
    """``key=value;key=value`` (the ROS 2 recordings' strings)."""
    return dict(part.split("=", 1) for part in str(text).split(";") if "=" in part)


def _intrinsics_of(msg, msgtype: str) -> Intrinsics:
    if msgtype.endswith("String"):  # ROS 2 recordings: "width=..;height=..;fx=..;ppx=..;fy=..;ppy=..;model=..;coeffs=.."
        f = _fields(msg.data)
        coeffs = tuple(float(x) for x in f.get("coeffs", "0,0,0,0,0").split(",") if x)
        return Intrinsics(int(f["width"]), int(f["height"]), float(f["fx"]), float(f["fy"]), float(f["ppx"]), float(f["ppy"]),
                          f.get("model", "none"), coeffs)
    k = [float(x) for x in getattr(msg, "K", getattr(msg, "k", []))]
    dist = tuple(float(x) for x in getattr(msg, "D", getattr(msg, "d", [])))
    return Intrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5], str(msg.distortion_model), dist or (0.0,) * 5)


def _extrinsics_of(msg, msgtype: str) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of ``p_stream = R p_ref + t`` (metres)."""
    if msgtype.endswith("String"):  # "rotation=r0,..,r8;translation=x,y,z", the SDK's column-major rotation
        f = _fields(msg.data)
        rot = np.array([float(x) for x in f["rotation"].split(",")]).reshape(3, 3).T
        return rot, np.array([float(x) for x in f["translation"].split(",")])
    t = msg.translation
    return _quaternion_matrix(msg.rotation), np.array([t.x, t.y, t.z], float)


def _ros1_image(raw: bytes) -> SimpleNamespace:
    """A ROS 1 ``sensor_msgs/Image`` read field by field: the SDK's recorder writes a
    few bytes after the pixel data, which strict readers refuse."""
    pos = 0

    def take(fmt: str):
        nonlocal pos
        out = struct.unpack_from(fmt, raw, pos)
        pos += struct.calcsize(fmt)
        return out[0] if len(out) == 1 else out

    def string() -> bytes:
        nonlocal pos
        n = take("<I")
        pos += n
        return raw[pos - n : pos]

    _, sec, nsec = take("<III")
    string()  # frame_id
    height, width = take("<II")
    encoding = string().decode("ascii", "replace")
    big, step = take("<BI")
    data = string()
    stamp = SimpleNamespace(sec=sec, nanosec=nsec)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), height=height, width=width, encoding=encoding,
                           is_bigendian=big, step=step, data=data)


@dataclass
class RealSenseBag(BagStream):
    """A RealSense SDK recording (from :func:`open_realsense_bag`): colour and depth
    paired by their recording time, depth aligned to colour on the recorded
    calibration and converted to millimetres."""

    calibration: Calibration | None = None
    device_name: str = ""

    def camera(self) -> CameraModel:
        """The colour camera, with the depth noise of the recorded RealSense model where
        drivable has a preset for it (D415, D435, D455), else an unknown sensor's."""
        c = self.calibration.colour
        return realsense_camera(self.device_name, c.fx, c.fy, c.ppx, c.ppy, c.width, c.height)

    def _message(self, reader, conn, raw):
        if conn.msgtype.endswith("/Image") and reader.is2 is False:
            return _ros1_image(raw)
        return reader.deserialize(raw, conn.msgtype)

    def _stamp(self, msg, t: int) -> int:
        return t  # (the recording time: the SDK's ROS 1 headers carry no stamp)

    def _registered(self, colour: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.calibration.colour
        if colour.shape[:2] != (c.height, c.width):
            raise ValueError(f"colour image is {colour.shape[1]}x{colour.shape[0]}, its stream info says {c.width}x{c.height}")
        return colour, self._depth_mm(depth)

    def _depth_mm(self, raw: np.ndarray) -> np.ndarray:
        aligned = align_depth_to_colour(raw, self.calibration)
        scale = self.calibration.depth_units_m * 1000.0
        if abs(scale - 1.0) < 1e-6:
            return aligned
        return np.clip(np.rint(aligned * scale), 0, np.iinfo(np.uint16).max).astype(np.uint16)


def open_realsense_bag(path, reader, topics: dict[str, str], tolerance_ns: int) -> RealSenseBag:
    """The RealSense recording read by an open ``AnyReader``: its first depth and
    colour streams and their calibration."""
    depth = sorted(t for t in topics if DEPTH_TOPIC.match(t))
    colour = sorted(t for t in topics if COLOUR_TOPIC.match(t))
    if not colour:
        raise DatasetError(f"{path}: a RealSense recording without a colour stream (streams: {', '.join(depth)})")
    d_base, c_base = DEPTH_TOPIC.match(depth[0]).group(1), COLOUR_TOPIC.match(colour[0]).group(1)
    found: dict[str, object] = {}
    wanted = {f"{b}/{leaf}": (b, kind) for b in (d_base, c_base)
              for leaf, kind in (("info/camera_info", "intr"), ("camera_info", "intr"))}
    conns = []
    for conn in reader.connections:
        if conn.topic in wanted or re.match(rf"^({re.escape(d_base)}|{re.escape(c_base)})/tf/", conn.topic) \
                or conn.topic.endswith("/option/Depth_Units/value") or conn.topic.endswith("/option/Depth Units/value") \
                or re.match(r"^/device_\d+/info$", conn.topic):
            conns.append(conn)
    for conn, _, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        topic = conn.topic
        if topic in wanted:
            found.setdefault(("intr", wanted[topic][0]), _intrinsics_of(msg, conn.msgtype))
        elif "/tf/" in topic:
            base = topic.split("/tf/")[0]
            found.setdefault(("tf", base, topic.split("/tf/")[1].removeprefix("ref_")), _extrinsics_of(msg, conn.msgtype))
        elif "Depth" in topic and "option" in topic and topic.startswith(d_base.rsplit("/", 1)[0]):
            found.setdefault("units", float(msg.data))
        elif topic.endswith("/info"):
            key, value = (getattr(msg, "key", None), getattr(msg, "value", None))
            if key is None:  # ROS 2: "Name=...;Serial Number=..."
                info = _fields(msg.data)
                key, value = ("Name", info.get("Name")) if "Name" in info else (None, None)
            if key == "Name" and value:
                found.setdefault("name", str(value))
    missing = [what for what, key in (("depth intrinsics", ("intr", d_base)), ("colour intrinsics", ("intr", c_base))) if key not in found]
    if missing:
        raise DatasetError(f"{path}: RealSense recording without its {' and '.join(missing)}")
    refs = {k[2] for k in found if isinstance(k, tuple) and k[0] == "tf" and k[1] == d_base} & \
        {k[2] for k in found if isinstance(k, tuple) and k[0] == "tf" and k[1] == c_base}
    if refs:
        ref = sorted(refs)[0]
        (rd, td), (rc, tc) = found[("tf", d_base, ref)], found[("tf", c_base, ref)]
        rotation, translation = rc @ rd.T, tc - rc @ rd.T @ td
    else:
        raise DatasetError(f"{path}: RealSense recording without the depth and colour streams' extrinsics (tf topics)")
    calib = Calibration(found[("intr", d_base)], found[("intr", c_base)], rotation, translation,
                        float(found.get("units", DEFAULT_DEPTH_UNITS_M)))
    return RealSenseBag(path, colour[0], depth[0], None, tolerance_ns, calibration=calib, device_name=str(found.get("name", "")))


# --------------------------------------------------------------------------- live cameras
@dataclass
class LiveStats:
    """What a live camera reports: frames it could not decode, and frames the SDK
    dropped while the consumer was busy (gaps in the frame numbers)."""

    undecodable: list[str] = field(default_factory=list)
    dropped: int = 0


@dataclass
class LiveRealSense:
    """A RealSense camera streaming through ``pyrealsense2``: depth aligned to colour
    by the SDK, frames as :class:`~drivable.streams.RGBDFrame`.  A live camera never
    queues: a frame not taken is dropped by the SDK's one-frame queue."""

    width: int = 640
    height: int = 480
    fps: int = 30
    serial: str | None = None
    playback: str | None = None
    """A recording played through the SDK as if it were the camera (its own
    streams and alignment; frames as fast as they are taken, then the end)."""
    stats: LiveStats = field(default_factory=LiveStats)
    _pipe: object = None
    _queue: object = None
    _camera: CameraModel | None = None
    _scale_mm: float = 1.0

    def start(self) -> "LiveRealSense":
        rs = _pyrealsense2()
        cfg = rs.config()
        if self.playback:
            cfg.enable_device_from_file(str(self.playback), repeat_playback=False)
        else:
            if self.serial:
                cfg.enable_device(self.serial)
            cfg.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
            cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        pipe = rs.pipeline()
        # a live camera's frames go to a queue of one (the SDK drops what is not taken in time); a pipeline
        # started so serves no wait_for_frames: they are taken from the queue
        self._queue = None if self.playback else rs.frame_queue(1)
        try:
            profile = pipe.start(cfg) if self._queue is None else pipe.start(cfg, self._queue)
        except RuntimeError as exc:
            raise DatasetError(f"no RealSense camera could be started ({exc}); is one attached, and is the resolution "
                               f"{self.width}x{self.height} at {self.fps} fps one it offers?") from None
        if self.playback:
            profile.get_device().as_playback().set_real_time(False)
        self._pipe, self._align = pipe, rs.align(rs.stream.color)
        self._scale_mm = profile.get_device().first_depth_sensor().get_depth_scale() * 1000.0
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        device = profile.get_device()
        name = device.get_info(rs.camera_info.name) if device.supports(rs.camera_info.name) else "realsense"
        self._camera = realsense_camera(name, intr.fx, intr.fy, intr.ppx, intr.ppy, intr.width, intr.height)
        return self

    def camera(self) -> CameraModel:
        return self._camera

    def frames(self) -> Iterator[RGBDFrame]:
        index, last = 0, 0
        try:
            while True:
                if self._queue is None:
                    ok, fs = self._pipe.try_wait_for_frames(2000)
                else:
                    ok, fs = self._queue.try_wait_for_frame(5000)
                    fs = fs.as_frameset() if ok else fs
                if not ok:
                    if self.playback:
                        return  # the end of the recording
                    raise DatasetError("the RealSense camera sent no frames for 5 s")
                fs = self._align.process(fs)
                colour, depth = fs.get_color_frame(), fs.get_depth_frame()
                if not colour or not depth:
                    continue
                number = colour.get_frame_number()
                if index and number > last + 1:
                    self.stats.dropped += number - last - 1
                last = number
                raw = np.asanyarray(depth.get_data())
                mm = raw if abs(self._scale_mm - 1.0) < 1e-6 else np.clip(np.rint(raw * self._scale_mm), 0, 65535).astype(np.uint16)
                stamp = int(colour.get_timestamp() * 1e6)
                yield RGBDFrame(index, np.asanyarray(colour.get_data()).copy(), mm.copy(), stamp, int(depth.get_timestamp() * 1e6))
                index += 1
        finally:
            self._pipe.stop()


def _pyrealsense2():
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        missing = isinstance(exc, ModuleNotFoundError)
        hint = "pip install 'drivable[realsense]'" if missing else "it is installed, but its USB library libusb-1.0 is missing"
        raise DatasetError(f"a live RealSense camera needs pyrealsense2 ({hint}): {exc}") from None
    return rs


def open_live_camera(spec: str) -> LiveRealSense:
    """``realsense`` or ``realsense:SERIAL`` (``@WIDTHxHEIGHT`` and ``@FPS`` optional,
    e.g. ``realsense:123456@848x480@30``) -> a started :class:`LiveRealSense`."""
    m = re.fullmatch(r"realsense(?::(?P<serial>[^@]+))?(?:@(?P<w>\d+)x(?P<h>\d+))?(?:@(?P<fps>\d+))?", spec)
    if m is None:
        raise DatasetError(f"{spec}: a live camera is 'realsense', 'realsense:SERIAL', optionally @WIDTHxHEIGHT and @FPS")
    cam = LiveRealSense(int(m["w"] or 640), int(m["h"] or 480), int(m["fps"] or 30), m["serial"])
    return cam.start()
