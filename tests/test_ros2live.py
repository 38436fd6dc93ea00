"""``drivable run ros2:/NAMESPACE``: a running ROS 2 driver's topics, with a stand-in for
rclpy (no ROS 2 is installed here) that keeps its contract: messages arrive in the
executor's thread, message fields as rclpy's (``data`` an ``array('B')``, ``k`` and
``p`` arrays), the graph listed by ``get_topic_names_and_types``."""

import json
import sys
import threading
import time
import types
from array import array

import numpy as np
import pytest

from drivable.cli import main
from drivable.dataset import read_label

FX = 1367.665
NS = "/camera/camera"  # (realsense-ros 4's default namespace)
TOPICS = {f"{NS}/color/image_raw": "sensor_msgs/msg/Image", f"{NS}/aligned_depth_to_color/image_raw": "sensor_msgs/msg/Image",
          f"{NS}/depth/image_rect_raw": "sensor_msgs/msg/Image", f"{NS}/color/camera_info": "sensor_msgs/msg/CameraInfo",
          "/rosout": "rcl_interfaces/msg/Log"}


class _Msg:
    def __init__(self, **fields):
        self.__dict__.update(fields)


def _stand_in_ros(graph: dict[str, str]):
    """rclpy, sensor_msgs, std_msgs and builtin_interfaces as far as drivable uses them;
    ``wire`` carries (topic, message) to the subscriptions, ``published`` what comes back."""
    wire: list = []
    published: dict[str, list] = {}
    lock = threading.Condition()
    state = {"ok": False, "nodes": []}

    class Node:
        def __init__(self, name):
            self.subscriptions: dict[str, list] = {}

        def get_topic_names_and_types(self):
            return [(t, [ty]) for t, ty in graph.items()]

        def create_subscription(self, msg_type, topic, callback, qos):
            self.subscriptions.setdefault(topic, []).append(callback)

        def create_publisher(self, msg_type, topic, depth):
            out = published.setdefault(topic, [])
            return _Msg(publish=lambda msg: out.append(msg))

        def destroy_node(self):
            pass

    class SingleThreadedExecutor:
        def __init__(self):
            self.nodes, self.running = [], True

        def add_node(self, node):
            self.nodes.append(node)

        def spin(self):
            while self.running:
                with lock:
                    lock.wait_for(lambda: wire or not self.running, timeout=0.05)
                    batch = list(wire)
                    wire.clear()
                for topic, msg in batch:
                    for node in self.nodes:
                        for callback in node.subscriptions.get(topic, []):
                            callback(msg)

        def shutdown(self):
            self.running = False

    def create_node(name):
        node = Node(name)
        state["nodes"].append(node)
        return node

    rclpy = types.ModuleType("rclpy")
    rclpy.ok = lambda: state["ok"]
    rclpy.init = lambda: state.update(ok=True)
    rclpy.shutdown = lambda: state.update(ok=False)
    rclpy.create_node = create_node
    modules = {"rclpy": rclpy, "rclpy.executors": types.ModuleType("rclpy.executors"), "rclpy.qos": types.ModuleType("rclpy.qos"),
               "sensor_msgs": types.ModuleType("sensor_msgs"), "sensor_msgs.msg": types.ModuleType("sensor_msgs.msg"),
               "std_msgs": types.ModuleType("std_msgs"), "std_msgs.msg": types.ModuleType("std_msgs.msg"),
               "builtin_interfaces": types.ModuleType("builtin_interfaces"), "builtin_interfaces.msg": types.ModuleType("builtin_interfaces.msg")}
    modules["rclpy.executors"].SingleThreadedExecutor = SingleThreadedExecutor
    modules["rclpy.qos"].qos_profile_sensor_data = object()
    for name in ("Image", "CompressedImage", "CameraInfo"):
        setattr(modules["sensor_msgs.msg"], name, type(name, (_Msg,), {}))
    modules["std_msgs.msg"].String = type("String", (_Msg,), {})
    modules["std_msgs.msg"].Header = type("Header", (_Msg,), {})
    modules["builtin_interfaces.msg"].Time = type("Time", (_Msg,), {})

    def send(topic, msg):
        """Publish; a driver's messages before anyone subscribed are missed, so it first waits for a subscriber."""
        deadline = time.monotonic() + 30
        while not any(topic in n.subscriptions for n in state["nodes"]) and time.monotonic() < deadline:
            time.sleep(0.01)
        with lock:
            wire.append((topic, msg))
            lock.notify_all()

    return modules, send, published, state


def _header(t: int, frame: str = "camera_color_optical_frame"):
    return _Msg(stamp=_Msg(sec=t // 10**9, nanosec=t % 10**9), frame_id=frame)


def _image(t: int, img: np.ndarray, encoding: str):
    return _Msg(header=_header(t), height=img.shape[0], width=img.shape[1], encoding=encoding, is_bigendian=0,
                step=img.strides[0], data=array("B", img.tobytes()))


def _info(t: int, h: int, w: int):
    return _Msg(header=_header(t), height=h, width=w, distortion_model="plumb_bob", d=np.zeros(5),
                k=np.array([FX, 0, w / 2, 0, FX, h / 2, 0, 0, 1.0]), p=np.array([FX, 0, w / 2, 0, 0, FX, h / 2, 0, 0, 0, 1, 0.0]))


def _driver(send, published, frames, paced: bool, stop: threading.Event):
    """A camera driver: camera_info at 1 Hz-ish (here: before every pair), colour and its
    aligned depth 1 ms apart; ``paced``: each pair after the previous one's result."""
    h, w = frames[0][1].shape
    for k, (rgb, depth, t) in enumerate(frames):
        send(f"{NS}/color/camera_info", _info(t, h, w))
        send(f"{NS}/color/image_raw", _image(t, rgb, "rgb8"))
        send(f"{NS}/aligned_depth_to_color/image_raw", _image(t + 10**6, depth, "16UC1"))
        deadline = time.monotonic() + 60
        while paced and len(published.get("/drivable/label", [])) <= k and time.monotonic() < deadline and not stop.is_set():
            time.sleep(0.01)
    if not paced:
        time.sleep(0.2)


def _frames(n: int):
    from helpers import scene_frame

    return [(*scene_frame(k)[:2], 10**9 + k * 33_333_333) for k in range(n)]


def test_a_running_drivers_topics_are_labelled_and_the_results_published(tmp_path, monkeypatch, capsys):
    from helpers import write_bag

    modules, send, published, state = _stand_in_ros(TOPICS)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    frames = _frames(3)
    stop = threading.Event()
    driver = threading.Thread(target=_driver, args=(send, published, frames, True, stop), daemon=True)
    driver.start()
    try:
        code = main(["run", "ros2:/camera", "--out", str(tmp_path / "live"), "--max-frames", "3", "--quiet"])
    finally:
        stop.set()
        driver.join(5)
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0, captured.err
    assert "3 frames (sslg)" in out and "0 dropped" in out
    assert f"ros2: {NS}/color/image_raw and {NS}/aligned_depth_to_color/image_raw; camera camera (ros2:{NS}/color/camera_info)" in out
    assert state["ok"] is False  # (rclpy shut down again: drivable started it)

    # the same frames from a bag give the same labels
    bag = write_bag(tmp_path / "bag", frames, fx=FX)
    assert main(["run", str(bag), "--out", str(tmp_path / "recorded"), "--quiet"]) == 0
    names = sorted(p.name for p in (tmp_path / "live" / "label").glob("*.png"))
    assert names == sorted(p.name for p in (tmp_path / "recorded" / "label").glob("*.png")) and len(names) == 3
    for name in names:
        assert np.array_equal(read_label(tmp_path / "live" / "label" / name), read_label(tmp_path / "recorded" / "label" / name))

    labels, overlays, anomalies = (published[t] for t in ("/drivable/label", "/drivable/overlay", "/drivable/anomalies"))
    assert len(labels) == len(overlays) == len(anomalies) == 3
    for k, (msg, (_, _, t)) in enumerate(zip(labels, frames)):
        assert msg.encoding == "mono8" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (t // 10**9, t % 10**9)
        assert msg.header.frame_id == "camera_color_optical_frame" and isinstance(msg.data, array)
        label = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width)
        assert np.array_equal(label, read_label(tmp_path / "live" / "label" / f"frame{k:06d}.png"))
        assert overlays[k].encoding == "rgb8" and overlays[k].step == 3 * overlays[k].width
        record = json.loads((tmp_path / "live" / "label" / f"frame{k:06d}.json").read_text())
        assert json.loads(anomalies[k].data) == record["anomalies"] and record["anomalies"]  # (the box: one anomaly)


def test_pairs_that_come_while_a_frame_is_labelled_are_dropped_and_counted(monkeypatch):
    import drivable.ros2live as live
    from drivable.dataset import DatasetError

    modules, send, published, _ = _stand_in_ros(TOPICS)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(live, "SILENCE_S", 1.0)
    frames = _frames(4)
    threading.Thread(target=send, args=(f"{NS}/color/camera_info", _info(0, *frames[0][1].shape)), daemon=True).start()
    stream = live.open_ros2("ros2:/camera")
    assert (stream.rgb_topic, stream.depth_topic) == (f"{NS}/color/image_raw", f"{NS}/aligned_depth_to_color/image_raw")
    taken = []
    _driver(send, published, frames[:1], False, threading.Event())
    with pytest.raises(DatasetError, match="no colour-depth pair .* for 1 s"):  # the driver goes silent after its four pairs
        for frame in stream.frames():
            if not taken:  # a slow first frame: the driver sends the other three meanwhile
                _driver(send, published, frames[1:], False, threading.Event())
                time.sleep(0.3)
            taken.append(frame.stamp_ns)
    assert taken[-1] == frames[-1][2] and len(taken) + stream.stats.dropped == 4  # the newest kept, every other counted
    assert stream.stats.dropped >= 1


def test_a_missing_rclpy_or_an_unregistered_depth_topic_is_named(monkeypatch, capsys):
    import drivable.ros2live as live

    monkeypatch.setitem(sys.modules, "rclpy", None)
    assert main(["run", "ros2:/camera", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "needs rclpy" in err and "setup.bash is sourced" in err

    graph = {t: ty for t, ty in TOPICS.items() if "aligned" not in t}
    modules, _, _, state = _stand_in_ros(graph)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(live, "DISCOVERY_S", 0.2)
    assert main(["run", "ros2:/camera", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{NS}/depth/image_rect_raw is in the depth camera's own frame" in err and "align_depth.enable:=true" in err
    assert state["ok"] is False  # (what drivable started is shut down again)
    assert main(["run", "ros2:camera", "--quiet"]) == 2
    assert "ros2:/NAMESPACE" in capsys.readouterr().err


def test_live_frames_are_rectified_and_brought_to_the_colour_grid_as_a_bags_are(monkeypatch):
    import drivable.ros2live as live
    from drivable.registration import Intrinsics, undistorted

    modules, send, published, _ = _stand_in_ros(TOPICS)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    rgb, depth, t = _frames(1)[0]
    h, w = depth.shape
    info = _info(t, h, w)
    info.d = np.array([0.08, -0.02, 0.0, 0.0, 0.0])  # a colour lens that distorts
    threading.Thread(target=send, args=(f"{NS}/color/camera_info", info), daemon=True).start()
    stream = live.open_ros2("ros2:/camera")
    half = np.ascontiguousarray(depth[::2, ::2])  # (registered on a grid of half the pixels)
    threading.Thread(target=_driver, args=(send, published, [(rgb, half, t)], False, threading.Event()), daemon=True).start()
    frame = next(stream.frames())
    stream.close()
    lens = Intrinsics(w, h, FX, FX, w / 2, h / 2, "plumb_bob", (0.08, -0.02, 0.0, 0.0, 0.0))
    assert np.array_equal(frame.rgb, undistorted(rgb, lens, nearest=False))
    assert frame.depth_mm.shape == (h, w) and (frame.depth_mm > 0).mean() > 0.5


def _run_live_synth(tmp_path, monkeypatch, capsys, synth_flags: list[str], n: int) -> tuple[int, str]:
    """``run ros2:/camera`` on ``n`` synthetic D435 frames (``drivable synth`` with
    ``synth_flags``) sent paced by a stand-in driver whose camera_info gives the
    D435's focal length alone; every frame kept for the first-frame judgements.
    The run's exit code and what it printed."""
    import drivable.cli as cli
    from drivable.cameras import CAMERAS
    from drivable.dataset import list_frames, read_frame

    data = tmp_path / "synth"
    assert main(["synth", "--n", str(n), "--out", str(data), "--camera", "d435", *synth_flags, "--quiet"]) == 0
    frames = [(*read_frame(ref), 10**9 + k * 33_333_333) for k, ref in enumerate(list_frames(data))]
    modules, send, published, _ = _stand_in_ros(TOPICS)
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setattr(sys.modules[__name__], "FX", CAMERAS["d435"].fx)
    monkeypatch.setattr(cli, "NOISE_SAMPLE_EVERY", 1)
    stop = threading.Event()
    driver = threading.Thread(target=_driver, args=(send, published, frames, True, stop), daemon=True)
    driver.start()
    capsys.readouterr()
    try:
        code = main(["run", "ros2:/camera", "--out", str(tmp_path / "live"), "--max-frames", str(n), "--quiet"])
    finally:
        stop.set()
        driver.join(5)
    return code, capsys.readouterr().out


def test_a_live_camera_known_by_its_intrinsics_alone_is_measured_on_its_first_frames(tmp_path, monkeypatch, capsys):
    """A ROS 2 driver's camera_info gives the intrinsics but no baseline: a D435's
    depth is taken for the generic law, 3.4x too small.  Its first frames are labelled
    as they come while every 10th is kept (here every one); once five are, its depth
    is measured on them, and the frames after are labelled with the law measured,
    which the output's camera.json records."""
    from drivable.cameras import CAMERAS

    d435 = CAMERAS["d435"]
    code, out = _run_live_synth(tmp_path, monkeypatch, capsys, ["--mount", "cart"], 6)
    assert code == 0 and "6 frames (sslg)" in out and "0 dropped" in out
    assert "depth noise measured on the ground of 5 frames" in out and "Labelling with --depth-noise quadratic:" in out
    law = json.loads((tmp_path / "live" / "camera.json").read_text())["camera"]["noise"]["quadratic_mm_per_m2"]
    own = d435.noise.sigma_mm(1000.0, d435)
    assert abs(law - own) < 0.15 * own


def test_a_live_camera_hanging_upside_down_is_found_on_its_first_frames(tmp_path, monkeypatch, capsys):
    """Nothing says which way up a driver's camera is: its first frames (here three)
    are labelled both ways up, each given the label of the way that shows its
    ground; the vote on them finds it hanging upside down, and the frames after are
    labelled turned.  Every frame, the first too, has its ground found, the camera's
    roll near 180 deg."""
    import drivable.orientation as orientation

    monkeypatch.setattr(orientation, "LIVE_JUDGED_FRAMES", 3)
    _, out = _run_live_synth(tmp_path, monkeypatch, capsys, ["--mount", "robot", "--upside-down"], 7)
    assert "7 frames (sslg)" in out and "3 of the 3 frames looked at show their ground turned" in out
    assert "the camera is taken as mounted upside down" in out
    assert json.loads((tmp_path / "live" / "camera.json").read_text())["camera"]["mounted_roll"] == 180
    for k in range(7):
        record = json.loads((tmp_path / "live" / "label" / f"frame{k:06d}.json").read_text())
        assert record["status"] == "ok" and abs(record["camera"]["roll_deg"]) > 170, k


def test_a_live_camera_on_its_side_is_found_on_its_first_frames(tmp_path, monkeypatch, capsys):
    """A driver's camera mounted on its right side: its first frames (here three)
    are labelled as taken and turned, each given the label of the turn that shows its
    ground; the vote finds it rolled by 90 deg, and every frame has its ground found
    with the camera's roll near 90 deg."""
    import drivable.orientation as orientation

    monkeypatch.setattr(orientation, "LIVE_JUDGED_FRAMES", 3)
    _, out = _run_live_synth(tmp_path, monkeypatch, capsys, ["--mount", "robot", "--mounted-roll", "90"], 5)
    assert "5 frames (sslg)" in out and "3 of the 3 frames looked at show their ground turned by 90 deg" in out
    assert "the camera is taken as mounted on its right side" in out
    assert json.loads((tmp_path / "live" / "camera.json").read_text())["camera"]["mounted_roll"] == 90
    for k in range(5):
        record = json.loads((tmp_path / "live" / "label" / f"frame{k:06d}.json").read_text())
        assert record["status"] == "ok" and abs(record["camera"]["roll_deg"] - 90) < 15, k


def _quaternion(rot: np.ndarray) -> "_Msg":
    w = np.sqrt(max(1.0 + np.trace(rot), 1e-12)) / 2  # (the rotations here are far from 180 deg)
    return _Msg(x=(rot[2, 1] - rot[1, 2]) / (4 * w), y=(rot[0, 2] - rot[2, 0]) / (4 * w), z=(rot[1, 0] - rot[0, 1]) / (4 * w), w=w)


def test_a_drivers_depth_in_its_own_frame_is_registered_here_as_a_bags_is(tmp_path, monkeypatch):
    """realsense-ros without align_depth publishes the depth camera's own depth: it is
    taken, its camera_info and the latched /tf_static followed, and each frame's depth
    registered to colour as a bag of the same messages registers it."""
    import drivable.ros2live as live
    from test_registration import COLOUR, DEPTH, LINK_TO_COLOUR, OPTICAL, _frames as scene_frames, _write_unregistered_bag

    from drivable.streams import open_bag

    graph = {f"{NS}/color/image_raw": "sensor_msgs/msg/Image", f"{NS}/depth/image_rect_raw": "sensor_msgs/msg/Image",
             f"{NS}/color/camera_info": "sensor_msgs/msg/CameraInfo", f"{NS}/depth/camera_info": "sensor_msgs/msg/CameraInfo",
             "/tf_static": "tf2_msgs/msg/TFMessage"}
    modules, send, _, _ = _stand_in_ros(graph)
    modules["tf2_msgs"], modules["tf2_msgs.msg"] = types.ModuleType("tf2_msgs"), types.ModuleType("tf2_msgs.msg")
    modules["tf2_msgs.msg"].TFMessage = type("TFMessage", (_Msg,), {})
    qos = modules["rclpy.qos"]
    qos.QoSProfile = lambda **kw: _Msg(**kw)
    qos.DurabilityPolicy, qos.ReliabilityPolicy = _Msg(TRANSIENT_LOCAL="transient local"), _Msg(RELIABLE="reliable")
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    frames = scene_frames(2)
    colour_frame, depth_frame = "camera_color_optical_frame", "camera_depth_optical_frame"

    def info(t, frame, intr):
        k = np.array([intr.fx, 0, intr.ppx, 0, intr.fy, intr.ppy, 0, 0, 1.0])
        return _Msg(header=_header(t, frame), height=intr.height, width=intr.width, distortion_model="plumb_bob", d=np.zeros(5), k=k,
                    p=np.array([intr.fx, 0, intr.ppx, 0, 0, intr.fy, intr.ppy, 0, 0, 0, 1, 0.0]))

    def stamped(parent, child, rot, t):
        tr = _Msg(translation=_Msg(x=t[0], y=t[1], z=t[2]), rotation=_quaternion(rot))
        return _Msg(header=_header(frames[0][2], parent), child_frame_id=child, transform=tr)

    chain = [stamped("camera_link", "camera_depth_frame", np.eye(3), np.zeros(3)), stamped("camera_depth_frame", depth_frame, OPTICAL, np.zeros(3)),
             stamped("camera_link", "camera_color_frame", *LINK_TO_COLOUR), stamped("camera_color_frame", colour_frame, OPTICAL, np.zeros(3))]

    def driver():
        send("/tf_static", _Msg(transforms=chain))
        for rgb, depth, t in frames:
            send(f"{NS}/color/camera_info", info(t, colour_frame, COLOUR))
            send(f"{NS}/depth/camera_info", info(t, depth_frame, DEPTH))
            send(f"{NS}/color/image_raw", _Msg(**{**vars(_image(t, rgb, "rgb8")), "header": _header(t, colour_frame)}))
            send(f"{NS}/depth/image_rect_raw", _Msg(**{**vars(_image(t + 10**6, depth, "16UC1")), "header": _header(t + 10**6, depth_frame)}))
            time.sleep(0.3)

    threading.Thread(target=driver, daemon=True).start()
    stream = live.open_ros2("ros2:/camera")
    assert stream.registers and stream.depth_topic == f"{NS}/depth/image_rect_raw" and stream.depth_info_topic == f"{NS}/depth/camera_info"
    got = []
    for frame in stream.frames():
        got.append(frame)
        if len(got) == 2:
            break
    bag = open_bag(_write_unregistered_bag(tmp_path / "b", frames))
    recorded = list(bag.frames())
    assert stream._calibration is not None and np.allclose(stream._calibration.rotation, bag.calibration.rotation)
    for a, b in zip(got, recorded):
        assert a.depth_mm.shape == (COLOUR.height, COLOUR.width) and np.array_equal(a.depth_mm, b.depth_mm) and np.array_equal(a.rgb, b.rgb)
