"""Folders as other recorders write them: TUM RGB-D (colour and depth named by their
times, depth in 5000 units a metre) and Open3D (JPEG colour in color/, depth/, its
camera_intrinsic.json), labelled as they are, without renaming anything."""

import json

import cv2
import numpy as np
import pytest

from drivable.cameras import CAMERAS, TUM_RGBD, resolve_camera
from drivable.cli import main
from drivable.dataset import DatasetError, list_frames, pair_by_time, read_label, write_png
from drivable.geometry import CameraPose
from drivable.synth.boxes import Box, render_boxes

KINECT = CAMERAS["kinect"]
POSE = CameraPose(0.6, 12.0)
BOXES = (Box(0.0, 2.5, 0.3, 0.3, 0.2),)
T0 = 1305031102.175304
TUM_HEADER = "# {what}\n# file: 'rgbd_dataset_freiburg2_pioneer_360.bag'\n# timestamp filename\n"


def _scene(camera=KINECT, pose=POSE):
    scene = render_boxes(pose, BOXES, camera=camera)
    depth = scene["depth_mm"].copy()
    depth[depth > 13000] = 0  # (what 5000 units a metre can hold)
    return scene["rgb"], depth


def _tum_folder(root, colour_times, depth_times, rgb, depth_mm):
    """A folder as TUM RGB-D's archives unpack: rgb/TIME.png, depth/TIME.png (5000 a metre), rgb.txt, depth.txt."""
    lists = {"rgb": TUM_HEADER.format(what="color images"), "depth": TUM_HEADER.format(what="depth maps")}
    for t in colour_times:
        write_png(root / "rgb" / f"{t:.6f}.png", rgb, rgb=True)
        lists["rgb"] += f"{t:.6f} rgb/{t:.6f}.png\n"
    for t in depth_times:
        write_png(root / "depth" / f"{t:.6f}.png", depth_mm * np.uint16(5))
        lists["depth"] += f"{t:.6f} depth/{t:.6f}.png\n"
    for name, text in lists.items():
        (root / f"{name}.txt").write_text(text)


def test_float_depth_is_millimetres_whatever_the_cameras_depth_unit(tmp_path, capsys):
    """A TUM RGB-D folder whose depth was saved as float metres (``.npy``): read into
    millimetres, it is not scaled once more by the folder's 0.2 mm unit (nor by a
    --depth-scale), and labels as the same frame in millimetres does."""
    rgb, depth_mm = _scene()
    data = tmp_path / "tum-float"
    _tum_folder(data, [T0], [T0 + 0.011], rgb, depth_mm)
    (data / "depth" / f"{T0 + 0.011:.6f}.png").unlink()
    np.save(data / "depth" / f"{T0 + 0.011:.6f}.npy", np.where(depth_mm > 0, depth_mm / 1000.0, np.nan).astype(np.float32))
    gmrpd = tmp_path / "gmrpd"
    write_png(gmrpd / "rgb" / "f.png", rgb, rgb=True)
    write_png(gmrpd / "depth_u16" / "f.png", depth_mm)
    assert main(["label", str(gmrpd), "--out", str(tmp_path / "ref"), "--camera", "kinect", "--quiet"]) == 0
    reference = read_label(tmp_path / "ref" / "label" / "f.png")
    for extra, out in (([], "out"), (["--camera", "kinect", "--depth-scale", "0.5"], "scaled")):
        capsys.readouterr()
        assert main(["label", str(data), "--out", str(tmp_path / out), "--quiet", *extra]) == 0
        printed = capsys.readouterr().out
        assert "floating-point depth, which is read in millimetres" in printed and "does not apply" in printed, printed
        assert np.array_equal(read_label(tmp_path / out / "label" / f"{T0:.6f}.png"), reference)
        assert json.loads((tmp_path / out / "camera.json").read_text())["camera"]["depth_scale_mm"] == 1.0
    record = json.loads((tmp_path / "out" / "label" / f"{T0:.6f}.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(POSE.height_m, abs=0.01)
    # training on the folder's own (hand) labels takes the same unit
    from drivable.cameras import labels_camera

    assert labels_camera(data, "manual").camera.depth_scale_mm == 1.0


def test_pairing_by_time_is_tum_rgbds_nearest_first_one_to_one():
    def every_pair_nearest_first(a, b, most):
        pairs = sorted((abs(x - y), i, j) for i, x in enumerate(a) for j, y in enumerate(b) if abs(x - y) <= most)
        partner, taken = [-1] * len(a), set()
        for _, i, j in pairs:
            if partner[i] < 0 and j not in taken:
                partner[i] = j
                taken.add(j)
        return partner

    rng = np.random.default_rng(5)
    for _ in range(200):
        a, b = rng.uniform(0, 1, rng.integers(0, 25)), rng.uniform(0, 1, rng.integers(0, 25))
        assert pair_by_time(a, b, 0.05).tolist() == every_pair_nearest_first(a, b, 0.05)
    colour = T0 + np.arange(6) / 30.0  # a 30 fps colour stream, depth 11 ms later and one depth frame dropped
    depth = np.delete(colour + 0.011, 3)
    assert pair_by_time(colour, depth, 0.02).tolist() == [0, 1, 2, -1, 3, 4]


def test_a_tum_rgbd_folder_is_paired_by_time_and_read_in_its_units(tmp_path, capsys):
    rgb, depth_mm = _scene()
    colour_times = [T0, T0 + 0.0333, T0 + 0.0667, T0 + 0.5]  # the last has no depth within 20 ms
    depth_times = [T0 + 0.0112, T0 + 0.0441, T0 + 0.0779, T0 + 0.3]
    data = tmp_path / "rgbd_dataset_freiburg2_pioneer_360"
    _tum_folder(data, colour_times, depth_times, rgb, depth_mm)

    refs = list_frames(data)
    assert [r.name for r in refs] == [f"{t:.6f}.png" for t in colour_times]
    assert [r.depth.name if r.depth else None for r in refs] == [f"{t:.6f}.png" for t in depth_times[:3]] + [None]
    assert refs[1].stamp_ns == 1305031102208604000  # (to the nanosecond its name gives)
    assert "no depth image within 20 ms" in refs[3].unpaired and "the nearest: 200 ms" in refs[3].unpaired
    choice = resolve_camera(data)
    assert choice.camera == TUM_RGBD and "TUM RGB-D" in choice.source
    assert (TUM_RGBD.fx, TUM_RGBD.principal_point, TUM_RGBD.depth_scale_mm) == (525.0, (319.5, 239.5), 0.2)

    # the same frame in GMRPD's layout, in millimetres, labelled as the Kinect it is
    gmrpd = tmp_path / "gmrpd"
    write_png(gmrpd / "rgb" / "f.png", rgb, rgb=True)
    write_png(gmrpd / "depth_u16" / "f.png", depth_mm)
    assert main(["label", str(gmrpd), "--out", str(tmp_path / "ref"), "--camera", "kinect", "--quiet"]) == 0
    capsys.readouterr()

    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet"]) == 1  # one frame without depth
    captured = capsys.readouterr()
    assert "TUM RGB-D folder" in captured.out
    assert f"{colour_times[3]:.6f}.png" in captured.err and "within 20 ms" in captured.err
    reference = read_label(tmp_path / "ref" / "label" / "f.png")
    for t in colour_times[:3]:
        assert np.array_equal(read_label(tmp_path / "out" / "label" / f"{t:.6f}.png"), reference)
    record = json.loads((tmp_path / "out" / "label" / f"{T0:.6f}.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(POSE.height_m, abs=0.01)  # 5000 units a metre, read as such
    assert record["depth"].endswith(f"{depth_times[0]:.6f}.png")
    recorded = json.loads((tmp_path / "out" / "camera.json").read_text())["camera"]
    assert (recorded["fx"], recorded["depth_scale_mm"], recorded["name"]) == (525.0, 0.2, "tum-rgbd")

    # a preset given for the folder keeps the folder's units; --depth-scale overrides them
    assert main(["label", str(data), "--out", str(tmp_path / "preset"), "--camera", "kinect", "--quiet"]) == 1
    assert "5000 units a metre" in capsys.readouterr().out
    assert np.array_equal(read_label(tmp_path / "preset" / "label" / f"{T0:.6f}.png"), reference)

    # run takes the frames' times from their names
    assert main(["run", str(data), "--out", str(tmp_path / "run"), "--max-frames", "2", "--quiet"]) == 0
    stamps = sorted(json.loads(p.read_text())["stamp_ns"] for p in (tmp_path / "run" / "label").glob("*.json"))
    assert stamps == [1305031102175304000, 1305031102208604000]


def test_an_open3d_folder_with_jpeg_colour_and_its_intrinsics_file(tmp_path, capsys):
    camera = CAMERAS["d435"]
    pose = CameraPose(0.5, 10.0, 1.0)
    rgb, depth_mm = _scene(camera, pose)
    data = tmp_path / "open3d"
    (data / "color").mkdir(parents=True)
    ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
    (data / "color" / "000000.jpg").write_bytes(jpeg.tobytes())
    write_png(data / "depth" / "000000.png", depth_mm)
    cx, cy = camera.principal_point
    (data / "camera_intrinsic.json").write_text(json.dumps(
        {"width": camera.width, "height": camera.height, "intrinsic_matrix": [camera.fx, 0, 0, 0, camera.fx, 0, cx, cy, 1]}))
    png = tmp_path / "png"  # the same frame with lossless colour
    write_png(png / "rgb" / "000000.png", rgb, rgb=True)
    write_png(png / "depth_u16" / "000000.png", depth_mm)

    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "camera_intrinsic.json" in capsys.readouterr().out
    assert main(["label", str(png), "--out", str(tmp_path / "ref"), "--camera", str(data / "camera_intrinsic.json"), "--quiet"]) == 0
    label = read_label(tmp_path / "out" / "label" / "000000.png")
    reference = read_label(tmp_path / "ref" / "label" / "000000.png")
    assert (label == reference).mean() > 0.99  # (JPEG's noise in the colour evidence only)
    assert (label == 2).sum() > 0.9 * (reference == 2).sum() > 0
    record = json.loads((tmp_path / "out" / "label" / "000000.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(pose.height_m, abs=0.02)
    recorded = json.loads((tmp_path / "out" / "camera.json").read_text())["camera"]
    assert recorded["fx"] == pytest.approx(camera.fx) and recorded["width"] == camera.width


def test_folders_that_cannot_be_read_as_frames_say_why(tmp_path):
    both = tmp_path / "both"
    write_png(both / "rgb" / "a.png", np.zeros((4, 4, 3), np.uint8), rgb=True)
    (both / "rgb" / "a.jpg").write_bytes(b"")
    with pytest.raises(DatasetError, match="two images of frame a: a.jpg and a.png"):
        list_frames(both)
    nowhere = tmp_path / "nowhere"
    (nowhere / "images").mkdir(parents=True)
    with pytest.raises(DatasetError, match="no rgb/ folder .*color/ and depth/"):
        list_frames(nowhere)
    no_depth = tmp_path / "no-depth"
    write_png(no_depth / "color" / "a.png", np.zeros((4, 4, 3), np.uint8), rgb=True)
    assert "no depth_u16/ or depth/ folder beside color/" in list_frames(no_depth)[0].unpaired
    write_png(no_depth / "depth_u8" / "a.png", np.zeros((4, 4), np.uint8))  # (GMRPD's normalised depth alone: no distances)
    assert "depth_u8/ holds GMRPD's depth scaled frame by frame" in list_frames(no_depth)[0].unpaired
    counters = tmp_path / "counters"  # names that are not times are never paired by time
    write_png(counters / "rgb" / "000001.png", np.zeros((4, 4, 3), np.uint8), rgb=True)
    write_png(counters / "depth" / "1.png", np.zeros((4, 4), np.uint16))
    assert list_frames(counters)[0].unpaired == "no matching depth image depth/000001.png"


def test_depth_registered_on_a_coarser_grid_is_resampled_to_the_colours(tmp_path, capsys):
    from dataclasses import replace

    half = replace(KINECT, fx=KINECT.fx / 2, width=320, height=240)  # (the same view on half the pixels: centres aligned)
    rgb, depth_mm = _scene()
    _, coarse = _scene(half)
    for name, depth in (("full", depth_mm), ("coarse", coarse)):
        write_png(tmp_path / name / "rgb" / "f.png", rgb, rgb=True)
        write_png(tmp_path / name / "depth_u16" / "f.png", depth)
        assert main(["label", str(tmp_path / name), "--out", str(tmp_path / f"out-{name}"), "--camera", "kinect", "--quiet"]) == 0
    full, resampled = (read_label(tmp_path / f"out-{n}" / "label" / "f.png") for n in ("full", "coarse"))
    assert (full == resampled).mean() > 0.98 and (resampled == 2).sum() > 0.9 * (full == 2).sum() > 0
    record = json.loads((tmp_path / "out-coarse" / "label" / "f.json").read_text())
    assert record["camera"]["height_m"] == pytest.approx(POSE.height_m, abs=0.01)
    other = tmp_path / "other"  # another aspect: another camera's unregistered depth, named
    write_png(other / "rgb" / "f.png", np.zeros((720, 1280, 3), np.uint8), rgb=True)
    write_png(other / "depth_u16" / "f.png", np.full((480, 848), 1000, np.uint16))
    capsys.readouterr()
    assert main(["label", str(other), "--out", str(tmp_path / "out-other"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "RGB is 1280x720 but depth is 848x480: the depth must be registered to the colour image" in err


def test_info_says_how_a_folder_is_read_and_what_its_first_frame_shows(tmp_path, capsys):
    rgb, depth_mm = _scene()
    data = tmp_path / "tum"
    _tum_folder(data, [T0, T0 + 0.5], [T0 + 0.011], rgb, depth_mm)
    assert main(["info", str(data)]) == 0
    out = capsys.readouterr().out
    assert "colour in rgb/ (2 PNG), depth in depth/ (1 PNG); paired by time" in out
    assert f"frames: 2, 1 with depth; without: 1, the first {T0 + 0.5:.6f}.png: no depth image within 20 ms" in out
    assert "camera: tum-rgbd" in out and "depth unit 0.2 mm" in out
    assert f"the camera {POSE.height_m:.2f} m above it, pitched {POSE.pitch_deg:.1f} deg" in out
    reach = min(KINECT.noise.height_range_mm(50 / 3, 600.0, KINECT), KINECT.noise.max_range_mm(2.5 * 50, KINECT), KINECT.max_depth_mm)
    assert f"ground trusted out to {reach / 1000:.1f} m" in out  # (the Kinect's error law at 0.6 m)
    # the same folder read in millimetres: the camera five times too high, and said so
    assert main(["info", str(data), "--depth-scale", "1"]) == 0
    out = capsys.readouterr().out
    height = float(out.split("the camera ")[1].split(" m above")[0])
    assert height == pytest.approx(5 * POSE.height_m, rel=0.03) and "warning: a camera over 2.5 m above the ground" in out
    assert main(["info", str(tmp_path / "nowhere")]) == 2


def test_info_names_the_depth_cameras_invalid_bands_and_a_crop_without_them(gmrpd_dir, tmp_path, capsys):
    """GMRPD's D415 measures little at its left, right and bottom; its own crop cuts
    that away (no note), the whole frame does not: the note gives a crop that does,
    and labelled in it the frames score clearly better than whole."""
    assert main(["info", str(gmrpd_dir)]) == 0
    assert "invalid bands" not in capsys.readouterr().out
    assert main(["info", str(gmrpd_dir), "--fx", "1367.665"]) == 0  # (its crop less two columns: no note of "0 %")
    assert "invalid bands" not in capsys.readouterr().out
    assert main(["info", str(gmrpd_dir), "--crop", "0", "720", "0", "1280"]) == 0
    note = capsys.readouterr().out.split("give --crop ")[1].split()[:4]
    r0, r1, c0, c1 = map(int, note)
    assert r0 == 0 and 686 <= r1 <= 700 and 30 <= c0 <= 120 and 1120 <= c1 <= 1250
    scores = {}
    for name, crop in (("whole", ["0", "720", "0", "1280"]), ("banded", note)):
        out = tmp_path / name
        assert main(["label", str(gmrpd_dir), "--out", str(out), "--crop", *crop, "--quiet"]) == 0
        said = capsys.readouterr().out  # (label says so too, from the first frame)
        assert ("give --crop " + " ".join(note) in said) == (name == "whole")
        assert main(["evaluate", str(out), str(gmrpd_dir), "--json", str(tmp_path / f"{name}.json")]) == 0
        scores[name] = json.loads((tmp_path / f"{name}.json").read_text())["mean"]["iou"]
    assert scores["banded"] > 0.86 and scores["whole"] < scores["banded"] - 0.05  # (88.4 and 81.2 mIoU)


def test_info_measures_the_depth_noise_on_the_ground_and_warns_where_the_law_is_far_off(gmrpd_dir, tmp_path, capsys):
    """A D435 known only by its focal length gets the D415's error law, 3.4x too
    small: the ground's scatter says so and names the law it measured (the D435's:
    11.2 mm at 1 m); with its preset, and on GMRPD's D415, no warning."""
    assert main(["synth", "--n", "1", "--out", str(tmp_path / "d435"), "--camera", "d435", "--mount", "wheelchair", "--quiet"]) == 0
    (tmp_path / "d435" / "camera.json").unlink()
    capsys.readouterr()
    assert main(["info", str(tmp_path / "d435"), "--fx", "446.80277"]) == 0
    out = capsys.readouterr().out
    measured = float(out.split("depth noise on the ground: ")[1].split(" mm")[0])
    assert 9.0 < measured < 14.0 and f"label measures it on a few frames and takes the law it measures, as --depth-noise quadratic:{measured:.1f}" in out
    assert main(["info", str(tmp_path / "d435"), "--camera", "d435"]) == 0
    assert "noisier on the ground" not in capsys.readouterr().out
    assert main(["info", str(gmrpd_dir)]) == 0
    out = capsys.readouterr().out
    assert "depth noise on the ground: " in out and "noisier on the ground" not in out


def test_run_takes_the_camera_of_a_folder_without_one_as_label_does(tmp_path):
    """640x480 frames with no camera file: label takes a camera of the D415's field of
    view sized to them; run took GMRPD's 1280x720 D415 and refused every frame.  Now
    both label the frames alike."""
    data = tmp_path / "small"
    assert main(["synth", "--n", "2", "--out", str(data), "--camera", "kinect", "--mount", "robot", "--quiet"]) == 0
    (data / "camera.json").unlink()
    assert main(["label", str(data), "--out", str(tmp_path / "labels"), "--quiet"]) == 0
    assert main(["run", str(data), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    for k in range(2):
        assert np.array_equal(read_label(tmp_path / "labels" / "label" / f"synth{k:05d}.png"),
                              read_label(tmp_path / "run" / "label" / f"frame{k:06d}.png"))


def test_a_grey_or_16_bit_colour_image_is_read_as_colour(tmp_path, capsys):
    """An infrared camera's grey image (registered with its depth, as a stereo
    camera's left imager is) is labelled with its grey in all three channels, and a
    16-bit colour image with its high byte, as a bag's mono8 and 16-bit colour are;
    the labels are those of the same frame written as 8-bit RGB."""
    rgb, depth_mm = _scene()
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    images = {"rgb": rgb, "grey": grey, "grey16": grey.astype(np.uint16) * 257, "rgb16": rgb.astype(np.uint16) * 257}
    for name, image in images.items():
        write_png(tmp_path / name / "rgb" / "f.png", image, rgb=image.ndim == 3)
        write_png(tmp_path / name / "depth_u16" / "f.png", depth_mm)
        assert main(["label", str(tmp_path / name), "--out", str(tmp_path / f"out-{name}"), "--camera", "kinect", "--quiet"]) == 0
    capsys.readouterr()
    labels = {name: read_label(tmp_path / f"out-{name}" / "label" / "f.png") for name in images}
    assert np.array_equal(labels["rgb16"], labels["rgb"]) and np.array_equal(labels["grey16"], labels["grey"])
    assert (labels["grey"] == labels["rgb"]).mean() > 0.97 and (labels["grey"] == 1).mean() > 0.3


def test_a_depth_image_of_another_format_is_named_as_not_read(tmp_path, capsys):
    rgb, depth_mm = _scene()
    write_png(tmp_path / "data" / "rgb" / "f.png", rgb, rgb=True)
    (tmp_path / "data" / "depth_u16").mkdir()
    (tmp_path / "data" / "depth_u16" / "f.raw").write_bytes(depth_mm.tobytes())
    assert main(["label", str(tmp_path / "data"), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert "no matching depth image depth_u16/f.png (depth_u16/f.raw is not read" in capsys.readouterr().err


def test_depth_as_tiff_or_numpy_arrays_in_metres_or_millimetres_labels_as_its_png(tmp_path, capsys):
    """A simulator's or the ZED SDK's float depth (metres, millimetres), a 16-bit TIFF
    and integer arrays: the same labels as the 16-bit PNG of the same depth."""
    rgb, depth_mm = _scene()
    metres = np.where(depth_mm > 0, depth_mm / 1000.0, np.nan).astype(np.float32)
    writers = {
        "png": lambda p: write_png(p.with_suffix(".png"), depth_mm),
        "float-metres-npy": lambda p: np.save(p.with_suffix(".npy"), metres),
        "float-mm-tiff": lambda p: cv2.imwrite(str(p.with_suffix(".tiff")), np.where(depth_mm > 0, depth_mm, -1).astype(np.float32)),
        "float64-metres-npy": lambda p: np.save(p.with_suffix(".npy"), np.nan_to_num(metres, nan=np.inf).astype(np.float64)),
        "u16-tiff": lambda p: cv2.imwrite(str(p.with_suffix(".tif")), depth_mm),
        "int32-npy": lambda p: np.save(p.with_suffix(".npy"), depth_mm.astype(np.int32)),
    }
    labels = {}
    for kind, write in writers.items():
        data = tmp_path / kind
        write_png(data / "rgb" / "f.png", rgb, rgb=True)
        (data / "depth").mkdir()
        write(data / "depth" / "f")
        assert main(["label", str(data), "--out", str(tmp_path / f"out-{kind}"), "--camera", "kinect", "--quiet"]) == 0, kind
        labels[kind] = read_label(tmp_path / f"out-{kind}" / "label" / "f.png")
    assert (labels["png"] == 2).sum() > 0
    for kind, label in labels.items():
        assert np.array_equal(label, labels["png"]), kind
    capsys.readouterr()
    both = tmp_path / "float-metres-npy" / "depth"  # (a frame's depth twice, as PNG and .npy: the PNG is read)
    write_png(both / "f.png", depth_mm)
    assert list_frames(both.parent)[0].depth == both / "f.png"
    (both / "f.png").unlink()
    assert main(["info", str(tmp_path / "float-metres-npy"), "--camera", "kinect"]) == 0
    assert "depth in depth/ (1 NPY, the first float, metres)" in capsys.readouterr().out
    assert main(["info", str(tmp_path / "float-mm-tiff"), "--camera", "kinect"]) == 0
    assert "(1 TIFF, the first float, millimetres)" in capsys.readouterr().out


def test_depth_arrays_that_are_no_depth_are_named_and_never_unpickled(tmp_path, capsys):
    rgb, depth_mm = _scene()
    bad = {
        "objects": np.array([{"depth": 1}], dtype=object),  # (np.save pickles it; reading must not unpickle it)
        "colour": np.zeros(depth_mm.shape + (3,), np.float32),
        "negative": depth_mm.astype(np.int32) - 100,
    }
    data = tmp_path / "data"
    for name, array in bad.items():
        write_png(data / "rgb" / f"{name}.png", rgb, rgb=True)
        (data / "depth").mkdir(exist_ok=True)
        np.save(data / "depth" / f"{name}.npy", array, allow_pickle=True)
    (data / "depth" / "truncated.npy").write_bytes((data / "depth" / "negative.npy").read_bytes()[:200])
    write_png(data / "rgb" / "truncated.png", rgb, rgb=True)
    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--camera", "kinect", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "objects.npy: not a NumPy array of numbers (it holds Python objects, which are not read)" in err
    assert "colour.npy: depth must be single-channel, got shape" in err
    assert "negative.npy: int32 depth from -100 to" in err and "does not fit 16 bits" in err
    assert "truncated.npy: unreadable" in err
