"""Live ROS 2 topics: a running camera driver's colour, its registered depth and the
colour ``camera_info`` taken as they come, and the results published back as
``--out-bag`` records them: ``/drivable/label`` (mono8), ``/drivable/overlay``
(rgb8) and ``/drivable/anomalies`` (``std_msgs/String``, JSON), stamped like the
colour image they come from.

``rclpy`` is the user's ROS 2 installation's (a sourced ``setup.bash``), not a
dependency: nothing here imports it until a ``ros2`` source is opened.  Topics are
found as in a bag (:data:`~drivable.streams.COLOR_TOPIC_SUFFIXES`, the depth topic
beside the colour one), under the namespace given.  A live stream never queues:
while a frame is labelled, only the newest colour-depth pair is kept, and the pairs
it replaces are counted as dropped.  Depth registered to colour by the driver (its
``aligned_depth_to_color``, ``depth_registered``...) is taken first; where the driver
publishes only the depth camera's own (realsense-ros without ``align_depth``), that
is registered here as in a bag: from both cameras' ``camera_info`` and the transform
between their frames on ``/tf_static`` (or ``/tf``).  As from a bag, depth on another
grid of the colour's view is resampled onto it, and where the colour ``camera_info``
has lens distortion both are rectified to its ``K``.
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from .dataset import DatasetError
from .geometry import CameraModel
from .registration import Calibration, Intrinsics, check_ros_intrinsics, intrinsics_of_camera_info, transform_between
from .streams import COLOR_TOPIC_SUFFIXES, DEPTH_TOPIC_SUFFIXES, IMAGE_TYPES, TF_TOPICS, UNREGISTERED_DEPTH_SUFFIXES, RGBDFrame, ResultBag, \
    _frame_id, _info_topic_of, _matching, _stamp_ns, calibration_of, camera_of_info, decode_image, registered_to_colour, transform_of

__all__ = ["LiveRos2", "open_ros2", "RESULT_TOPICS", "DISCOVERY_S", "SILENCE_S"]

RESULT_TOPICS = ResultBag.TOPICS
"""What is published: the topics of a results bag."""
DISCOVERY_S = 5.0
"""How long the ROS graph is waited on for the camera's topics, and then for its first ``camera_info``."""
SILENCE_S = 5.0
"""A stream that sends no pair for this long ends the run with a message."""
OWN_DEPTH_AFTER_S = 1.0
"""A depth topic in the depth camera's own frame is taken (and registered here) where
no registered one has shown in the graph this long."""


def _rclpy():
    try:
        import rclpy
        import sensor_msgs.msg  # noqa: F401  (a ROS 2 installation's messages, beside rclpy)
    except ImportError as exc:
        raise DatasetError(f"a live ROS 2 source needs rclpy ({exc}): run drivable in a shell where your ROS 2 "
                           "installation's setup.bash is sourced, with drivable installed for that Python") from None
    return rclpy


@dataclass
class LiveStats:
    """What a live ROS 2 stream reports: messages it could not decode, and pairs
    replaced by newer ones while a frame was labelled."""

    undecodable: list[str] = field(default_factory=list)
    dropped: int = 0


@dataclass
class LiveRos2:
    """Colour, registered depth and ``camera_info`` of a running driver, as
    :class:`~drivable.streams.RGBDFrame`; :meth:`publish` sends results back."""

    namespace: str = ""
    rgb_topic: str | None = None
    depth_topic: str | None = None
    info_topic: str | None = None
    tolerance_ns: int = 20_000_000
    stats: LiveStats = field(default_factory=LiveStats)
    _node: object = None
    _executor: object = None
    _thread: object = None
    _camera: CameraModel | None = None
    _pending: dict = field(default_factory=lambda: {"rgb": None, "depth": None})
    _pair: tuple | None = None
    _ready: threading.Condition = field(default_factory=threading.Condition)
    _publishers: list = field(default_factory=list)
    _frame_id: str = ""
    """The colour image's frame, of the frame taken last (results are published in it)."""
    _initialised: bool = False
    _lens: Intrinsics | None = None
    """The colour camera where its ``camera_info`` has lens distortion (frames are rectified to its ``K``)."""
    registers: bool = False
    """The depth topic is the depth camera's own: each frame's depth is registered to colour here."""
    depth_info_topic: str | None = None
    _colour_info: object = None
    _depth_info: object = None
    _transforms: dict = field(default_factory=dict)
    _calibration: Calibration | None = None
    _depth_lens: Intrinsics | None = None

    def start(self) -> "LiveRos2":
        rclpy = _rclpy()
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image
        from std_msgs.msg import String

        if not rclpy.ok():
            rclpy.init()
            self._initialised = True
        self._node = rclpy.create_node("drivable")
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        try:
            topics = self._discover()
        except DatasetError:
            self.close()
            raise
        kinds = {"sensor_msgs/msg/Image": Image, "sensor_msgs/msg/CompressedImage": CompressedImage}
        for kind, topic in (("rgb", self.rgb_topic), ("depth", self.depth_topic)):
            msgtype = topics[topic]
            if msgtype not in kinds:
                self.close()
                raise DatasetError(f"ros2: {topic} carries {msgtype}, not an image")
            self._node.create_subscription(kinds[msgtype], topic, lambda msg, k=kind, t=msgtype: self._on_image(k, t, msg),
                                           qos_profile_sensor_data)
        self._node.create_subscription(CameraInfo, self.info_topic, self._on_info, qos_profile_sensor_data)
        if self.registers:
            self._follow_registration(topics, CameraInfo)
        self._publishers = [self._node.create_publisher(ty, topic, 10) for ty, topic in zip((Image, Image, String), RESULT_TOPICS)]
        self._wait(lambda: self._camera is not None, DISCOVERY_S,
                   f"no camera_info on {self.info_topic} within {DISCOVERY_S:.0f} s (the colour camera's; give --info-topic)")
        if self.registers:
            self._wait(lambda: self._depth_info is not None, DISCOVERY_S,
                       f"no camera_info on {self.depth_info_topic} within {DISCOVERY_S:.0f} s (the depth camera's, to register "
                       f"{self.depth_topic} to colour)")
        return self

    def _follow_registration(self, topics: dict[str, str], CameraInfo) -> None:
        """Subscribe to what registering the depth camera's own depth needs: its
        ``camera_info`` and the transforms (``/tf_static`` latched, ``/tf``)."""
        self.depth_info_topic = _info_topic_of(self.depth_topic, topics)
        if self.depth_info_topic is None:
            self.close()
            raise DatasetError(f"ros2: {self.depth_topic} is in the depth camera's own frame, and no camera_info beside it to "
                               "register it to colour; have the driver register it (realsense-ros: align_depth.enable:=true)")
        from rclpy.qos import qos_profile_sensor_data

        try:
            from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
            from tf2_msgs.msg import TFMessage
        except ImportError as exc:
            self.close()
            raise DatasetError(f"ros2: registering {self.depth_topic} to colour needs tf2_msgs ({exc}); or have the driver register "
                               "it (realsense-ros: align_depth.enable:=true)") from None
        self._node.create_subscription(CameraInfo, self.depth_info_topic, self._on_depth_info, qos_profile_sensor_data)
        latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        for topic in TF_TOPICS:
            self._node.create_subscription(TFMessage, topic, self._on_tf, latched if topic == "/tf_static" else QoSProfile(depth=100))

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # (the executor shut down under it: the stream is closed)
            pass

    def _discover(self) -> dict[str, str]:
        """The image and info topics of the graph (waited on), and the ones this stream takes."""
        started = time.monotonic()
        while True:
            graph = {name: types[0] for name, types in self._node.get_topic_names_and_types() if types}
            topics = {t: ty for t, ty in graph.items() if not self.namespace or t.startswith(self.namespace + "/")}
            images = sorted(t for t, ty in topics.items() if ty in IMAGE_TYPES)
            rgb = self.rgb_topic or _matching(images, COLOR_TOPIC_SUFFIXES)
            depth = self.depth_topic or _matching(images, DEPTH_TOPIC_SUFFIXES, near=rgb or "")
            own = None if depth else _matching(images, UNREGISTERED_DEPTH_SUFFIXES, near=rgb or "")
            waited = time.monotonic() - started
            if (rgb and (depth or (own and waited > OWN_DEPTH_AFTER_S))) or waited > DISCOVERY_S:
                break
            time.sleep(0.1)
        if depth is None and own is not None:  # (the depth camera's own: registered here)
            depth, self.registers = own, True
        where = f"under {self.namespace}" if self.namespace else "in the ROS graph"
        for given, found, flag in ((self.rgb_topic, rgb, "--rgb-topic"), (self.depth_topic, depth, "--depth-topic")):
            if given is not None and given not in graph:
                raise DatasetError(f"ros2: no topic {given} (image topics {where}: {', '.join(images) or 'none'})")
            if found is None:
                raise DatasetError(f"ros2: no {'colour' if flag == '--rgb-topic' else 'depth'} topic {where} within "
                                   f"{DISCOVERY_S:.0f} s; give {flag} (image topics: {', '.join(images) or 'none'})")
        self.rgb_topic, self.depth_topic = rgb, depth
        if self.info_topic is None:
            self.info_topic = _info_topic_of(rgb, graph)
            if self.info_topic is None:
                raise DatasetError(f"ros2: no camera_info beside {rgb}; give --info-topic (the colour camera's)")
        return graph

    def _wait(self, ready, seconds: float, message: str) -> None:
        with self._ready:
            if not self._ready.wait_for(ready, timeout=seconds):
                self.close()
                raise DatasetError(f"ros2: {message}")

    def _on_info(self, msg) -> None:
        if self._camera is None:
            source = f"ros2:{self.info_topic}"
            camera = camera_of_info(msg, self.rgb_topic, source)
            lens = intrinsics_of_camera_info(msg)
            try:
                self._lens = check_ros_intrinsics(lens, source) if any(lens.coeffs) else None
            except ValueError as exc:
                self.stats.undecodable.append(str(exc))
                self._lens = None
            with self._ready:
                self._camera, self._colour_info = camera, msg
                self._ready.notify_all()

    def _on_depth_info(self, msg) -> None:
        with self._ready:
            if self._depth_info is None:
                self._depth_info = msg
                self._ready.notify_all()

    def _on_tf(self, msg) -> None:
        with self._ready:
            for tf in msg.transforms:
                key, motion = transform_of(tf)
                self._transforms.setdefault(key, motion)
            self._ready.notify_all()

    def _registration(self, rgb, depth) -> None:
        """The calibration that registers the depth camera's images to colour, from the
        first pair's frames and the transform between them (waited on)."""
        colour_frame, depth_frame = _frame_id(rgb), _frame_id(depth)
        if not colour_frame or not depth_frame or colour_frame == depth_frame:
            self.registers = False  # (the same frame: registered as published)
            return
        with self._ready:
            self._ready.wait_for(lambda: transform_between(self._transforms, depth_frame, colour_frame) is not None, timeout=DISCOVERY_S)
            motion = transform_between(self._transforms, depth_frame, colour_frame)
        if motion is None:
            raise DatasetError(f"ros2: depth {self.depth_topic} (frame {depth_frame}) is not registered to colour (frame "
                               f"{colour_frame}), and no transform between them came on {' or '.join(TF_TOPICS)} within "
                               f"{DISCOVERY_S:.0f} s; have the driver register it (realsense-ros: align_depth.enable:=true)")
        self._calibration, self._depth_lens = calibration_of(self._depth_info, self._colour_info, motion, f"ros2:{self.depth_info_topic}",
                                                             f"ros2:{self.info_topic}")

    def _on_image(self, kind: str, msgtype: str, msg) -> None:
        stamp = _stamp_ns(msg, time.time_ns())
        other = self._pending["depth" if kind == "rgb" else "rgb"]
        if other is not None and abs(other[0] - stamp) <= self.tolerance_ns:
            rgb, depth = ((stamp, msgtype, msg), other) if kind == "rgb" else (other, (stamp, msgtype, msg))
            self._pending = {"rgb": None, "depth": None}
            with self._ready:
                self.stats.dropped += self._pair is not None  # (the newest pair replaces one not yet taken)
                self._pair = (rgb, depth)
                self._ready.notify_all()
        else:
            self._pending[kind] = (stamp, msgtype, msg)

    def camera(self) -> CameraModel:
        return self._camera

    def frames(self) -> Iterator[RGBDFrame]:
        index = 0
        try:
            while True:
                with self._ready:
                    if not self._ready.wait_for(lambda: self._pair is not None, timeout=SILENCE_S):
                        raise DatasetError(f"ros2: no colour-depth pair on {self.rgb_topic} and {self.depth_topic} for {SILENCE_S:.0f} s")
                    (t_rgb, ty_rgb, rgb), (t_depth, ty_depth, depth) = self._pair
                    self._pair = None
                self._frame_id = str(getattr(getattr(rgb, "header", None), "frame_id", "") or "camera")
                if self.registers and self._calibration is None:
                    self._registration(rgb, depth)
                try:
                    colour, depth_mm = registered_to_colour(decode_image(rgb, ty_rgb, depth=False), decode_image(depth, ty_depth, depth=True),
                                                            self._calibration, self._depth_lens, self._lens)
                    frame = RGBDFrame(index, colour, depth_mm, t_rgb, t_depth)
                except ValueError as exc:
                    self.stats.undecodable.append(f"ros2 frame at {t_rgb / 1e9:.3f} s: {exc}")
                    continue
                yield frame
                index += 1
        finally:
            self.close()

    def publish(self, stamp_ns: int, label: np.ndarray, overlay: np.ndarray, anomalies: list) -> None:
        """Send one frame's results on :data:`RESULT_TOPICS`, stamped ``stamp_ns``, in the colour image's frame."""
        from array import array

        from builtin_interfaces.msg import Time
        from sensor_msgs.msg import Image
        from std_msgs.msg import Header, String

        header = Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=self._frame_id)
        for publisher, img, encoding in zip(self._publishers, (label, overlay), ("mono8", "rgb8")):
            img = np.ascontiguousarray(img)
            publisher.publish(Image(header=header, height=img.shape[0], width=img.shape[1], encoding=encoding, is_bigendian=0,
                                    step=img.shape[1] * (1 if img.ndim == 2 else img.shape[2]), data=array("B", img.tobytes())))
        self._publishers[2].publish(String(data=json.dumps(anomalies)))

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        if self._node is not None:
            self._node.destroy_node()
            self._node = None
        if self._initialised:
            import rclpy

            rclpy.shutdown()
            self._initialised = False


def open_ros2(spec: str, rgb_topic: str | None = None, depth_topic: str | None = None, info_topic: str | None = None,
              tolerance_ms: float = 20.0) -> LiveRos2:
    """``ros2`` or ``ros2:NAMESPACE`` (``ros2:/camera``) -> a started :class:`LiveRos2`."""
    m = re.fullmatch(r"ros2(?::(?P<ns>/[^\s]*))?", spec)
    if m is None:
        raise DatasetError(f"{spec}: a live ROS 2 source is 'ros2' or 'ros2:/NAMESPACE' (the camera driver's, e.g. ros2:/camera)")
    return LiveRos2((m["ns"] or "").rstrip("/"), rgb_topic, depth_topic, info_topic, int(tolerance_ms * 1e6)).start()
