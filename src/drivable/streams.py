"""Recorded RGB-D streams: ROS 1 and ROS 2 bags (sqlite3 and mcap) read without a
ROS installation (``rosbags``), as the frame records the rest of drivable uses.

A bag holds a colour topic, a depth topic registered to it (realsense-ros:
``/camera/color/image_raw`` and ``/camera/aligned_depth_to_color/image_raw``)
and the colour camera's ``camera_info``.  A depth topic in the depth camera's
own frame (``/camera/depth/image_rect_raw``) is registered to colour from both
cameras' ``camera_info`` and the transform between their frames in
``/tf_static`` (:mod:`~drivable.registration`).  Colour and depth are paired by the
nearest header stamp within a tolerance; what finds no partner is counted.
Encodings: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8`` colour;
``16UC1`` / ``mono16`` depth in millimetres, ``32FC1`` in metres (millimetres
where its values can only be those: :func:`~drivable.dataset.float_depth_mm`);
``sensor_msgs/CompressedImage`` (JPEG, PNG) and image_transport's
``compressedDepth`` (PNG of 16-bit millimetres, or of quantised inverse depth
for ``32FC1``).  Everything is decoded as data: nothing in a bag runs.
"""

from __future__ import annotations

import os
import struct
from collections import deque
from collections.abc import Iterator
from contextlib import closing
from itertools import islice
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .cameras import camera_from_ros
from .dataset import DatasetError, as_colour, float_depth_mm
from .geometry import CameraModel
from .png import decode_image_bytes
from .registration import (
    MILLIMETRES, Calibration, Intrinsics, align_depth_to_colour, check_ros_intrinsics, intrinsics_of_camera_info, quaternion_matrix,
    pinhole, rectified_as_recorded, transform_between, undistorted,
)

__all__ = [
    "RGBDFrame",
    "StreamStats",
    "ExtractReport",
    "extract_bag",
    "ResultBag",
    "BagStream",
    "is_bag",
    "open_bag",
    "decode_image",
    "pair_by_stamp",
    "COLOR_TOPIC_SUFFIXES",
    "DEPTH_TOPIC_SUFFIXES",
]

COLOR_TOPIC_SUFFIXES = ("color/image_raw", "color/image_raw/compressed", "color/image_rect_color", "rgb/image_raw", "rgb/image_rect_color",
                        "rgb/image_color", "image_color_rect", "image_color_rect/compressed")
"""Colour topics recognised without ``--rgb-topic`` (realsense-ros, openni (TUM RGB-D's bags: ``/camera/rgb/image_color``),
Azure Kinect, ZED and iai_kinect2's drivers)."""
DEPTH_TOPIC_SUFFIXES = ("aligned_depth_to_color/image_raw", "aligned_depth_to_color/image_raw/compressedDepth",
                        "depth_registered/image_raw", "depth_registered/image_rect", "depth_to_rgb/image_raw", "depth/depth_registered",
                        "image_depth_rect", "image_depth_rect/compressedDepth")
"""Depth topics registered to the colour image, recognised without ``--depth-topic``."""
UNREGISTERED_DEPTH_SUFFIXES = ("depth/image_rect_raw", "depth/image_rect_raw/compressedDepth", "depth/image_rect", "depth/image_raw",
                               "depth/image_raw/compressedDepth", "depth/image", "stereo/image_raw")
"""Depth topics in the depth camera's own frame (realsense-ros without ``align_depth``,
openni, Orbbec, depthai), recognised where no registered one is: registered to
colour from their ``camera_info`` and the bag's ``/tf_static``
(:func:`depth_registration`)."""
TF_TOPICS = ("/tf_static", "/tf")
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_MESSAGES_READ = 500
"""``/tf`` messages read for the cameras' transform where ``/tf_static`` lacks it (a
robot's odometry fills ``/tf``; a camera's own frames are static)."""
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
INFO_TYPE = "sensor_msgs/msg/CameraInfo"
MAX_PENDING = 64
DEFAULT_TOLERANCE_MS = 20.0
"""Largest colour-depth stamp difference of a pair (half a frame at 30 fps is 16.7 ms)."""


@dataclass(frozen=True)
class RGBDFrame:
    """One frame of a stream: colour (HxWx3 uint8 RGB), depth (HxW uint16 mm, 0 =
    no measurement), the colour image's header stamp (ns) and the depth's."""

    index: int
    rgb: np.ndarray
    depth_mm: np.ndarray
    stamp_ns: int
    depth_stamp_ns: int

    @property
    def name(self) -> str:
        return f"frame{self.index:06d}.png"


@dataclass
class StreamStats:
    paired: int = 0
    unpaired_rgb: int = 0
    unpaired_depth: int = 0
    undecodable: list[str] = field(default_factory=list)


def is_bag(path: str | Path) -> bool:
    """A ROS 1 bag (``.bag``), a ROS 2 bag folder (``metadata.yaml``) or file (``.db3``, ``.mcap``)."""
    p = Path(path)
    return (p.is_file() and p.suffix.lower() in (".bag", ".db3", ".mcap")) or (p.is_dir() and (p / "metadata.yaml").is_file())


def camera_of_info(msg, rgb_topic: str, source: str) -> CameraModel:
    """The camera of a ``sensor_msgs/CameraInfo`` message (ROS 2 ``k``/``p``, ROS 1
    ``K``/``P``), named after the colour topic's first namespace."""
    k, p = (getattr(msg, n, getattr(msg, n.upper(), None)) for n in ("k", "p"))
    return camera_from_ros({"K": list(k), "P": list(p), "width": int(msg.width), "height": int(msg.height),
                            "camera_name": rgb_topic.strip("/").split("/")[0]}, source)


def _stamp_ns(msg, fallback: int) -> int:
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return fallback
    sec = getattr(stamp, "sec", getattr(stamp, "secs", 0))
    nsec = getattr(stamp, "nanosec", getattr(stamp, "nsecs", 0))
    return int(sec) * 1_000_000_000 + int(nsec) if (sec or nsec) else fallback


def _raw_image(msg) -> np.ndarray:
    enc = str(msg.encoding).lower()
    dtypes = {"rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4), "mono8": (np.uint8, 1),
              "yuyv": (np.uint8, 2), "yuv422_yuy2": (np.uint8, 2), "yuv422": (np.uint8, 2), "uyvy": (np.uint8, 2),
              "8uc1": (np.uint8, 1), "8uc3": (np.uint8, 3), "16uc1": (np.uint16, 1), "mono16": (np.uint16, 1), "32fc1": (np.float32, 1)}
    if enc not in dtypes:
        raise ValueError(f"unsupported image encoding {msg.encoding!r}")
    dtype, ch = dtypes[enc]
    dtype = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), np.uint8)
    if data.size < h * step or step < w * ch * dtype.itemsize:
        raise ValueError(f"image data of {data.size} bytes does not hold {h} rows of {step} ({w}x{ch} {enc})")
    rows = data[: h * step].reshape(h, step)[:, : w * ch * dtype.itemsize]
    img = rows.copy().view(dtype).reshape(h, w, ch) if ch > 1 else rows.copy().view(dtype).reshape(h, w)
    return img.astype(dtype.newbyteorder("="), copy=False)


def _compressed_depth(data: bytes, fmt: str) -> np.ndarray:
    """image_transport's ``compressedDepth``: a 12-byte header (format, two
    quantisation floats), then a PNG."""
    if len(data) <= 12:
        raise ValueError("compressedDepth message too short")
    png = decode_image_bytes(np.frombuffer(data[12:], np.uint8))
    if png is None:
        raise ValueError("compressedDepth payload is not a PNG")
    if "32fc1" in fmt:
        quant_a, quant_b = np.frombuffer(data[4:12], "<f4")
        with np.errstate(divide="ignore"):
            metres = np.where(png > 0, quant_a / (png.astype(np.float32) - quant_b), 0.0)
        return np.clip(np.round(metres * 1000.0), 0, 65535).astype(np.uint16)
    return png.astype(np.uint16)


def decode_image(msg, msgtype: str, *, depth: bool) -> np.ndarray:
    """A ROS image message as drivable's arrays: colour HxWx3 uint8 RGB, or depth
    HxW uint16 millimetres (``32FC1`` converted by :func:`~drivable.dataset.float_depth_mm`; NaN and non-positive = 0).

    Raises ``ValueError`` naming what cannot be decoded."""
    if msgtype.endswith("CompressedImage"):
        fmt = str(msg.format).lower()
        data = bytes(msg.data)
        if "compresseddepth" in fmt:
            img = _compressed_depth(data, fmt)
        else:
            img = decode_image_bytes(np.frombuffer(data, np.uint8))  # (colour as RGB(A))
            if img is None:
                raise ValueError(f"compressed image ({msg.format}) cannot be decoded")
            if img.ndim == 3 and img.shape[2] == 4:
                img = np.ascontiguousarray(img[..., :3])
        enc = "rgb8" if img.ndim == 3 else ("16uc1" if img.dtype == np.uint16 else "mono8")
    else:
        img, enc = _raw_image(msg), str(msg.encoding).lower()
        if enc in ("bgr8", "bgra8", "8uc3"):
            img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
        elif enc in ("yuyv", "yuv422_yuy2", "yuv422", "uyvy"):  # (ROS's yuv422 is UYVY; the RealSense SDK writes YUYV as "YUYV")
            img = cv2.cvtColor(img, cv2.COLOR_YUV2RGB_YUYV if enc in ("yuyv", "yuv422_yuy2") else cv2.COLOR_YUV2RGB_UYVY)
        elif enc == "rgba8":
            img = np.ascontiguousarray(img[..., :3])
    return _as_depth(img, enc) if depth else as_colour(img)


def _as_depth(img: np.ndarray, enc: str) -> np.ndarray:
    if img.ndim != 2:
        raise ValueError(f"depth must be single-channel, got {enc}")
    if img.dtype == np.float32:  # 32FC1: metres (or, by its values, millimetres)
        return float_depth_mm(img)
    if img.dtype != np.uint16:
        raise ValueError(f"depth must be 16-bit millimetres or 32-bit float metres, got {enc}")
    return img


def pair_by_stamp(events: Iterator[tuple[str, int, object]], tolerance_ns: int, stats: StreamStats) -> Iterator[tuple[object, object, int, int]]:
    """Pair ``("rgb" | "depth", stamp_ns, payload)`` events (in the bag's time
    order) by the nearest stamp within ``tolerance_ns``; yields ``(rgb, depth,
    rgb_stamp, depth_stamp)`` and counts what stays unpaired in ``stats``.

    Examples
    --------
    >>> s = StreamStats()
    >>> ev = [("rgb", 0, "a"), ("depth", 2, "A"), ("rgb", 33, "b"), ("rgb", 66, "c"), ("depth", 67, "C")]
    >>> [(r, d) for r, d, *_ in pair_by_stamp(iter(ev), 5, s)], s.unpaired_rgb, s.unpaired_depth
    ([('a', 'A'), ('c', 'C')], 1, 0)
    """
    pending: dict[str, deque] = {"rgb": deque(), "depth": deque()}
    for kind, stamp, payload in events:
        other = pending["depth" if kind == "rgb" else "rgb"]
        while other and other[0][0] < stamp - tolerance_ns:  # too old to pair with anything to come
            other.popleft()
            stats.unpaired_depth += kind == "rgb"
            stats.unpaired_rgb += kind == "depth"
        best = min(range(len(other)), key=lambda i: abs(other[i][0] - stamp), default=None)
        if best is not None and abs(other[best][0] - stamp) <= tolerance_ns:
            for _ in range(best):  # what came before the partner stays unpaired
                other.popleft()
                stats.unpaired_depth += kind == "rgb"
                stats.unpaired_rgb += kind == "depth"
            o_stamp, o_payload = other.popleft()
            stats.paired += 1
            yield (payload, o_payload, stamp, o_stamp) if kind == "rgb" else (o_payload, payload, o_stamp, stamp)
        else:
            pending[kind].append((stamp, payload))
            if len(pending[kind]) > MAX_PENDING:  # the other topic is silent: do not hold the whole bag
                pending[kind].popleft()
                stats.unpaired_rgb += kind == "rgb"
                stats.unpaired_depth += kind == "depth"
    stats.unpaired_rgb += len(pending["rgb"])
    stats.unpaired_depth += len(pending["depth"])


def _pick_topic(topics: dict[str, str], given: str | None, suffixes: tuple[str, ...], what: str, flag: str, source: Path,
                near: str = "") -> str:
    """The topic of ``what``: the one given, else the first suffix's match (of
    several, the one sharing the longest namespace with ``near``)."""
    images = sorted(t for t, ty in topics.items() if ty in IMAGE_TYPES)
    if given is not None:
        if given not in topics:
            raise DatasetError(f"{source}: no topic {given} (image topics: {', '.join(images) or 'none'})")
        return given
    found = _matching(images, suffixes, near)
    if found is None:
        raise DatasetError(f"{source}: no {what} topic found; give {flag} (image topics: {', '.join(images) or 'none'})")
    return found


def _matching(images: list[str], suffixes: tuple[str, ...], near: str = "") -> str | None:
    """The first suffix's topic among ``images`` (of several, the one sharing the
    longest namespace with ``near``), None where none matches."""
    def shared(topic: str) -> int:
        return len(os.path.commonprefix([topic.split("/"), near.split("/")]))

    for suffix in suffixes:
        found = [t for t in images if t == suffix or t.endswith("/" + suffix)]
        if found:
            return max(found, key=shared)  # (max keeps the first of equals: sorted order)
    return None


@dataclass
class BagStream:
    """A bag's colour and depth topics, paired (from :func:`open_bag`)."""

    path: Path
    rgb_topic: str
    depth_topic: str
    info_topic: str | None
    tolerance_ns: int
    stats: StreamStats = field(default_factory=StreamStats)
    _camera: CameraModel | None = None
    recovered: bool = False
    """A ROS 1 bag without its index, read record by record (:mod:`~drivable.ros1scan`)."""
    calibration: Calibration | None = None
    """Where depth is not registered to colour as recorded: both cameras and the
    motion between them (:func:`depth_registration`); None: depth as recorded."""
    depth_lens: Intrinsics | None = None
    """The depth camera's intrinsics where they distort: its images are undistorted
    to ``calibration.depth`` before they are registered."""
    colour_lens: Intrinsics | None = None
    """The colour camera's intrinsics where they distort: colour and the depth
    registered to it are rectified to the pinhole of its matrix (as ``image_proc``
    rectifies), the camera every later stage assumes."""
    colour_z: bool = True
    """Registered depth holds the colour camera's Z (False: the depth camera's, as
    the RealSense SDK's ``rs2::align``)."""

    def _reader(self):
        if self.recovered:
            from .ros1scan import ScannedBag

            return ScannedBag(self.path)
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        return AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))

    def camera(self) -> CameraModel | None:
        """The colour camera of the bag's first ``camera_info`` (None without one)."""
        if self._camera is None and self.info_topic is not None:
            with self._reader() as reader:
                conns = [c for c in reader.connections if c.topic == self.info_topic]
                for conn, _, raw in reader.messages(connections=conns):
                    self._camera = camera_of_info(reader.deserialize(raw, conn.msgtype), self.rgb_topic, f"{self.path}:{self.info_topic}")
                    break
        return self._camera

    def selected(self, every: int = 1, start_s: float | None = None, end_s: float | None = None,
                 max_frames: int | None = None) -> Iterator[RGBDFrame]:
        """Every ``every``-th paired frame from ``start_s`` to ``end_s`` seconds into
        the bag, at most ``max_frames`` (the selection of ``extract``, ``label``,
        ``predict`` and ``run``); frame names keep their index in the whole bag."""
        if every < 1 or (max_frames is not None and max_frames < 1):
            raise DatasetError("--every and --max-frames must be at least 1")
        return islice((f for f in self.frames(start_s, end_s) if f.index % every == 0), max_frames)

    def span_s(self) -> float:
        """The bag's length in seconds, from its first message to its last."""
        with self._reader() as reader:
            return max(reader.end_time - reader.start_time, 0) / 1e9

    def spread(self, count: int, start_s: float | None = None, end_s: float | None = None) -> Iterator[RGBDFrame]:
        """At most ``count`` frames spread over the bag from ``start_s`` to ``end_s``
        seconds into it: the first paired frame from each of ``count`` evenly spaced
        times on (one already given is not given again), each read from there."""
        lo, span = start_s or 0.0, self.span_s()
        hi = span if end_s is None else min(end_s, span)
        step, last = max(hi - lo, 0.0) / count, None
        for k in range(count):
            with closing(self.frames(lo + k * step, end_s)) as frames:
                frame = next(frames, None)
            if frame is not None and frame.stamp_ns != last:
                last = frame.stamp_ns
                yield frame

    def _message(self, reader, conn, raw):
        """A message of the bag, deserialised."""
        return reader.deserialize(raw, conn.msgtype)

    def _stamp(self, msg, t: int) -> int:
        """The time colour and depth are paired by: the header's stamp (else the bag's)."""
        return _stamp_ns(msg, t)

    def _registered(self, colour: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colour and depth (mm) registered to it (:func:`registered_to_colour`)."""
        return registered_to_colour(colour, depth, self.calibration, self.depth_lens, self.colour_lens, colour_z=self.colour_z)

    def frames(self, start_s: float | None = None, end_s: float | None = None) -> Iterator[RGBDFrame]:
        """The paired frames in time order (``start_s``/``end_s``: seconds from the
        bag's start); a message that cannot be decoded is noted in ``stats`` and skipped."""
        with self._reader() as reader:
            conns = [c for c in reader.connections if c.topic in (self.rgb_topic, self.depth_topic)]
            t0 = reader.start_time
            lo = None if start_s is None else t0 + int(start_s * 1e9)
            hi = None if end_s is None else t0 + int(end_s * 1e9)

            def events():
                for conn, t, raw in reader.messages(connections=conns, start=lo, stop=hi):
                    kind = "rgb" if conn.topic == self.rgb_topic else "depth"
                    try:
                        msg = self._message(reader, conn, raw)
                    except Exception as exc:  # a damaged message: named, skipped
                        self.stats.undecodable.append(f"{conn.topic} at {t}: {exc.__class__.__name__}")
                        continue
                    yield kind, self._stamp(msg, t), (msg, conn.msgtype, conn.topic, t)

            index = 0
            for rgb, depth, ts, td in pair_by_stamp(events(), self.tolerance_ns, self.stats):
                try:
                    colour, depth_mm = self._registered(decode_image(rgb[0], rgb[1], depth=False),
                                                        decode_image(depth[0], depth[1], depth=True))
                except ValueError as exc:
                    self.stats.undecodable.append(f"{rgb[2]} / {depth[2]} at {rgb[3]}: {exc}")
                    continue
                yield RGBDFrame(index, colour, depth_mm, ts, td)
                index += 1


def registered_to_colour(colour: np.ndarray, depth: np.ndarray, calibration: Calibration | None, depth_lens: Intrinsics | None = None,
                         colour_lens: Intrinsics | None = None, *, colour_z: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Colour and depth (mm) registered to it, from the decoded images: as recorded
    (``calibration`` None), or the depth camera's (undistorted where ``depth_lens``
    distorts) registered on ``calibration``; rectified where the colour camera
    distorts (``colour_lens``).  ``colour_z``: registered depth holds the colour
    camera's Z (False: the depth camera's, as the RealSense SDK's ``rs2::align``)."""
    if calibration is None:
        return rectified_as_recorded(colour, depth, colour_lens)
    c = calibration.colour
    if colour.shape[:2] != (c.height, c.width):
        raise ValueError(f"colour image is {colour.shape[1]}x{colour.shape[0]}, its camera info says {c.width}x{c.height}")
    if depth_lens is not None:
        depth = undistorted(depth, depth_lens)
    aligned = registered_depth_mm(depth, calibration, colour_z=colour_z)
    return (colour if colour_lens is None else undistorted(colour, colour_lens, nearest=False)), aligned


def registered_depth_mm(raw: np.ndarray, calibration: Calibration, *, colour_z: bool = True) -> np.ndarray:
    """Depth in the recording's units (``calibration.depth_units_m``) registered to
    colour, in millimetres."""
    aligned = align_depth_to_colour(raw, calibration, colour_z=colour_z)
    scale = calibration.depth_units_m * 1000.0
    if abs(scale - 1.0) < 1e-6:
        return aligned
    return np.clip(np.rint(aligned * scale), 0, np.iinfo(np.uint16).max).astype(np.uint16)


def open_bag(
    path: str | Path,
    *,
    rgb_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
    tolerance_ms: float = DEFAULT_TOLERANCE_MS,
    register_depth: bool = True,
) -> BagStream:
    """Open a ROS 1 or ROS 2 bag and find its colour, depth and camera_info topics
    (given, or by realsense-ros' and other drivers' names: :data:`COLOR_TOPIC_SUFFIXES`,
    :data:`DEPTH_TOPIC_SUFFIXES`, else :data:`UNREGISTERED_DEPTH_SUFFIXES`; the info
    topic next to the colour topic).  Depth in another frame than colour's is
    registered to it (:func:`depth_registration`) unless ``register_depth`` is False."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no such bag")
    recovered = _needs_scanning(path)
    stream = BagStream(path, "", "", None, int(tolerance_ms * 1e6), recovered=recovered)
    with stream._reader() as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        if recovered and not reader.complete:
            stream.stats.undecodable.append(f"{path}: the recording was cut off (no index): its {reader.messages_found} "
                                            "complete messages are read, what followed is lost")
        if rgb_topic is None and depth_topic is None:
            from .realsense import is_realsense_recording, open_realsense_bag

            if is_realsense_recording(topics):  # the RealSense SDK's own layout: depth not yet aligned
                rs = open_realsense_bag(path, reader, topics, int(tolerance_ms * 1e6))
                rs.recovered, rs.stats = recovered, stream.stats
                return rs
        rgb = _pick_topic(topics, rgb_topic, COLOR_TOPIC_SUFFIXES, "colour", "--rgb-topic", path)
        depth = _pick_topic(topics, depth_topic, DEPTH_TOPIC_SUFFIXES + UNREGISTERED_DEPTH_SUFFIXES, "depth", "--depth-topic", path, near=rgb)
        if info_topic is None:
            info_topic = _info_topic_of(rgb, topics)
        elif topics.get(info_topic) != INFO_TYPE:
            raise DatasetError(f"{path}: {info_topic} is not a sensor_msgs/CameraInfo topic")
        stream.rgb_topic, stream.depth_topic, stream.info_topic = rgb, depth, info_topic
        if register_depth and _matching([depth], DEPTH_TOPIC_SUFFIXES) is None:  # (a registered topic by its name: as recorded)
            stream.calibration, stream.depth_lens = depth_registration(reader, stream, path)
        stream.colour_lens = _colour_lens(reader, stream, path)
    return stream


def _colour_lens(reader, stream: BagStream, source: Path) -> Intrinsics | None:
    """The colour camera of the bag's ``camera_info`` where it has lens distortion
    (None where it has none, or no ``camera_info``)."""
    info = _first_messages(reader, (stream.info_topic,)).get(stream.info_topic) if stream.info_topic else None
    c = intrinsics_of_camera_info(info) if info is not None else None
    if c is None or not any(c.coeffs):
        return None
    try:
        return check_ros_intrinsics(c, f"{source}:{stream.info_topic}")
    except ValueError as exc:
        raise DatasetError(str(exc)) from None


def _info_topic_of(image_topic: str, topics: dict[str, str]) -> str | None:
    """The ``camera_info`` topic beside an image topic (None without one)."""
    base = image_topic.removesuffix("/compressed").removesuffix("/compressedDepth").rsplit("/", 1)[0]
    return next((t for t in (f"{base}/camera_info",) if topics.get(t) == INFO_TYPE), None)


def _first_messages(reader, topics: tuple[str | None, ...]) -> dict[str, object]:
    """The first message of each of ``topics`` (deserialised; those the bag lacks are missing)."""
    conns = [c for c in reader.connections if c.topic in topics]
    first: dict[str, object] = {}
    wanted = {c.topic for c in conns}
    for conn, _, raw in reader.messages(connections=conns):
        if conn.topic not in first:
            first[conn.topic] = reader.deserialize(raw, conn.msgtype)
            if len(first) == len(wanted):
                break
    return first


def _frame_id(msg) -> str:
    return str(getattr(getattr(msg, "header", None), "frame_id", "") or "").strip("/")


def _transforms(reader) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """The bag's transforms ``(parent, child) -> (R, t)``: all of ``/tf_static``, then
    the first :data:`TF_MESSAGES_READ` messages of ``/tf`` (the first of each pair kept)."""
    found: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
    for topic in TF_TOPICS:
        conns = [c for c in reader.connections if c.topic == topic and c.msgtype == TF_TYPE]
        if not conns:
            continue  # (no connections would read every message)
        for conn, _, raw in islice(reader.messages(connections=conns), None if topic == "/tf_static" else TF_MESSAGES_READ):
            for tf in reader.deserialize(raw, conn.msgtype).transforms:
                key, motion = transform_of(tf)
                found.setdefault(key, motion)
    return found


def transform_of(tf) -> tuple[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """A ``geometry_msgs/TransformStamped`` as ``((parent, child), (R, t))``."""
    t = tf.transform.translation
    return (_frame_id(tf), str(tf.child_frame_id).strip("/")), (quaternion_matrix(tf.transform.rotation), np.array([t.x, t.y, t.z], float))


EXTRINSICS_TOPIC_SUFFIX = "extrinsics/depth_to_color"
"""realsense-ros' ``realsense2_camera_msgs/Extrinsics`` of the depth camera in the
colour camera (``float64[9] rotation``, column-major as the SDK's, ``float64[3]
translation`` in metres; ROS 1's with a header first)."""


def _realsense_extrinsics(reader, depth_topic: str) -> tuple[np.ndarray, np.ndarray] | None:
    """``(R, t)`` of ``p_colour = R p_depth + t`` from realsense-ros' extrinsics topic
    beside ``depth_topic`` (None without one).  A ROS 2 bag may not carry the
    message's definition: its CDR is then read as the twelve doubles it is."""
    found = _matching(sorted(c.topic for c in reader.connections if c.msgtype.endswith("/Extrinsics")), (EXTRINSICS_TOPIC_SUFFIX,),
                      near=depth_topic)
    if found is None:
        return None
    conns = [c for c in reader.connections if c.topic == found]
    for conn, _, raw in reader.messages(connections=conns):
        try:
            msg = reader.deserialize(raw, conn.msgtype)
            values = np.r_[np.asarray(msg.rotation, float).ravel(), np.asarray(msg.translation, float).ravel()]
        except Exception:  # (a type this reader does not know)
            data = bytes(raw)
            if len(data) != 4 + 12 * 8 or data[0] != 0 or data[1] not in (0, 1):
                return None
            values = np.frombuffer(data, "<f8" if data[1] == 1 else ">f8", count=12, offset=4)
        if values.size != 12 or not np.isfinite(values).all():
            return None
        return values[:9].reshape(3, 3).T.copy(), values[9:].copy()
    return None


def depth_registration(reader, stream: BagStream, source: Path) -> tuple[Calibration | None, Intrinsics | None]:
    """How a depth topic that is not registered to colour by its name becomes so:
    None where its images share the colour images' frame (registered as
    recorded), else the calibration from both topics' ``camera_info`` and the
    transform between their frames in the bag's ``/tf_static`` (or ``/tf``, or
    realsense-ros' ``extrinsics/depth_to_color``), and the depth camera's distorted
    intrinsics (None where it has none).
    :class:`DatasetError` naming what the bag lacks."""
    depth_info = _info_topic_of(stream.depth_topic, {c.topic: c.msgtype for c in reader.connections})
    first = _first_messages(reader, (stream.rgb_topic, stream.depth_topic, stream.info_topic, depth_info))
    if stream.rgb_topic not in first or stream.depth_topic not in first:
        return None, None  # (nothing to pair: the frames say so)
    colour_frame, depth_frame = _frame_id(first[stream.rgb_topic]), _frame_id(first[stream.depth_topic])
    if not colour_frame or not depth_frame or colour_frame == depth_frame:
        return None, None
    motion = transform_between(_transforms(reader), depth_frame, colour_frame) or _realsense_extrinsics(reader, stream.depth_topic)
    missing = [what for what, ok in ((f"a camera_info beside {stream.depth_topic}", depth_info in first),
                                     (f"a camera_info beside {stream.rgb_topic}", stream.info_topic in first),
                                     (f"a transform from {depth_frame} to {colour_frame} in /tf_static (or realsense-ros' "
                                      "extrinsics/depth_to_color)", motion is not None)) if not ok]
    if missing:
        raise DatasetError(f"{source}: depth {stream.depth_topic} (frame {depth_frame}) is not registered to colour {stream.rgb_topic} "
                           f"(frame {colour_frame}), and registering it needs {', '.join(missing)}; record the registered depth "
                           "(realsense-ros: align_depth.enable:=true) or give --depth-topic of one")
    return calibration_of(first[depth_info], first[stream.info_topic], motion, f"{source}:{depth_info}", f"{source}:{stream.info_topic}")


def calibration_of(depth_info, colour_info, motion: tuple[np.ndarray, np.ndarray], depth_source: str,
                   colour_source: str) -> tuple[Calibration, Intrinsics | None]:
    """Depth registered to colour from both cameras' ``camera_info`` and the motion
    ``(R, t)`` of ``p_colour = R p_depth + t``: the calibration, and the depth
    camera's distorted intrinsics (None where it has none).  :class:`DatasetError`
    where a ``camera_info`` is unusable."""
    try:
        lens = check_ros_intrinsics(intrinsics_of_camera_info(depth_info), depth_source)
        colour = check_ros_intrinsics(intrinsics_of_camera_info(colour_info), colour_source)
    except ValueError as exc:
        raise DatasetError(str(exc)) from None
    return Calibration(pinhole(lens), pinhole(colour), motion[0], motion[1], MILLIMETRES), (lens if any(lens.coeffs) else None)


def _needs_scanning(path: Path) -> bool:
    """Whether rosbags can open the bag (False), or it is a ROS 1 bag without a
    usable index that :class:`~drivable.ros1scan.ScannedBag` reads (True); a
    clear error for anything else."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise DatasetError("reading bags needs rosbags: pip install rosbags") from None
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)):
            return False
    except Exception as exc:  # not a bag, damaged, unknown storage
        problem = f"{exc.__class__.__name__}: {str(exc)[:200]}"
    if path.is_file() and path.suffix.lower() == ".bag":
        from .ros1scan import ScannedBag

        try:
            if ScannedBag(path).connections:
                return True
        except (ValueError, OSError, KeyError, struct.error):
            pass
    raise DatasetError(f"{path}: not a readable ROS bag ({problem})")


@dataclass
class ExtractReport:
    written: int
    kept: int
    """Frames an earlier, interrupted run had finished (not rewritten)."""
    stats: StreamStats
    camera: CameraModel


def extract_bag(
    source: str | Path,
    out_dir: str | Path,
    *,
    every: int = 1,
    start_s: float | None = None,
    end_s: float | None = None,
    max_frames: int | None = None,
    rgb_topic: str | None = None,
    depth_topic: str | None = None,
    info_topic: str | None = None,
    tolerance_ms: float = DEFAULT_TOLERANCE_MS,
    camera: CameraModel | None = None,
    overwrite: bool = False,
    progress: bool = True,
    register_depth: bool = True,
) -> ExtractReport:
    """Write a bag's paired frames in the GMRPD layout: ``rgb/NAME.png``,
    ``depth_u16/NAME.png`` (millimetres; written last, it marks a finished frame),
    ``camera.json`` (the bag's camera_info, or ``camera``) and
    ``timestamps.csv`` (name, colour and depth stamps in ns).  Every ``every``-th
    pair from ``start_s`` to ``end_s`` seconds into the bag, at most ``max_frames``.
    The output folder is opened with :func:`~drivable.outputs.open_output_dir`
    (a re-run continues, other settings are refused)."""
    from tqdm import tqdm

    from .cameras import write_camera_json
    from .dataset import write_bytes
    from .geometry import default_geometry
    from .outputs import open_output_dir

    stream = open_bag(source, rgb_topic=rgb_topic, depth_topic=depth_topic, info_topic=info_topic, tolerance_ms=tolerance_ms,
                      register_depth=register_depth)
    cam = camera or stream.camera()
    if cam is None:
        raise DatasetError(f"{source}: no camera_info topic next to {stream.rgb_topic}; give --info-topic or --camera FILE|PRESET")
    settings = {"source": str(Path(source).resolve()), "rgb_topic": stream.rgb_topic, "depth_topic": stream.depth_topic,
                "info_topic": stream.info_topic, "camera": cam.as_dict(), "every": every, "start_s": start_s, "end_s": end_s,
                "max_frames": max_frames, "tolerance_ms": tolerance_ms}
    out = open_output_dir(out_dir, "extract", settings, inputs=[source], overwrite=overwrite)
    write_camera_json(out.path, cam, default_geometry(cam))
    frames = stream.selected(every, start_s, end_s, max_frames)
    rows, written, kept = _write_frames(tqdm(frames, desc="extracting", unit="frame", disable=not progress, total=max_frames),
                                        stream.stats, out, cam, source)
    write_bytes(out.path / "timestamps.csv", "".join(rows).encode())
    return ExtractReport(written, kept, stream.stats, cam)


def _write_frames(frames, stats: StreamStats, out, cam: CameraModel, source) -> tuple[list[str], int, int]:
    """Write each frame (skipping those a resumed folder has); the CSV rows, frames written and kept."""
    from .dataset import write_png

    rows, written, kept = ["name,stamp_ns,depth_stamp_ns\n"], 0, 0
    for frame in frames:
        if frame.depth_mm.shape != frame.rgb.shape[:2]:
            stats.undecodable.append(f"{frame.name}: depth {frame.depth_mm.shape[1]}x{frame.depth_mm.shape[0]} is not "
                                     f"registered to colour {frame.rgb.shape[1]}x{frame.rgb.shape[0]} (use the aligned depth topic)")
            continue
        if (frame.rgb.shape[1], frame.rgb.shape[0]) != (cam.width, cam.height):
            raise DatasetError(f"{source}: frames are {frame.rgb.shape[1]}x{frame.rgb.shape[0]}, the camera ({cam.name}) "
                               f"{cam.width}x{cam.height}; give the camera of these frames")
        if out.resumed and (out.path / "depth_u16" / frame.name).is_file():
            kept += 1
        else:
            write_png(out.path / "rgb" / frame.name, frame.rgb, rgb=True)
            write_png(out.path / "depth_u16" / frame.name, frame.depth_mm)  # last: the frame is finished
            written += 1
        rows.append(f"{frame.name},{frame.stamp_ns},{frame.depth_stamp_ns}\n")
    return rows, written, kept


class ResultBag:
    """A ROS 2 bag (sqlite3) of online results, stamped like their source frames:
    ``/drivable/label`` (mono8, 0 unknown / 1 drivable / 2 anomaly),
    ``/drivable/overlay`` (rgb8) and ``/drivable/anomalies`` (``std_msgs/String``,
    JSON: box, distance, height and class of each).  Written into a temporary
    folder beside ``path`` and renamed when closed, so a stopped run leaves no
    half-written bag under the name.  rosbags and ``ros2 bag play`` read it."""

    TOPICS = ("/drivable/label", "/drivable/overlay", "/drivable/anomalies")

    def __init__(self, path: str | Path) -> None:
        import tempfile

        from rosbags.rosbag2 import Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise DatasetError(f"{self.path}: exists; choose a new name for the results bag")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent))
        self._store = get_typestore(Stores.ROS2_HUMBLE)
        self._writer = Writer(self._tmp / "bag", version=8)
        self._writer.open()
        t = self._store.types
        self._image, self._string = t["sensor_msgs/msg/Image"], t["std_msgs/msg/String"]
        self._header, self._time = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]
        self._conns = [self._writer.add_connection(name, msgtype, typestore=self._store)
                       for name, msgtype in zip(self.TOPICS, (self._image.__msgtype__, self._image.__msgtype__, self._string.__msgtype__))]

    def _img(self, stamp_ns: int, img: np.ndarray, encoding: str):
        header = self._header(stamp=self._time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="camera")
        channels = 1 if img.ndim == 2 else img.shape[2]
        return self._image(header=header, height=img.shape[0], width=img.shape[1], encoding=encoding, is_bigendian=0,
                           step=img.shape[1] * channels, data=np.frombuffer(np.ascontiguousarray(img).tobytes(), np.uint8))

    def write(self, stamp_ns: int, label: np.ndarray, overlay: np.ndarray, anomalies: list) -> None:
        import json

        ser = self._store.serialize_cdr
        self._writer.write(self._conns[0], stamp_ns, ser(self._img(stamp_ns, label, "mono8"), self._image.__msgtype__))
        self._writer.write(self._conns[1], stamp_ns, ser(self._img(stamp_ns, overlay, "rgb8"), self._image.__msgtype__))
        text = json.dumps(anomalies)
        self._writer.write(self._conns[2], stamp_ns, ser(self._string(data=text), self._string.__msgtype__))

    def close(self, keep: bool = True) -> None:
        """Finish the bag and give it its name (``keep=False``: discard it)."""
        import os
        import shutil

        self._writer.close()
        if keep:
            os.replace(self._tmp / "bag", self.path)
        shutil.rmtree(self._tmp, ignore_errors=True)
