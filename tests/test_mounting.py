"""A camera mounted upside down (rolled 180 deg) or on its side (90, 270): its
frames are labelled turned upright, and every output lies on the frame as recorded."""

import importlib.util
import json
from dataclasses import replace

import numpy as np
import pytest

from drivable import generate_label, params_for_mode
from drivable.baselines import label_baseline
from drivable.cameras import CAMERAS, read_camera_file
from drivable.cli import main
from drivable.dataset import read_label
from drivable.geometry import CameraModel, FrameError, FrameGeometry, default_geometry
from drivable.metrics import confusion_matrix, scores_from_confusion
from drivable.orientation import NO_GROUND_SHARE, judge_orientation
from drivable.sslg.mounting import turned, turned_box
from drivable.synth import SynthConfig, render_frame, sample_scene
from drivable.synth.scene import ranges_for

D435 = CAMERAS["d435"]


@pytest.fixture(scope="module")
def scenes():
    """Six wheelchair scenes of a D435, rendered upright and with the camera hanging
    upside down (the same scenes, the camera rolled by 180 deg): the frames and
    their exact labels."""
    ranges = ranges_for(D435, "wheelchair")
    out = {}
    for camera in (D435, replace(D435, mounted_roll=180)):
        config = SynthConfig(camera=camera, ranges=ranges)
        out[camera.upside_down] = [render_frame(sample_scene(seed, ranges, camera, default_geometry(camera)), config) for seed in range(6)]
    return out


def _miou(frames, camera):
    g = default_geometry(camera)
    conf = sum(confusion_matrix(generate_label(f["rgb"], f["depth_mm"], params_for_mode("default"), camera, g).label,
                                g.nearest_to_proc(f["label"])) for f in frames)
    return scores_from_confusion(conf).miou


def test_a_turned_frame_gives_the_upright_labels_turned(scenes):
    """The frame turned by 180 deg, with the principal point turned alike, is
    labelled exactly as the upright frame, every map and box turned back."""
    frame = scenes[False][1]
    camera = replace(D435, cx=430.0, cy=236.0)  # (off the centre: the principal point must turn with the frame)
    cx, cy = camera.principal_point
    hanging = replace(camera, cx=D435.width - 1 - cx, cy=D435.height - 1 - cy, mounted_roll=180)
    g = default_geometry(camera)
    rgb, depth = frame["rgb"], frame["depth_mm"]
    upright = generate_label(rgb, depth, params_for_mode("default"), camera, g)
    turned = generate_label(rgb[::-1, ::-1].copy(), depth[::-1, ::-1].copy(), params_for_mode("default"), hanging, g)
    assert upright.ok and turned.ok and upright.anomalies
    for name in ("label", "height_mm", "drivable", "anomaly_region", "rgb_anomaly", "fused", "boundary", "markings"):
        assert np.array_equal(getattr(turned, name), getattr(upright, name)[::-1, ::-1], equal_nan=True), name
    assert np.array_equal(turned.frame.rgb, upright.frame.rgb[::-1, ::-1])
    h, w = upright.label.shape
    boxes = sorted(tuple(r["bbox_xywh"]) for r in turned.anomalies)
    assert boxes == sorted((w - x - bw, h - y - bh, bw, bh) for x, y, bw, bh in (r["bbox_xywh"] for r in upright.anomalies))
    assert turned.camera_pose["height_m"] == upright.camera_pose["height_m"]
    assert turned.camera_pose["roll_deg"] == pytest.approx(upright.camera_pose["roll_deg"] + 180.0, abs=1e-9)
    for method in ("evd", "nlpr"):  # (the paper's baselines alike)
        a = label_baseline(method, rgb, depth, camera, g)
        b = label_baseline(method, rgb[::-1, ::-1].copy(), depth[::-1, ::-1].copy(), hanging, g)
        assert np.array_equal(b.label, a.label[::-1, ::-1]), method


def test_a_camera_hanging_upside_down_labels_as_well_as_upright(scenes):
    """Rendered with the camera rolled by 180 deg (its depth sensor's invalid band
    stays on its own left), labelled with ``upside_down``: as good as the same
    scenes seen upright; taken as upright, the frames show no ground."""
    hanging = replace(D435, mounted_roll=180)
    upright, turned = _miou(scenes[False], D435), _miou(scenes[True], hanging)
    assert turned > 0.9 and turned > upright - 0.02
    assert _miou(scenes[True], D435) < 0.6
    for f in scenes[True]:  # (no wrong plane labels more than a sliver: the 3-D fit's must explain a tenth of the lower view)
        r = generate_label(f["rgb"], f["depth_mm"], params_for_mode("default"), D435, default_geometry(D435))
        sliver = (r.label == 1).mean() < NO_GROUND_SHARE and (r.label == 2).mean() < NO_GROUND_SHARE
        assert not r.ok or abs(r.camera_pose["roll_deg"]) > 170 or sliver, r.camera_pose
    assert not np.array_equal(scenes[True][0]["depth_mm"], scenes[False][0]["depth_mm"][::-1, ::-1])  # (rendered, not turned)
    record = scenes[True][0]["record"]
    assert abs(record["camera"]["roll_deg"]) > 170 and abs(record["visible_ground"]["roll_deg"]) > 170


def test_upright_camera_and_turned_geometry():
    cam = CameraModel(fx=500.0, width=640, height=480, cx=300.0, cy=250.0, mounted_roll=180)
    assert cam.upright().principal_point == (339.0, 229.0) and not cam.upright().upside_down
    assert replace(cam.upright(), mounted_roll=180).upright() == replace(cam, mounted_roll=0)
    centred = CameraModel(fx=500.0, width=640, height=480, mounted_roll=180)
    assert centred.upright().principal_point == centred.principal_point
    g = FrameGeometry(100, 200, 10, 90, 20, 150, 40, 65)
    assert g.turned().turned() == g and (g.turned().row_start, g.turned().col_stop) == (10, 180)
    with pytest.raises(ValueError, match="mounted_roll"):
        CameraModel(mounted_roll=45)
    with pytest.raises(ValueError, match="upside_down"):  # (a camera file of before quarter turns)
        CameraModel.from_dict({"upside_down": "yes"})
    assert CameraModel.from_dict({"upside_down": True}).mounted_roll == 180


def test_wrong_frames_are_named_before_turning():
    hanging = replace(D435, mounted_roll=180)
    with pytest.raises(FrameError, match="848x480"):
        generate_label(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640), np.uint16), params_for_mode("default"),
                       hanging, default_geometry(hanging))
    with pytest.raises(FrameError, match="uint16"):
        generate_label(np.zeros((480, 848, 3), np.uint8), np.zeros((480, 848), np.float32), params_for_mode("default"),
                       hanging, default_geometry(hanging))


def test_synth_label_evaluate_and_info_of_an_upside_down_camera(tmp_path, capsys):
    data, out = tmp_path / "hanging", tmp_path / "labels"
    assert main(["synth", "--n", "3", "--out", str(data), "--camera", "d435", "--mount", "wheelchair", "--upside-down", "--quiet"]) == 0
    camera, _ = read_camera_file(data / "camera.json")
    assert camera.upside_down
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    assert read_camera_file(out / "camera.json")[0].upside_down  # (it travels with the labels)
    record = json.loads((out / "label" / "synth00000.json").read_text())
    assert record["status"] == "ok" and abs(record["camera"]["roll_deg"]) > 170
    assert main(["evaluate", str(out), str(data), "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["mean"]["iou"] > 0.85
    capsys.readouterr()
    assert main(["info", str(data), "--camera", "d435"]) == 0  # (the camera file overridden: taken as upright)
    text = capsys.readouterr().out
    assert "turned by 180 deg, this frame shows the ground" in text and "--upside-down" in text
    assert "label, on five frames" in text.split("turned by 180 deg, this frame")[1]  # (and what label finds on five)
    assert "3 of the 3 frames looked at show their ground turned by 180 deg: the camera is taken as mounted upside down" in text
    assert main(["info", str(data)]) == 0
    text = capsys.readouterr().out
    assert "mounted upside down" in text and "rolled 1" in text and "turned by 180 deg, this frame" not in text


def test_a_bag_of_an_upside_down_camera(tmp_path):
    """``label BAG --upside-down`` (a stream: the bag's camera_info, frames read one
    by one) gives the labels of the upright frames turned back."""
    from helpers import scene_frame, write_bag

    frames = [scene_frame(k)[:2] for k in range(2)]
    hanging = write_bag(tmp_path / "hanging.bag", [(rgb[::-1, ::-1].copy(), d[::-1, ::-1].copy(), 10**9 + k * 33_000_000)
                                                    for k, (rgb, d) in enumerate(frames)], kind="ros1")
    upright = write_bag(tmp_path / "upright.bag", [(rgb, d, 10**9 + k * 33_000_000) for k, (rgb, d) in enumerate(frames)], kind="ros1")
    h, w = frames[0][1].shape  # (the bag's principal point is (w/2, h/2): turned, (w-1-w/2, h-1-h/2))
    assert main(["label", str(hanging), "--out", str(tmp_path / "a"), "--upside-down", "--quiet"]) == 0
    assert main(["label", str(upright), "--out", str(tmp_path / "b"), "--cx", str(w - 1 - w / 2), "--cy", str(h - 1 - h / 2), "--quiet"]) == 0
    for k in range(2):
        a, b = (read_label(tmp_path / x / "label" / f"frame{k:06d}.png") for x in ("a", "b"))
        assert (a == 1).mean() > 0.3 and np.array_equal(a, b[::-1, ::-1])
    # not said: its frames show their ground only turned, and it is taken as upside down
    assert main(["label", str(hanging), "--out", str(tmp_path / "found"), "--quiet"]) == 0
    for k in range(2):
        name = f"frame{k:06d}.png"
        assert np.array_equal(read_label(tmp_path / "found" / "label" / name), read_label(tmp_path / "a" / "label" / name))


def test_a_bag_of_a_camera_on_its_side(tmp_path):
    """``label BAG --mounted-roll 90`` on frames an upright camera's turned a quarter
    anticlockwise (what a camera on its right side records; the bag's camera_info is
    of those frames): the labels of the upright frames, with the principal point
    turned alike, turned; not said, it is found on its side."""
    from helpers import scene_frame, write_bag

    frames = [scene_frame(k)[:2] for k in range(2)]
    side = write_bag(tmp_path / "side.bag", [(turned(rgb, -90), turned(d, -90), 10**9 + k * 33_000_000)
                                              for k, (rgb, d) in enumerate(frames)], kind="ros1")
    upright = write_bag(tmp_path / "upright.bag", [(rgb, d, 10**9 + k * 33_000_000) for k, (rgb, d) in enumerate(frames)], kind="ros1")
    h, w = frames[0][1].shape  # (the side bag's principal point (h/2, w/2) of its w-tall frames: upright, (w-1-w/2, h/2))
    assert main(["label", str(side), "--out", str(tmp_path / "a"), "--mounted-roll", "90", "--quiet"]) == 0
    assert main(["label", str(upright), "--out", str(tmp_path / "b"), "--cx", str(w - 1 - w / 2), "--quiet"]) == 0
    assert main(["label", str(side), "--out", str(tmp_path / "found"), "--quiet"]) == 0
    assert read_camera_file(tmp_path / "found" / "camera.json")[0].mounted_roll == 90
    for k in range(2):
        name = f"frame{k:06d}.png"
        a, b, found = (read_label(tmp_path / x / "label" / name) for x in ("a", "b", "found"))
        assert (a == 1).mean() > 0.3 and np.array_equal(a, turned(b, -90)) and np.array_equal(found, a)


def test_label_finds_a_camera_mounted_upside_down_where_nothing_says_which_way_up(tmp_path, capsys):
    """A preset says nothing of how the camera is mounted: label looks at five frames
    both ways up, and takes a camera whose frames show their ground only turned by
    180 deg as hanging upside down (on 24 sets of five synthetic frames, six cameras
    on four mountings, every one; of the same sets upright, and of GMRPD's five real
    frames, none).  --upright keeps it upright; an upright camera is not turned."""
    data = tmp_path / "hanging"
    assert main(["synth", "--n", "5", "--out", str(data), "--camera", "d435", "--mount", "robot", "--upside-down", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["label", str(data), "--out", str(tmp_path / "found"), "--camera", "d435", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "show their ground turned by 180 deg: the camera is taken as mounted upside down" in said
    assert read_camera_file(tmp_path / "found" / "camera.json")[0].upside_down
    assert main(["evaluate", str(tmp_path / "found"), str(data), "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["mean"]["iou"] > 0.85
    main(["label", str(data), "--out", str(tmp_path / "upright"), "--camera", "d435", "--upright", "--quiet"])
    assert "orientation" not in capsys.readouterr().out and not read_camera_file(tmp_path / "upright" / "camera.json")[0].upside_down
    upright = tmp_path / "upright-data"
    assert main(["synth", "--n", "5", "--out", str(upright), "--camera", "d435", "--mount", "robot", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["label", str(upright), "--out", str(tmp_path / "kept"), "--camera", "d435", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "orientation" not in said and "180 deg" not in said and not read_camera_file(tmp_path / "kept" / "camera.json")[0].upside_down


def test_networks_see_an_upside_down_camera_upright(scenes, tmp_path):
    """Training data, predictions and the ONNX engine turn an upside-down camera's
    frames upright (so a network trained on upright cameras serves it), and the
    predicted labels lie on the frames as recorded."""
    torch = pytest.importorskip("torch")
    from drivable.nets.checkpoint import checkpoint_meta, frame_inputs
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.data import RGBDSegmentationDataset
    from drivable.nets.models import build_model
    from drivable.nets.predict import predict_label

    frame = scenes[False][2]
    rgb, depth = frame["rgb"], frame["depth_mm"]
    cx, cy = D435.principal_point
    hanging = replace(D435, cx=D435.width - 1 - cx, cy=D435.height - 1 - cy, mounted_roll=180)
    g = default_geometry(D435)
    config = TrainConfig(model="fastrgbd", width=0.25, data=DataConfig(size=(96, 160)))
    a = frame_inputs(rgb, depth, size=(96, 160), depth_input="metric", camera=D435, geometry=g)
    b = frame_inputs(rgb[::-1, ::-1].copy(), depth[::-1, ::-1].copy(), size=(96, 160), depth_input="metric", camera=hanging, geometry=g)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    torch.manual_seed(0)
    model = build_model("fastrgbd", width=0.25).eval()
    meta = checkpoint_meta(config, D435, g)
    upright = predict_label(model, meta, rgb, depth, D435, g)
    turned = predict_label(model, meta, rgb[::-1, ::-1].copy(), depth[::-1, ::-1].copy(), hanging, g)
    assert len(np.unique(upright)) > 1 and np.array_equal(turned, upright[::-1, ::-1])
    if importlib.util.find_spec("onnxruntime") is not None:  # (the robot's engine alike)
        from drivable.nets.checkpoint import save_checkpoint
        from drivable.nets.predict import export_onnx
        from drivable.runtime import OnnxEngine

        save_checkpoint(tmp_path / "m.pt", {**meta, "state_dict": model.state_dict()})
        export_onnx(tmp_path / "m.pt", tmp_path / "m.onnx")
        a, _ = OnnxEngine(tmp_path / "m.onnx", D435, g)(rgb, depth)
        b, _ = OnnxEngine(tmp_path / "m.onnx", hanging, g)(rgb[::-1, ::-1].copy(), depth[::-1, ::-1].copy())
        assert np.mean(a == upright) > 0.99 and np.array_equal(b, a[::-1, ::-1])
    data, labels = tmp_path / "hanging", tmp_path / "labels"  # (what trains on labels of a hanging camera sees them upright)
    assert main(["synth", "--n", "1", "--out", str(data), "--camera", "d435", "--mount", "wheelchair", "--upside-down", "--quiet"]) == 0
    assert main(["label", str(data), "--out", str(labels), "--quiet"]) == 0
    camera, geometry = read_camera_file(labels / "camera.json")
    item = RGBDSegmentationDataset(data, labels, config=replace(config.data, augment=False), geometry=geometry, camera=camera)[0]
    written = read_label(labels / "label" / "synth00000.png")
    import cv2

    expected = cv2.resize(written[::-1, ::-1], (160, 96), interpolation=cv2.INTER_NEAREST)
    assert np.mean(item[2].numpy() == expected) > 0.98 and (expected == 1).mean() > 0.2


@pytest.mark.parametrize("roll", [90, 270])
def test_a_frame_of_a_camera_on_its_side_gives_the_upright_labels_turned(scenes, roll):
    """An upright frame turned a quarter the other way is what a camera on its side
    records (a portrait sensor here): with the camera and crop turned alike (the
    principal point off the centre, fx and fy unequal), it is labelled exactly as
    the upright frame, every map and box turned, the roll as mounted."""
    frame = scenes[False][1]
    camera = replace(D435, cx=430.0, cy=236.0, fy=D435.fx * 1.01)
    g = default_geometry(camera)
    side = replace(replace(camera, mounted_roll=360 - roll).upright(), mounted_roll=roll)  # (its frames turned upright: camera's)
    side_geometry = g.turned(360 - roll)
    assert side.upright() == camera and side_geometry.turned(roll) == g and (side.width, side.height) == (480, 848)
    rgb, depth = (turned(frame[k], -roll) for k in ("rgb", "depth_mm"))
    upright = generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default"), camera, g)
    result = generate_label(rgb, depth, params_for_mode("default"), side, side_geometry)
    assert upright.ok and result.ok and upright.anomalies and result.label.shape == upright.label.shape[::-1]
    for name in ("label", "height_mm", "drivable", "anomaly_region", "rgb_anomaly", "fused", "boundary", "markings"):
        assert np.array_equal(getattr(result, name), turned(getattr(upright, name), -roll), equal_nan=True), name
    boxes = sorted(tuple(r["bbox_xywh"]) for r in result.anomalies)
    assert boxes == sorted(tuple(turned_box(r["bbox_xywh"], upright.label.shape, -roll)) for r in upright.anomalies)
    assert result.camera_pose["height_m"] == upright.camera_pose["height_m"]
    expected_roll = (upright.camera_pose["roll_deg"] + roll + 180.0) % 360.0 - 180.0
    assert result.camera_pose["roll_deg"] == pytest.approx(expected_roll, abs=1e-9)
    a = label_baseline("evd", frame["rgb"], frame["depth_mm"], camera, g)  # (the paper's baselines alike)
    assert np.array_equal(label_baseline("evd", rgb, depth, side, side_geometry).label, turned(a.label, -roll))


def test_a_camera_on_its_side_labels_as_well_as_upright_and_is_found(scenes):
    """Rendered with the D435 rolled by 90 and by 270 deg (on its right and its left
    side: the ground at the right, at the left of its frames), labelled with
    ``mounted_roll``: as good as upright scenes.  Taken as upright, the 3-D ground fit
    finds a ground rolled by a quarter (and labels its anomalies poorly, the rows not
    being up); judged on its frames, the camera is found on its side."""
    ranges = ranges_for(D435, "wheelchair")
    upright = _miou(scenes[False], D435)
    for roll in (90, 270):
        camera = replace(D435, mounted_roll=roll)
        config = SynthConfig(camera=camera, ranges=ranges)
        frames = [render_frame(sample_scene(seed, ranges, camera, default_geometry(camera)), config) for seed in range(4)]
        assert frames[0]["rgb"].shape == (480, 848, 3)
        assert abs(frames[0]["record"]["visible_ground"]["roll_deg"] - (roll if roll < 180 else roll - 360)) < 10
        side = _miou(frames, camera)
        assert side > 0.9 and side > upright - 0.03, roll
        assert _miou(frames, D435) < side - 0.1
        for f in frames:
            r = generate_label(f["rgb"], f["depth_mm"], params_for_mode("default"), D435, default_geometry(D435))
            assert not r.ok or abs(abs(r.camera_pose["roll_deg"]) - 90) < 45, r.camera_pose
        vote = judge_orientation([(f["rgb"], f["depth_mm"]) for f in frames], D435, default_geometry(D435))
        assert vote.turn == roll and vote.only[roll] >= 3, vote


def test_turned_geometry_and_cameras_of_quarter_turns():
    g = FrameGeometry(100, 200, 10, 90, 20, 150, 40, 65)
    for roll in (90, 180, 270):
        back = g.turned(roll).turned((360 - roll) % 360)
        assert back == g, roll
    assert g.turned(90).full_shape == (200, 100) and g.turned(90).proc_shape == (65, 40)
    cam = CameraModel(fx=500.0, fy=520.0, width=640, height=480, cx=300.0, cy=250.0)
    for roll in (90, 180, 270):
        up = replace(cam, mounted_roll=roll).upright()
        assert replace(replace(up, mounted_roll=(360 - roll) % 360).upright(), mounted_roll=0) == cam, roll
    centred = CameraModel(fx=500.0, width=640, height=480, mounted_roll=90).upright()
    assert centred.cx is None and centred.cy is None and (centred.width, centred.height) == (480, 640)


def test_synth_label_info_of_a_camera_on_its_side(tmp_path, capsys):
    """``synth --mounted-roll 270``, then ``label`` without a flag: its frames show
    their ground only turned by 270 deg, the camera is taken as on its left side, it
    travels with the labels, and they score as an upright camera's; ``info`` taking
    it as upright names the flag."""
    data, out = tmp_path / "side", tmp_path / "labels"
    assert main(["synth", "--n", "3", "--out", str(data), "--camera", "d435", "--mount", "robot", "--mounted-roll", "-90", "--quiet"]) == 0
    assert read_camera_file(data / "camera.json")[0].mounted_roll == 270
    capsys.readouterr()
    assert main(["label", str(data), "--out", str(out), "--camera", "d435", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "3 of the 3 frames looked at show their ground turned by 270 deg: the camera is taken as mounted on its left side" in said
    assert read_camera_file(out / "camera.json")[0].mounted_roll == 270
    record = json.loads((out / "label" / "synth00000.json").read_text())
    assert record["status"] == "ok" and abs(record["camera"]["roll_deg"] + 90) < 10
    assert main(["evaluate", str(out), str(data), "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["mean"]["iou"] > 0.85
    capsys.readouterr()
    assert main(["info", str(data), "--camera", "d435"]) == 0
    text = capsys.readouterr().out
    assert "turned by 270 deg, this frame shows the ground" in text and "--mounted-roll 270" in text
    assert "ground found as taken" in text and "seen from the height the frame turned shows" in text  # (the range: the true ground's)
    assert main(["info", str(data)]) == 0
    assert "mounted on its left side (rolled 270 deg)" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["label", str(data), "--out", str(tmp_path / "x"), "--mounted-roll", "45"])


def test_networks_see_a_camera_on_its_side_upright(scenes, tmp_path):
    """A camera on its side's frame (an upright frame turned a quarter, its camera
    and crop alike) gives a network the upright frame's inputs, and its prediction
    comes back turned onto the frame as recorded, through PyTorch and the ONNX engine."""
    pytest.importorskip("torch")
    from drivable.nets.checkpoint import checkpoint_meta, frame_inputs
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.models import build_model
    from drivable.nets.predict import predict_label
    import torch

    frame = scenes[False][2]
    rgb, depth = frame["rgb"], frame["depth_mm"]
    g = default_geometry(D435)
    side, side_geometry = replace(replace(D435, mounted_roll=270).upright(), mounted_roll=90), g.turned(270)
    side_rgb, side_depth = turned(rgb, -90), turned(depth, -90)
    a = frame_inputs(rgb, depth, size=(96, 160), depth_input="disparity", camera=D435, geometry=g)
    b = frame_inputs(side_rgb, side_depth, size=(96, 160), depth_input="disparity", camera=side, geometry=side_geometry)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    torch.manual_seed(0)
    model = build_model("fastrgbd", width=0.25).eval()
    meta = checkpoint_meta(TrainConfig(model="fastrgbd", width=0.25, data=DataConfig(size=(96, 160))), D435, g)
    upright = predict_label(model, meta, rgb, depth, D435, g)
    on_side = predict_label(model, meta, side_rgb, side_depth, side, side_geometry)
    assert len(np.unique(upright)) > 1 and np.array_equal(on_side, turned(upright, -90))
    if importlib.util.find_spec("onnxruntime") is not None:
        from drivable.nets.checkpoint import save_checkpoint
        from drivable.nets.predict import export_onnx
        from drivable.runtime import OnnxEngine

        save_checkpoint(tmp_path / "m.pt", {**meta, "state_dict": model.state_dict()})
        export_onnx(tmp_path / "m.pt", tmp_path / "m.onnx")
        x, _ = OnnxEngine(tmp_path / "m.onnx", D435, g)(rgb, depth)
        y, _ = OnnxEngine(tmp_path / "m.onnx", side, side_geometry)(side_rgb, side_depth)
        assert y.shape == side_geometry.proc_shape and np.array_equal(y, turned(x, -90))


def test_the_vote_counts_a_frame_for_the_turn_whose_ground_dominates(capsys):
    """A frame counts for the turn that shows its ground where every other turn shows
    under half as much (a wall beside the camera, seen turned, is far smaller than
    the ground before it); the camera is taken as turned where three of five frames
    (and none as taken) count for that turn, and a split vote warns, naming the flag."""
    from drivable.cli import _judged
    from drivable.cameras import CameraChoice
    from drivable.orientation import FrameJudgement, OrientationVote

    assert FrameJudgement({0: 0.08, 180: 0.0, 90: 0.55, 270: 0.0}, {}).only == 90  # (a wall as taken, the ground on a side)
    assert FrameJudgement({0: 0.30, 180: 0.40, 90: 0.0, 270: 0.0}, {}).only is None  # (a floor and a ceiling alike)
    assert FrameJudgement({0: 0.03, 180: 0.0, 90: 0.0, 270: 0.0}, {}).only is None  # (too little to judge by)
    assert FrameJudgement({0: 0.005, 180: 0.0, 90: 0.0, 270: 0.0}, {}).shown is False
    vote = OrientationVote()
    for shares in ({0: 0.0, 180: 0.0, 90: 0.5, 270: 0.0},) * 3 + ({0: 0.0, 180: 0.0, 90: 0.0, 270: 0.0},) * 2:
        vote = vote.counted(FrameJudgement(shares, {}))
    assert (vote.frames, vote.shown, vote.turn) == (5, 3, 90)
    assert OrientationVote(5, {90: 3, 0: 1}, 5).turn == 0 and OrientationVote(5, {180: 2, 90: 1}, 5).turn == 0
    choice = CameraChoice(D435, default_geometry(D435), "the d435 preset")
    turned = _judged(OrientationVote(5, {90: 3}, 4), choice)
    assert turned.camera.mounted_roll == 90 and "mounted on its right side" in turned.source
    assert "3 of the 5 frames looked at show their ground turned by 90 deg (1 shows none any way)" in capsys.readouterr().out
    assert _judged(OrientationVote(5, {270: 3, 0: 1}, 5), choice) is choice
    said = capsys.readouterr().out
    assert "warning: 3 of the 5 frames looked at show their ground turned by 270 deg, 1 as taken" in said
    assert "label with --mounted-roll 270" in said


def test_a_network_for_a_camera_on_its_side_sees_its_frames_taller_than_wide(tmp_path):
    """``train`` without ``--size``: the default input size, turned to the shape of
    the frames once upright (320x240 for a D435 on its side, 240x320 upright and
    upside down); ``--size`` is kept as given."""
    import argparse

    from drivable.cameras import write_camera_json
    from drivable.cli import _input_size

    sizes = {}
    for roll in (0, 90, 180, 270):
        labels = tmp_path / f"labels{roll}"
        labels.mkdir()
        camera = replace(D435, mounted_roll=roll)
        write_camera_json(labels, camera, default_geometry(camera))
        sizes[roll] = _input_size(argparse.Namespace(size=None, data_dir=tmp_path / "none"), labels)
    assert sizes == {0: (240, 320), 90: (320, 240), 180: (240, 320), 270: (320, 240)}
    assert _input_size(argparse.Namespace(size=[64, 96], data_dir=tmp_path), tmp_path / "labels90") == (64, 96)


def test_gmrpds_real_frames_turned_are_judged_as_the_camera_would_be_mounted(real_frames):
    """GMRPD's five real frames turned as its D415 would record them hanging or on
    either side (the camera and its crop turned alike): judged so, every frame
    counted for that turn; the frames as recorded are judged upright."""
    from drivable.geometry import D415, GMRPD_GEOMETRY

    frames = [(f["rgb"], f["depth"]) for f in real_frames.values()]
    assert judge_orientation(frames, D415, GMRPD_GEOMETRY).only == {0: 5}
    for roll in (90, 180, 270):
        back = (360 - roll) % 360  # (the camera whose frames, turned upright by `roll`, are GMRPD's)
        taken = replace(replace(D415, mounted_roll=back).upright(), mounted_roll=0)
        vote = judge_orientation([(turned(rgb, -roll), turned(d, -roll)) for rgb, d in frames], taken, GMRPD_GEOMETRY.turned(back))
        assert vote.turn == roll and vote.only == {roll: 5}, (roll, vote)
