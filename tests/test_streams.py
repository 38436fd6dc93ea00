"""Recorded streams: ROS 1 and ROS 2 bags read without ROS, paired, decoded and
extracted to the GMRPD layout (``drivable extract``)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("rosbags")

from drivable.cli import main  # noqa: E402
from drivable.dataset import DatasetError, list_frames, read_depth, read_rgb  # noqa: E402
from drivable.streams import StreamStats, open_bag, pair_by_stamp  # noqa: E402

from helpers import scene_frame, write_bag  # noqa: E402

PERIOD = 33_333_333


def _frames(n: int = 4, shape=(48, 64)) -> list:
    rng = np.random.default_rng(1)
    return [(rng.integers(0, 256, shape + (3,), dtype=np.uint8), rng.integers(300, 6000, shape).astype(np.uint16), 10**9 + k * PERIOD)
            for k in range(n)]


@pytest.mark.parametrize("kind, storage, rgb_enc, depth_enc, compressed", [
    ("ros2", "sqlite3", "rgb8", "16UC1", False),
    ("ros2", "mcap", "bgr8", "32FC1", False),
    ("ros1", None, "bgr8", "16UC1", False),
    ("ros2", "sqlite3", "rgb8", "16UC1", True),
])
def test_bags_of_every_kind_give_back_their_frames_and_camera(tmp_path, kind, storage, rgb_enc, depth_enc, compressed):
    frames = _frames()
    path = tmp_path / ("b.bag" if kind == "ros1" else "b2")
    write_bag(path, frames, kind, storage or "sqlite3", depth_enc, rgb_enc, compressed=compressed, fx=512.0)
    stream = open_bag(path)
    assert stream.camera().fx == 512.0 and (stream.camera().width, stream.camera().height) == (64, 48)
    got = list(stream.frames())
    assert len(got) == 4 and stream.stats.paired == 4 and not stream.stats.undecodable
    for f, (rgb, depth, stamp) in zip(got, frames):
        assert np.array_equal(f.rgb, rgb) and f.stamp_ns == stamp and f.depth_stamp_ns == stamp + 10**6
        assert np.abs(f.depth_mm.astype(int) - depth).max() <= (1 if depth_enc == "32FC1" else 0)


def test_pairing_counts_what_has_no_partner():
    stats = StreamStats()
    ev = [("rgb", 0, 0), ("depth", 1, 0), ("rgb", 33, 1), ("depth", 70, 2), ("rgb", 66, 2), ("rgb", 99, 3), ("depth", 100, 3), ("depth", 140, 4)]
    pairs = [(r, d) for r, d, *_ in pair_by_stamp(iter(ev), 10, stats)]
    assert pairs == [(0, 0), (2, 2), (3, 3)]
    assert (stats.paired, stats.unpaired_rgb, stats.unpaired_depth) == (3, 1, 1)


def test_extract_writes_a_gmrpd_folder_that_labels_like_any_other(tmp_path, capsys):
    rgb, depth, _ = scene_frame(0)  # 0.5 m up, 6 deg down, a 12 cm box, GMRPD's D415 frame
    frames = [(rgb, depth, 10**9 + k * PERIOD) for k in range(3)]
    bag = write_bag(tmp_path / "drive", frames, fx=1367.665)
    out = tmp_path / "frames"
    assert main(["extract", str(bag), "--out", str(out), "--quiet"]) == 0
    assert "3 frames written" in capsys.readouterr().out
    refs = list_frames(out)
    assert [r.name for r in refs] == ["frame000000.png", "frame000001.png", "frame000002.png"]
    assert np.array_equal(read_rgb(refs[1].rgb), rgb) and np.array_equal(read_depth(refs[1].depth), depth)
    rows = list(csv.DictReader((out / "timestamps.csv").open()))
    assert [int(r["stamp_ns"]) for r in rows] == [f[2] for f in frames]
    assert json.loads((out / "camera.json").read_text())["camera"]["fx"] == 1367.665
    labels = tmp_path / "labels"
    assert main(["label", str(out), "--out", str(labels), "--quiet"]) == 0
    record = json.loads((labels / "label" / "frame000001.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(0.5, abs=0.02) and record["camera"]["pitch_deg"] == pytest.approx(6.0, abs=0.5)
    # --every / --max-frames, and a re-run with other settings is refused
    assert main(["extract", str(bag), "--out", str(tmp_path / "some"), "--every", "2", "--quiet"]) == 0
    assert len(list_frames(tmp_path / "some")) == 2
    assert main(["extract", str(bag), "--out", str(out), "--every", "2", "--quiet"]) == 2
    assert "every: 1 -> 2" in capsys.readouterr().err


def test_bad_bags_are_named(tmp_path, capsys):
    (tmp_path / "notes.bag").write_text("not a bag")
    assert main(["extract", str(tmp_path / "notes.bag"), "--out", str(tmp_path / "o")]) == 2
    assert "not a readable ROS bag" in capsys.readouterr().err
    bag = write_bag(tmp_path / "noinfo", _frames(2), info=False)
    assert main(["extract", str(bag), "--out", str(tmp_path / "o2")]) == 2
    assert "no camera_info" in capsys.readouterr().err
    with pytest.raises(DatasetError, match="no topic /nope"):
        open_bag(bag, rgb_topic="/nope")
    odd = write_bag(tmp_path / "odd", _frames(2), prefix="/cam_front", info=False)
    stream = open_bag(odd)  # found by the drivers' topic names under any namespace
    assert stream.rgb_topic == "/cam_front/color/image_raw"


def test_label_reads_a_bag_directly_with_the_labels_of_extracting_first(tmp_path, capsys):
    frames = [(*scene_frame(k)[:2], 10**9 + k * PERIOD) for k in range(3)]
    bag = write_bag(tmp_path / "drive.bag", frames, kind="ros1", fx=1367.665)
    assert main(["extract", str(bag), "--out", str(tmp_path / "frames"), "--quiet"]) == 0
    assert main(["label", str(tmp_path / "frames"), "--out", str(tmp_path / "via-folder"), "--quiet"]) == 0
    assert main(["label", str(bag), "--out", str(tmp_path / "direct"), "--quiet"]) == 0
    for k in range(3):
        name = f"frame{k:06d}"
        assert (tmp_path / "direct" / "label" / f"{name}.png").read_bytes() == (tmp_path / "via-folder" / "label" / f"{name}.png").read_bytes()
        record = json.loads((tmp_path / "direct" / "label" / f"{name}.json").read_text())
        assert record["source"] == str(bag) and record["stamp_ns"] == frames[k][2]
    assert main(["label", str(bag), "--out", str(tmp_path / "direct"), "--quiet"]) == 0  # a re-run keeps what is finished
    assert "nothing to do" in capsys.readouterr().out
    assert main(["label", str(bag), "--out", str(tmp_path / "two"), "--workers", "2", "--quiet"]) == 0  # the bag read here, labelled there
    for k in range(3):
        name = f"frame{k:06d}.png"
        assert (tmp_path / "two" / "label" / name).read_bytes() == (tmp_path / "direct" / "label" / name).read_bytes()
    bare = write_bag(tmp_path / "bare.bag", frames[:1], kind="ros1", info=False)
    assert main(["label", str(bare), "--out", str(tmp_path / "o")]) == 2
    assert "no camera_info" in capsys.readouterr().err


def test_predict_reads_a_bag_directly_with_the_labels_of_extracting_first(tmp_path):
    pytest.importorskip("torch")
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.train import train
    from drivable.synth import generate_dataset

    generate_dataset(tmp_path / "synth", 4, seed=2, progress=False)
    cfg = TrainConfig(model="fastrgbd", width=0.25, data=DataConfig(size=(32, 48)), epochs=1)
    ck = train(tmp_path / "synth", "manual", tmp_path / "run", cfg, progress=False).last_checkpoint
    frames = [(*scene_frame(k)[:2], 10**9 + k * PERIOD) for k in range(2)]
    bag = write_bag(tmp_path / "drive", frames, fx=1367.665)
    assert main(["extract", str(bag), "--out", str(tmp_path / "frames"), "--quiet"]) == 0
    assert main(["predict", str(tmp_path / "frames"), "--checkpoint", str(ck), "--out", str(tmp_path / "p1"), "--quiet"]) == 0
    assert main(["predict", str(bag), "--checkpoint", str(ck), "--out", str(tmp_path / "p2"), "--quiet"]) == 0
    for k in range(2):
        name = f"frame{k:06d}.png"
        assert (tmp_path / "p1" / "label" / name).read_bytes() == (tmp_path / "p2" / "label" / name).read_bytes()


def test_an_unsupported_encoding_is_named_and_the_rest_is_kept(tmp_path, capsys):
    frames = _frames(3)
    bag = write_bag(tmp_path / "b", frames)
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    Image, Header, Time = (store.types[n] for n in ("sensor_msgs/msg/Image", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    odd = tmp_path / "odd"
    with Writer(odd, version=8) as w:  # the same frames, the colour of the second a raw Bayer mosaic
        c_rgb = w.add_connection("/camera/color/image_raw", Image.__msgtype__, typestore=store)
        c_d = w.add_connection("/camera/aligned_depth_to_color/image_raw", Image.__msgtype__, typestore=store)
        for k, (rgb, depth, t) in enumerate(frames):
            hdr = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="cam")
            enc = "bayer_rggb8" if k == 1 else "rgb8"
            w.write(c_rgb, t, store.serialize_cdr(Image(header=hdr, height=48, width=64, encoding=enc, is_bigendian=0, step=192,
                                                        data=np.frombuffer(rgb.tobytes(), np.uint8)), Image.__msgtype__))
            w.write(c_d, t, store.serialize_cdr(Image(header=hdr, height=48, width=64, encoding="16UC1", is_bigendian=0, step=128,
                                                      data=np.frombuffer(depth.tobytes(), np.uint8)), Image.__msgtype__))
    out = tmp_path / "frames"
    assert main(["extract", str(odd), "--out", str(out), "--camera", str(_camera_file(tmp_path)), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "unsupported image encoding 'bayer_rggb8'" in err
    assert len(list_frames(out)) == 2
    assert bag.exists()


def _camera_file(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({"fx": 500.0, "width": 64, "height": 48}))
    return path


def test_run_segments_a_bag_online_as_label_does_and_drops_late_frames(tmp_path, capsys):
    frames = [(*scene_frame(k % 2)[:2], 10**9 + k * PERIOD) for k in range(4)]
    bag = write_bag(tmp_path / "drive", frames, fx=1367.665)
    assert main(["label", str(bag), "--out", str(tmp_path / "labels"), "--quiet"]) == 0
    assert main(["run", str(bag), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "4 frames (sslg)" in printed and "fps, latency median" in printed and "0 dropped" in printed
    for k in range(4):
        name = f"frame{k:06d}.png"
        assert (tmp_path / "run" / "label" / name).read_bytes() == (tmp_path / "labels" / "label" / name).read_bytes()
        assert json.loads((tmp_path / "run" / "label" / f"frame{k:06d}.json").read_text())["latency_ms"] > 0
    # recorded at 200 frames/s, paced at that rate: the label generator cannot keep up and drops
    fast = write_bag(tmp_path / "fast.bag", [(*scene_frame(0)[:2], 10**9 + k * 5 * 10**6) for k in range(12)], fx=1367.665, kind="ros1")
    assert main(["run", str(fast), "--realtime", "--quiet"]) == 0
    line = capsys.readouterr().out
    dropped = int(line.split(" dropped")[0].rsplit(" ", 1)[1])
    assert dropped > 0 and f"{12 - dropped} frames" in line


def test_run_with_an_onnx_model_needs_no_pytorch(tmp_path):
    import subprocess
    import sys

    pytest.importorskip("torch")
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.predict import export_onnx
    from drivable.nets.train import train
    from drivable.synth import generate_dataset

    generate_dataset(tmp_path / "synth", 4, seed=2, progress=False)
    cfg = TrainConfig(model="fastrgbd", width=0.25, data=DataConfig(size=(32, 48)), epochs=1)
    ck = train(tmp_path / "synth", "manual", tmp_path / "tr", cfg, progress=False).last_checkpoint
    export_onnx(ck, tmp_path / "m.onnx")
    bag = write_bag(tmp_path / "drive", [(*scene_frame(0)[:2], 10**9 + k * PERIOD) for k in range(2)], fx=1367.665)
    code = ("import sys; from drivable.cli import main; "
            f"rc = main(['run', {str(bag)!r}, '--engine', {str(tmp_path / 'm.onnx')!r}, '--out', {str(tmp_path / 'o')!r}, '--quiet']); "
            "assert 'torch' not in sys.modules, 'PyTorch was imported'; sys.exit(rc)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "2 frames" in done.stdout and (tmp_path / "o" / "label" / "frame000001.png").is_file()


def test_run_writes_a_results_bag_that_rosbags_reads(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    frames = [(*scene_frame(k % 2)[:2], 10**9 + k * PERIOD) for k in range(3)]
    bag = write_bag(tmp_path / "drive", frames, fx=1367.665)
    assert main(["run", str(bag), "--out", str(tmp_path / "run"), "--out-bag", str(tmp_path / "results"), "--quiet"]) == 0
    with AnyReader([tmp_path / "results"], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        assert topics == {"/drivable/label": 3, "/drivable/overlay": 3, "/drivable/anomalies": 3}
        got = {}
        for conn, t, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    msg = got["/drivable/label"][1][1]
    label = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.width)
    from drivable.dataset import read_label

    assert np.array_equal(label, read_label(tmp_path / "run" / "label" / "frame000001.png"))
    assert [t for t, _ in got["/drivable/label"]] == [f[2] for f in frames]
    anomalies = json.loads(got["/drivable/anomalies"][0][1].data)
    assert [a["class"] for a in anomalies] == ["small"]  # the 12 cm box
    assert not list(tmp_path.glob(".results.*.tmp"))
    assert main(["run", str(bag), "--out-bag", str(tmp_path / "results"), "--quiet"]) == 2  # never over an existing bag


def test_run_names_frames_that_do_not_fit_and_goes_on(tmp_path, capsys):
    bag = write_bag(tmp_path / "drive", [(*scene_frame(0)[:2], 10**9 + k * PERIOD) for k in range(3)], fx=1367.665)
    assert main(["run", str(bag), "--camera", "kinect", "--max-frames", "2", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert captured.err.count("FAILED frame00000") == 2 and "640x480" in captured.err
    assert "0 frames" in captured.out and "2 failed" in captured.out


@pytest.mark.parametrize("compression", [None, "lz4", "bz2"])
def test_a_cut_off_ros1_recording_gives_back_its_complete_frames(tmp_path, compression):
    """A recording whose recorder died has no index: its complete messages are read
    record by record, bit-identical, and the loss is reported (exit 1)."""
    frames = _frames(8, shape=(120, 160))
    whole = write_bag(tmp_path / "whole.bag", frames, "ros1", compression=compression, chunk_kb=64)
    data = whole.read_bytes()
    for share in (0.5, 0.8):
        cut = tmp_path / f"cut{share}.bag"
        cut.write_bytes(data[: int(len(data) * share)])
        stream = open_bag(cut)
        got = list(stream.frames())
        assert 1 <= len(got) < len(frames) and stream.recovered
        for f, (rgb, depth, stamp) in zip(got, frames):
            assert np.array_equal(f.rgb, rgb) and np.array_equal(f.depth_mm, depth) and f.stamp_ns == stamp
        assert "cut off" in stream.stats.undecodable[0]
        out = tmp_path / f"frames{share}"
        assert main(["extract", str(cut), "--out", str(out), "--quiet"]) == 1
        assert len(list_frames(out)) == len(got)
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    with pytest.raises(DatasetError, match="not a readable ROS bag"):
        open_bag(junk)


@pytest.mark.parametrize("encoding", ["YUYV", "yuv422"])
def test_packed_yuv_colour_is_decoded(encoding):
    from types import SimpleNamespace

    from drivable.streams import decode_image

    # Y U Y V (or U Y V Y) of a grey (Y 128) and a white (Y 235) pixel pair, no colour
    pairs = [128, 128, 128, 128, 235, 128, 235, 128] if encoding == "YUYV" else [128, 128, 128, 128, 128, 235, 128, 235]
    msg = SimpleNamespace(encoding=encoding, height=1, width=4, step=8, is_bigendian=0, data=bytes(pairs))
    rgb = decode_image(msg, "sensor_msgs/msg/Image", depth=False)
    assert rgb.shape == (1, 4, 3) and abs(int(rgb[0, 0, 0]) - 128) <= 2 and int(rgb[0, 3].min()) >= 230
    assert np.ptp(rgb[0, 0].astype(int)) <= 2  # grey stays grey


def test_other_drivers_topics_are_found_and_depth_is_taken_beside_its_colour():
    from pathlib import Path

    from drivable.streams import COLOR_TOPIC_SUFFIXES, DEPTH_TOPIC_SUFFIXES, UNREGISTERED_DEPTH_SUFFIXES, _pick_topic

    image = "sensor_msgs/msg/Image"
    drivers = {  # colour, depth, and what else the driver publishes
        "zed": ("/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered", ["/zed/zed_node/left/image_rect_color"]),
        "kinect2": ("/kinect2/hd/image_color_rect", "/kinect2/hd/image_depth_rect", ["/kinect2/qhd/image_depth_rect", "/kinect2/sd/image_depth_rect"]),
        "realsense": ("/camera/camera/color/image_raw", "/camera/camera/aligned_depth_to_color/image_raw", ["/camera/camera/depth/image_rect_raw"]),
        "two cameras": ("/rear/color/image_raw", "/rear/aligned_depth_to_color/image_raw", ["/front/aligned_depth_to_color/image_raw"]),
        "unaligned": ("/camera/color/image_raw", "/camera/depth/image_rect_raw", ["/camera/infra1/image_rect_raw"]),
        "tum-rgbd": ("/camera/rgb/image_color", "/camera/depth/image", []),  # (openni, depth in the colour camera's frame)
    }
    for name, (colour, depth, others) in drivers.items():
        topics = {t: image for t in [colour, depth, *others]}
        if name == "two cameras":
            topics = {t: image for t in ["/front/color/image_raw", *topics]}
            colour = _pick_topic(topics, "/rear/color/image_raw", COLOR_TOPIC_SUFFIXES, "colour", "--rgb-topic", Path("b"))
        else:
            assert _pick_topic(topics, None, COLOR_TOPIC_SUFFIXES, "colour", "--rgb-topic", Path("b")) == colour, name
        found = _pick_topic(topics, None, DEPTH_TOPIC_SUFFIXES + UNREGISTERED_DEPTH_SUFFIXES, "depth", "--depth-topic", Path("b"), near=colour)
        assert found == depth, name
