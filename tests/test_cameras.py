"""Any camera, any mounting: camera files, frame sizes, the ground finder, the
camera's travel through label, train, predict and export."""

import json

import numpy as np
import pytest

from drivable import generate_label, params_for_mode
from drivable.cameras import CAMERAS, parse_depth_noise, read_camera_file, resolve_camera
from drivable.cli import main
from drivable.dataset import DatasetError, read_label, write_png
from drivable.geometry import (
    D415,
    GMRPD_GEOMETRY,
    UNKNOWN_SENSOR_NOISE,
    CameraModel,
    CameraPose,
    DepthNoise,
    default_geometry,
    disparity_camera,
    whole_frame_geometry,
)
from drivable.synth.boxes import Box, render_boxes

KINECT = CameraModel(fx=525.0, width=640, height=480, baseline_mm=None, noise=UNKNOWN_SENSOR_NOISE, name="kinect-like")
ROAD = CameraModel(fx=721.5, width=1242, height=375, baseline_mm=None, noise=DepthNoise("lidar", offset_mm=20.0),
                   max_depth_mm=65535.0, name="road")

ROS_YAML = """\
image_width: 640
image_height: 480
camera_name: kinect_rgb
camera_matrix:
  rows: 3
  cols: 3
  data: [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [525.0, 0.0, 319.5, -39.375, 0.0, 525.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
"""

REALSENSE_INFO = """\
header:
  frame_id: camera_color_optical_frame
height: 480
width: 848
distortion_model: plumb_bob
d: [0.0, 0.0, 0.0, 0.0, 0.0]
k: [430.0, 0.0, 424.5, 0.0, 431.0, 240.5, 0.0, 0.0, 1.0]
r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
p: [430.0, 0.0, 424.5, 0.0, 0.0, 431.0, 240.5, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def write_frame(root, name, camera, pose, boxes=(), scale_mm=1.0):
    scene = render_boxes(pose, boxes, camera=camera)
    write_png(root / "rgb" / name, scene["rgb"], rgb=True)
    raw = np.round(scene["depth_mm"].astype(np.float64) / scale_mm).clip(0, 65535).astype(np.uint16)
    write_png(root / "depth_u16" / name, raw)
    label = np.where(scene["object_id"] > 0, 2, np.where(scene["hit_ground"], 1, 0)).astype(np.uint8)
    write_png(root / "label" / name, label)
    return scene


def test_camera_files_of_both_formats(tmp_path):
    (tmp_path / "ros.yaml").write_text(ROS_YAML)
    cam, geometry = read_camera_file(tmp_path / "ros.yaml")
    assert (cam.fx, cam.fy_px, cam.principal_point, cam.width, cam.height) == (525.0, 525.0, (319.5, 239.5), 640, 480)
    assert cam.baseline_mm == pytest.approx(75.0) and geometry is None  # from P's Tx = -fx B
    (tmp_path / "rs.yaml").write_text(REALSENSE_INFO)
    cam, _ = read_camera_file(tmp_path / "rs.yaml")
    assert (cam.fx, cam.fy_px, cam.width) == (430.0, 431.0, 848)
    assert cam.baseline_mm is None and cam.noise == UNKNOWN_SENSOR_NOISE  # a depth camera known by intrinsics only
    (tmp_path / "flat.json").write_text(json.dumps({"fx": 600.0, "width": 640, "height": 480, "depth_scale_mm": 0.2}))
    cam, _ = read_camera_file(tmp_path / "flat.json")
    assert cam.depth_scale_mm == 0.2 and cam.baseline_mm is None
    # the project's own camera.json round-trips camera and geometry
    main_out = tmp_path / "out"
    from drivable.cameras import write_camera_json

    write_camera_json(main_out, CAMERAS["d435"], default_geometry(CAMERAS["d435"]))
    cam, geometry = read_camera_file(main_out / "camera.json")
    assert cam == CAMERAS["d435"] and geometry == default_geometry(CAMERAS["d435"])
    for bad, message in (("[1, 2]", "mapping"), ("fx: [", "unreadable"), ("image_width: 3", "camera_info")):
        (tmp_path / "bad.yaml").write_text(bad)
        with pytest.raises(DatasetError, match=message):
            read_camera_file(tmp_path / "bad.yaml")


def test_resolution_order_and_geometry():
    assert resolve_camera(None, frame_size=(1280, 720)).geometry == GMRPD_GEOMETRY  # GMRPD keeps its crop
    choice = resolve_camera(None, overrides={"fx": 525.0}, frame_size=(640, 480))
    assert choice.camera.baseline_mm is None and choice.camera.noise == UNKNOWN_SENSOR_NOISE
    assert choice.geometry.proc_shape == (480, 640) and choice.geometry.crop_shape == (480, 640)
    assert resolve_camera(None, frame_size=(640, 480)).warning  # no camera for foreign frames: said
    assert whole_frame_geometry(1242, 375).proc_shape == (193, 640)
    assert resolve_camera(None, camera_arg="d435", crop=(0, 400, 0, 848)).geometry.crop_shape == (400, 848)
    assert parse_depth_noise("stereo:0.2").disparity_px == 0.2
    with pytest.raises(ValueError):
        parse_depth_noise("sonar:3")


def test_the_virtual_disparity_is_the_same_for_every_camera():
    """Eq. 5 in processing pixels: the ground line's slope is b s cos(theta) / h for every camera."""
    pose = CameraPose(0.4, 8.0)
    slopes = []
    for cam in (D415, KINECT, CAMERAS["d435"], ROAD):
        geometry = default_geometry(cam)
        view = disparity_camera(cam, geometry)
        assert view.fb / (cam.fx / geometry.scale[1]) == pytest.approx(55.0871 * 1.4375)
        result = generate_label(*(lambda s: (s["rgb"], s["depth_mm"]))(render_boxes(pose, camera=cam)), params_for_mode("default"), cam, geometry)
        slopes.append(result.plane.b)
    assert np.allclose(slopes, slopes[0], rtol=0.03)


POSES = [
    CameraPose(0.2, 0.0),
    CameraPose(0.35, 10.0, 10.0),
    CameraPose(0.45, 12.0, -10.0),
    CameraPose(1.2, 30.0, 5.0),
    CameraPose(2.0, 40.0, -8.0),
]


@pytest.mark.parametrize("camera", [KINECT, CAMERAS["d435"], ROAD], ids=lambda c: c.name)
@pytest.mark.parametrize("pose", POSES, ids=str)
def test_the_ground_is_found_for_any_camera_and_mounting(camera, pose):
    near = 1.5 + 1.5 * pose.height_m
    scene = render_boxes(pose, (Box(0.0, near, 0.3, 0.3, 0.15),), camera=camera)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default"), camera, default_geometry(camera))
    assert result.ok, result.message
    p = result.camera_pose
    assert p["height_m"] == pytest.approx(pose.height_m, abs=0.02)
    assert p["pitch_deg"] == pytest.approx(pose.pitch_deg, abs=0.5)
    assert p["roll_deg"] == pytest.approx(pose.roll_deg, abs=0.5)
    # strong roll defeats the v-disparity line: the 3-D plane fit takes over, and says so
    assert result.ground_method == ("plane-fit-3d" if abs(pose.roll_deg) >= 10 else "v-disparity")
    assert result.summary()["ground_method"] == result.ground_method


def test_a_640x480_and_a_1242x375_frame_labelled_from_the_command(tmp_path, capsys):
    for name, camera, pose, box_z, flags in (
        ("kinect", KINECT, CameraPose(0.5, 10.0, 2.0), 4.0, ["--fx", "525"]),
        ("road", ROAD, CameraPose(1.65, 3.0), 9.0, ["--focal", "721.5", "--depth-noise", "lidar:20"]),
    ):
        data = tmp_path / name
        write_frame(data, "f.png", camera, pose, (Box(0.3, box_z, 0.4, 0.4, 0.3),))
        out = tmp_path / f"out-{name}"
        assert main(["label", str(data), "--out", str(out), "--quiet", "--full-size", *flags]) == 0
        geometry = default_geometry(camera)
        assert read_label(out / "label" / "f.png").shape == geometry.proc_shape
        assert read_label(out / "label_full" / "f.png").shape == (camera.height, camera.width)
        record = json.loads((out / "label" / "f.json").read_text())
        assert record["camera"]["height_m"] == pytest.approx(pose.height_m, rel=0.02)
        assert [a["class"] for a in record["anomalies"]] == ["large"]
        recorded = json.loads((out / "camera.json").read_text())
        assert recorded["camera"]["fx"] == camera.fx and recorded["geometry"]["proc_height"] == geometry.proc_height
        assert main(["evaluate", str(out), str(data)]) == 0  # the labels' own geometry is used
    capsys.readouterr()


def test_depth_units_and_a_folder_camera_are_picked_up(tmp_path, capsys):
    data = tmp_path / "tum"
    write_frame(data, "f.png", KINECT, CameraPose(0.6, 12.0), (Box(0.0, 2.5, 0.3, 0.3, 0.2),), scale_mm=0.2)
    (data / "camera.yaml").write_text(ROS_YAML)
    assert main(["label", str(data), "--out", str(tmp_path / "wrong"), "--quiet", "--depth-scale", "1"]) == 0
    wrong = json.loads((tmp_path / "wrong" / "label" / "f.json").read_text())["camera"]
    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet", "--depth-scale", "0.2"]) == 0
    record = json.loads((tmp_path / "out" / "label" / "f.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(0.6, abs=0.01)  # 5000 units per metre read as mm
    assert wrong.get("height_m", 0) == pytest.approx(3.0, abs=0.1)  # the same frame read in mm: 5 times too high
    out = capsys.readouterr().out
    assert "camera.yaml" in out


def test_a_folder_cameras_lens_distortion_is_named_where_it_moves_the_image(tmp_path, capsys):
    data = tmp_path / "data"
    write_frame(data, "f.png", KINECT, CameraPose(0.6, 12.0), (Box(0.0, 2.5, 0.3, 0.3, 0.2),))
    (data / "camera.yaml").write_text(ROS_YAML)  # (all five coefficients 0: nothing to say)
    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "distortion" not in capsys.readouterr().err
    (data / "camera.yaml").write_text(ROS_YAML.replace("data: [0.0, 0.0, 0.0, 0.0, 0.0]", "data: [0.12, -0.25, 0.0, 0.0, 0.1]"))
    assert main(["label", str(data), "--out", str(tmp_path / "out2"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: camera.yaml: plumb_bob lens distortion moves the image border by up to" in err
    assert "frames in a folder are taken as rectified" in err
    assert main(["info", str(data)]) == 0
    assert "plumb_bob lens distortion" in capsys.readouterr().out
    (data / "camera.yaml").write_text(ROS_YAML.replace("plumb_bob", "equidistant").replace("0.0, 0.0, 0.0, 0.0, 0.0", "0.1, 0.0, 0.0, 0.0"))
    assert main(["label", str(data), "--out", str(tmp_path / "out3"), "--quiet"]) == 0
    assert "equidistant lens distortion is not undone" in capsys.readouterr().err


def test_frames_that_do_not_fit_the_camera_are_named(tmp_path, capsys):
    data = tmp_path / "data"
    write_frame(data, "small.png", KINECT, CameraPose(0.5, 8.0))
    (data / "camera.json").write_text(json.dumps({"fx": 600.0, "width": 1280, "height": 720}))
    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "small.png" in err and "640x480" in err and "1280x720" in err


def test_a_preset_takes_frames_of_its_other_modes():
    d435 = CAMERAS["d435"]
    half = resolve_camera(None, camera_arg="d435", frame_size=(424, 240))  # the same view, half the pixels
    assert (half.camera.width, half.camera.height) == (424, 240) and not half.warning
    assert half.camera.fx == pytest.approx(d435.fx * 0.5, rel=0.01) and half.camera.noise == d435.noise
    narrow = resolve_camera(None, camera_arg="d435", frame_size=(640, 480))  # cropped to 4:3: the height is kept
    assert narrow.camera.fx == pytest.approx(d435.fx) and narrow.camera.principal_point == (319.5, 239.5)
    assert "640x480" in narrow.warning and "--fx" in narrow.warning
    given = resolve_camera(None, camera_arg="d435", overrides={"fx": 384.0}, frame_size=(640, 480))
    assert given.camera.fx == 384.0 and given.camera.width == 640 and not given.warning
    assert resolve_camera(None, camera_arg="d435", frame_size=(848, 480)).camera == d435


@pytest.mark.parametrize("name, colour_deg", [("d435", 69.4), ("d455", 90.0)])
def test_a_realsense_preset_is_its_colour_cameras_view_with_its_depth_imagers_error(name, colour_deg):
    """Depth aligned to colour (realsense-ros' aligned_depth_to_color, rs.align) has the
    colour camera's focal length and the depth imager's error in millimetres; the
    ``-depth`` preset is the depth imager's own 87 deg view."""
    import math

    colour, depth = CAMERAS[name], CAMERAS[f"{name}-depth"]
    assert math.degrees(2 * math.atan(colour.width / 2 / colour.fx)) == pytest.approx(colour_deg)
    assert math.degrees(2 * math.atan(depth.width / 2 / depth.fx)) == pytest.approx(87.0)
    assert colour.noise.sigma_mm(1000.0, colour) == pytest.approx(depth.noise.sigma_mm(1000.0, depth))


def test_a_d435_preset_labels_its_640x480_frames(tmp_path, capsys):
    camera = CameraModel(fx=CAMERAS["d435"].fx, width=640, height=480, baseline_mm=50.0, name="d435-640")
    pose = CameraPose(0.4, 8.0, 1.0)
    data = tmp_path / "data"
    write_frame(data, "f.png", camera, pose, (Box(0.2, 2.0, 0.3, 0.3, 0.25),))
    out = tmp_path / "out"
    assert main(["label", str(data), "--out", str(out), "--quiet", "--camera", "d435"]) == 0
    record = json.loads((out / "label" / "f.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(0.4, rel=0.02)
    assert [a["class"] for a in record["anomalies"]] == ["large"]
    recorded = json.loads((out / "camera.json").read_text())["camera"]
    assert (recorded["width"], recorded["height"], recorded["name"]) == (640, 480, "d435")
    assert "taken as its view cropped" in capsys.readouterr().err


def test_a_non_d415_camera_through_train_predict_and_export(tmp_path, capsys):
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    from drivable.nets.checkpoint import camera_of, geometry_of, load_checkpoint

    data = tmp_path / "data"
    for k in range(4):
        write_frame(data, f"f{k}.png", KINECT, CameraPose(0.5 + 0.02 * k, 8.0), (Box(0.2 * k - 0.3, 2.5, 0.3, 0.3, 0.2),))
    (data / "camera.yaml").write_text(ROS_YAML)
    labels = tmp_path / "labels"
    assert main(["label", str(data), "--out", str(labels), "--quiet"]) == 0
    run = tmp_path / "run"
    args = ["train", str(data), "--labels", str(labels), "--out", str(run), "--model", "fastrgbd", "--width", "0.25",
            "--size", "48", "64", "--epochs", "1", "--quiet"]
    assert main(args) == 0
    _, meta = load_checkpoint(run / "best.pt")
    assert camera_of(meta).fx == 525.0 and camera_of(meta).width == 640 and meta["depth_input"] == "metric"
    assert geometry_of(meta).proc_shape == (480, 640)
    pred = tmp_path / "pred"
    assert main(["predict", str(data), "--checkpoint", str(run / "best.pt"), "--out", str(pred), "--quiet"]) == 0
    assert read_label(pred / "label" / "f0.png").shape == (480, 640)
    assert json.loads((pred / "camera.json").read_text())["camera"]["fx"] == 525.0
    # GMRPD-sized frames do not fit this network's camera: named, and the run exits 1
    other = tmp_path / "other"
    write_frame(other, "big.png", D415, CameraPose(0.35, 6.0))
    assert main(["predict", str(other), "--checkpoint", str(run / "best.pt"), "--out", str(tmp_path / "p2"), "--quiet",
                 "--camera", str(data / "camera.yaml")]) == 1
    assert "big.png" in capsys.readouterr().err
    onnx_path = tmp_path / "m.onnx"
    assert main(["export", str(run / "best.pt"), str(onnx_path)]) == 0
    import onnx

    props = {p.key: p.value for p in onnx.load(str(onnx_path)).metadata_props}
    assert json.loads(props["drivable.camera"])["fx"] == 525.0 and props["drivable.depth_input"] == "metric"
    del torch


def test_synthetic_frames_of_another_camera_carry_it_to_the_labels(tmp_path, capsys):
    data, out = tmp_path / "syn", tmp_path / "lab"
    assert main(["synth", "--n", "2", "--out", str(data), "--camera", "kinect", "--mount", "robot", "--quiet", "--seed", "4"]) == 0
    recorded = json.loads((data / "camera.json").read_text())
    assert recorded["camera"]["name"] == "kinect" and recorded["geometry"]["proc_height"] == 480
    scene = json.loads((data / "scene" / "synth00000.json").read_text())
    assert 0.2 <= scene["camera"]["height_m"] <= 0.3  # the robot's mount
    capsys.readouterr()
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0  # no camera flag needed
    assert f"camera: kinect ({data / 'camera.json'})" in capsys.readouterr().out
    record = json.loads((out / "label" / "synth00000.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(scene["camera"]["height_m"], abs=0.02)
    assert main(["evaluate", str(out), str(data)]) == 0
