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
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np

from .cameras import CAMERAS, REALSENSE_DISPARITY_PX, UNKNOWN_SENSOR_NOISE
from .dataset import DatasetError
from .geometry import CameraModel
from .registration import Calibration, Intrinsics, align_depth_to_colour, intrinsics_of_camera_info, quaternion_matrix
from .streams import BagStream, RGBDFrame

__all__ = ["Intrinsics", "Calibration", "align_depth_to_colour", "realsense_camera", "is_realsense_recording", "RealSenseBag",
           "open_realsense_bag", "LiveRealSense", "LiveStats", "open_live_camera"]

_STREAM = r"^(/device_\d+/sensor_\d+/{}_\d+)/image/data(/compressed|/compressedDepth)?$"
DEPTH_TOPIC = re.compile(_STREAM.format("Depth"))
COLOUR_TOPIC = re.compile(_STREAM.format("Color"))
DEFAULT_DEPTH_UNITS_M = 0.001
"""The D400 series' default depth unit (the L500 series records 0.00025)."""


SAME_OPTICS = {"d456": "d455", "d457": "d455"}
"""RealSense models with another's depth optics (baseline, imagers): the D456 (sealed)
and the D457 (GMSL) are D455s.  (A D435i, D435f or D455f is found by its preset's name.)"""


def realsense_camera(name: str, fx: float, fy: float, cx: float, cy: float, width: int, height: int,
                     depth_fx: float | None = None) -> CameraModel:
    """A RealSense colour camera of these intrinsics, with the depth noise of its
    model where drivable has a preset for it (``Intel RealSense D435`` -> ``d435``),
    else an unknown sensor's.

    The D400 cameras' disparity error, :data:`~drivable.cameras.REALSENSE_DISPARITY_PX`,
    is in their depth imager's pixels (Intel's ``Z^2 * subpixel / (f b)`` with the
    depth stream's ``f``), and depth aligned to colour keeps its depth error: with
    the depth stream's focal length ``depth_fx`` it is scaled to the colour pixels
    the law is taken in (``fx / depth_fx``: a D435's 848x480 depth aligned to its
    1280x720 colour, about 425 and 920 px, has 2.2 times the error the colour's
    focal length would give it).

    >>> a = realsense_camera("Intel RealSense D435", 920.0, 920.0, 640.0, 360.0, 1280, 720, depth_fx=425.0)
    >>> round(float(a.noise.sigma_mm(1000.0, a)), 1), round(1e6 * REALSENSE_DISPARITY_PX / (425.0 * 50.0), 1)
    (11.8, 11.8)
    >>> [realsense_camera(n, 640.0, 640.0, 640.0, 360.0, 1280, 720).baseline_mm for n in ("Intel RealSense D457", "Intel RealSense D405")]
    [95.0, None]
    """
    model = re.search(r"d4\d\d", name.lower())
    preset = CAMERAS.get(SAME_OPTICS.get(model.group(0), model.group(0))) if model else None
    extra = {"baseline_mm": preset.baseline_mm, "noise": preset.noise} if preset else {"baseline_mm": None, "noise": UNKNOWN_SENSOR_NOISE}
    if preset and preset.noise.kind == "stereo" and depth_fx and depth_fx > 0:
        extra["noise"] = replace(preset.noise, disparity_px=REALSENSE_DISPARITY_PX * fx / depth_fx)
    return CameraModel(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height, name=name or "realsense", **extra)


def is_realsense_recording(topics: dict[str, str]) -> bool:
    """Whether a bag's topics are the RealSense SDK's layout (``/file_version`` and a
    ``/device_*/sensor_*/Depth_*/image/data`` stream)."""
    return "/file_version" in topics and any(DEPTH_TOPIC.match(t) for t in topics)


# --------------------------------------------------------------------------- reading the recording
def _fields(text: str) -> dict[str, str]:
    """``key=value;key=value`` (the ROS 2 recordings' strings)."""
    return dict(part.split("=", 1) for part in str(text).split(";") if "=" in part)


def _intrinsics_of(msg, msgtype: str) -> Intrinsics:
    if msgtype.endswith("String"):  # ROS 2 recordings: "width=..;height=..;fx=..;ppx=..;fy=..;ppy=..;model=..;coeffs=.."
        f = _fields(msg.data)
        coeffs = tuple(float(x) for x in f.get("coeffs", "0,0,0,0,0").split(",") if x)
        return Intrinsics(int(f["width"]), int(f["height"]), float(f["fx"]), float(f["fy"]), float(f["ppx"]), float(f["ppy"]),
                          f.get("model", "none"), coeffs)
    return intrinsics_of_camera_info(msg)


def _extrinsics_of(msg, msgtype: str) -> tuple[np.ndarray, np.ndarray]:
    """``(R, t)`` of ``p_stream = R p_ref + t`` (metres)."""
    if msgtype.endswith("String"):  # "rotation=r0,..,r8;translation=x,y,z", the SDK's column-major rotation
        f = _fields(msg.data)
        rot = np.array([float(x) for x in f["rotation"].split(",")]).reshape(3, 3).T
        return rot, np.array([float(x) for x in f["translation"].split(",")])
    t = msg.translation
    return quaternion_matrix(msg.rotation), np.array([t.x, t.y, t.z], float)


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

    device_name: str = ""
    colour_z: bool = False  # (the SDK's: the depth camera's own Z)

    def camera(self) -> CameraModel:
        """The colour camera, with the depth noise of the recorded RealSense model where
        drivable has a preset for it (D415, D435, D455, and the D456 and D457 as D455s), else an unknown sensor's."""
        c = self.calibration.colour
        return realsense_camera(self.device_name, c.fx, c.fy, c.ppx, c.ppy, c.width, c.height, depth_fx=self.calibration.depth.fx)

    def _message(self, reader, conn, raw):
        if conn.msgtype.endswith("/Image") and reader.is2 is False:
            return _ros1_image(raw)
        return reader.deserialize(raw, conn.msgtype)

    def _stamp(self, msg, t: int) -> int:
        return t  # (the recording time: the SDK's ROS 1 headers carry no stamp)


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
        depth_fx = profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics().fx
        device = profile.get_device()
        name = device.get_info(rs.camera_info.name) if device.supports(rs.camera_info.name) else "realsense"
        self._camera = realsense_camera(name, intr.fx, intr.fy, intr.ppx, intr.ppy, intr.width, intr.height, depth_fx=depth_fx)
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
