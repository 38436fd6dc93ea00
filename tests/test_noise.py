"""The depth camera's error measured on the ground of its frames (drivable.noise):
``label`` takes it for a camera known by its intrinsics alone."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from drivable.cameras import CAMERAS, resolve_camera
from drivable.cli import main
from drivable.dataset import image_size, list_frames
from drivable.geometry import UNKNOWN_SENSOR_NOISE, default_geometry
from drivable.noise import (
    NOISIER_THAN_LAW, calibrated_camera, folder_sample, labelled_frames, measure_noise, measured_range_mm, noise_unknown, unmeasured_beyond,
)

D435 = CAMERAS["d435"]
D435_AT_1M = D435.noise.sigma_mm(1000.0, D435)  # (its error law: 11.2 mm at 1 m)


@pytest.fixture(scope="module")
def d435_cart(tmp_path_factory):
    """Six frames of a D435 on a cart (0.8-1.5 m up, pitched 15-40 deg), its camera file removed."""
    root = tmp_path_factory.mktemp("noise") / "cart"
    assert main(["synth", "--n", "6", "--out", str(root), "--camera", "d435", "--mount", "cart", "--quiet"]) == 0
    (root / "camera.json").unlink()
    return root


def _miou(labels, data, tmp_path) -> float:
    scores = tmp_path / f"{labels.name}.json"
    assert main(["evaluate", str(labels), str(data), "--json", str(scores)]) == 0
    return json.loads(scores.read_text())["mean"]["iou"]


def test_label_takes_the_noise_measured_on_the_ground_of_a_camera_known_by_its_focal_length(d435_cart, tmp_path, capsys):
    """Known by its focal length alone, a D435 gets the generic law, 3.4x too small:
    its far ground's noise became anomalies (22 mIoU on 12 such frames).  Measured
    on the ground of five of its frames, then again with the law that gave, the law
    comes out within 10 % of the D435's, is recorded with the labels, and the
    labels close most of the gap to those of the D435's preset."""
    capsys.readouterr()
    assert main(["label", str(d435_cart), "--out", str(tmp_path / "measured"), "--fx", str(D435.fx), "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "depth noise measured on the ground of 5 frames" in said and "Labelling with --depth-noise quadratic:" in said
    law = float(said.split("Labelling with --depth-noise quadratic:")[1].split()[0])
    assert abs(law - D435_AT_1M) < 0.1 * D435_AT_1M
    recorded = json.loads((tmp_path / "measured" / "camera.json").read_text())["camera"]["noise"]
    assert recorded["kind"] == "quadratic" and recorded["quadratic_mm_per_m2"] == law
    generic = f"quadratic:{UNKNOWN_SENSOR_NOISE.quadratic_mm_per_m2}"  # (the law as before: given, it is not measured)
    assert main(["label", str(d435_cart), "--out", str(tmp_path / "generic"), "--fx", str(D435.fx), "--depth-noise", generic, "--quiet"]) == 0
    assert "depth noise measured" not in capsys.readouterr().out
    assert main(["label", str(d435_cart), "--out", str(tmp_path / "preset"), "--camera", "d435", "--quiet"]) == 0
    assert "depth noise measured" not in capsys.readouterr().out  # (a preset has its own law)
    measured, generic, preset = (_miou(tmp_path / name, d435_cart, tmp_path) for name in ("measured", "generic", "preset"))
    assert measured - generic > 0.75 * (preset - generic)  # (57.2, 15.6, 64.9: a cart's trusted ground ends about
    # where its view of the ground begins, and its exact labels end it where the preset's law says: 10.5 mm at 1 m
    # gives 56.3, 11.2 65.5, 12 54.3; the law measured is 10.6)


def test_the_first_measurement_is_low_and_the_second_settles(d435_cart):
    """Under the generic law the noisiest ground pixels are more than 5 cm off, no
    drivable ground, so the first measurement comes out low; the second, under the
    law the first gave, is within a few per cent of the camera's."""
    refs = list_frames(d435_cart)
    camera = resolve_camera(d435_cart, overrides={"fx": D435.fx}, frame_size=image_size(refs[0].rgb)).camera
    assert noise_unknown(camera) and not noise_unknown(D435)
    geometry = default_geometry(camera)
    frames = list(folder_sample(refs, camera))
    assert len(frames) == 5
    first = measure_noise(frames, camera, geometry)
    assert first.noisier and first.ratio > NOISIER_THAN_LAW and first.measured_mm < D435_AT_1M
    measured, found = calibrated_camera(camera, frames, geometry)
    assert found.noise == first and found.law_mm == measured.noise.quadratic_mm_per_m2
    assert abs(found.law_mm - D435_AT_1M) < abs(first.measured_mm - D435_AT_1M)
    assert found.range_mm is None and measured.max_depth_mm == camera.max_depth_mm  # (it sees farther than it is trusted)


def test_gmrpds_d415_known_by_its_focal_length_keeps_the_generic_law(gmrpd_dir, tmp_path, capsys):
    """The generic law is the D415's own at its full size: measured on GMRPD's real
    ground (pixels 48 apart) it comes out as that law (1.0x; 0.6x between pixels 16
    apart, whose errors are alike), and is kept.
    GMRPD's own camera is not measured, nor is a camera in reference mode."""
    capsys.readouterr()
    assert main(["label", str(gmrpd_dir), "--out", str(tmp_path / "fx"), "--fx", "1367.665", "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "depth noise measured on the ground of 5 frames" in said and "that law is kept" in said
    ratio = float(said.split(" mm at 1 m, ")[1].split("x the generic law")[0])
    assert 0.85 < ratio < 1.15
    assert main(["label", str(gmrpd_dir), "--out", str(tmp_path / "own"), "--quiet"]) == 0
    assert "depth noise measured" not in capsys.readouterr().out
    assert main(["label", str(gmrpd_dir), "--out", str(tmp_path / "reference"), "--fx", "1367.665", "--mode", "reference", "--quiet"]) == 0
    assert "depth noise measured" not in capsys.readouterr().out  # (reference mode reads no error law)


@pytest.fixture(scope="module")
def d415_wheelchair(tmp_path_factory):
    """Five frames of a D415 on a wheelchair, looking along the ground past 4 m."""
    root = tmp_path_factory.mktemp("noise") / "wheelchair"
    assert main(["synth", "--n", "5", "--out", str(root), "--camera", "d415", "--mount", "wheelchair", "--quiet"]) == 0
    return root


def test_the_range_is_taken_where_the_camera_stops_measuring_not_where_the_scene_ends(d415_wheelchair):
    """The same frames twice: with nothing measured beyond 4 m (a camera whose range
    ends there), and with a wall across the view 4 m ahead (every ray beyond ends on
    it).  Both hold no depth farther than 4 m, but only the first leaves the ground
    beyond unmeasured: its 4 m are the camera's range, the wall's are the scene's,
    and a camera whose range were taken from a room would lose the ground beyond on
    every later frame (95.1 -> 84.2 mIoU on 8 open frames)."""
    camera = resolve_camera(None, overrides={"fx": CAMERAS["d415"].fx}, frame_size=(CAMERAS["d415"].width, CAMERAS["d415"].height)).camera
    geometry = default_geometry(camera)
    frames = list(folder_sample(list_frames(d415_wheelchair), camera))
    cut = [(rgb, np.where(depth > 4000, 0, depth).astype(depth.dtype)) for rgb, depth in frames]
    wall = [(rgb, np.where((depth > 4000) | (depth == 0), 4000, depth).astype(depth.dtype)) for rgb, depth in frames]
    assert 3950.0 < measured_range_mm(cut, camera) <= 4000.0 and measured_range_mm(wall, camera) == 4000.0
    beyond_cut = unmeasured_beyond(labelled_frames(cut, camera, geometry), 4000.0, camera, geometry)
    beyond_wall = unmeasured_beyond(labelled_frames(wall, camera, geometry), 4000.0, camera, geometry)
    assert beyond_cut > 0.9 and beyond_wall < 0.1
    limited, found = calibrated_camera(camera, cut, geometry, error_law=False)
    assert 3950.0 < found.range_mm == limited.max_depth_mm <= 4000.0
    kept, found = calibrated_camera(camera, wall, geometry, error_law=False)
    assert found.range_mm is None and kept.max_depth_mm == camera.max_depth_mm
    open_view, found = calibrated_camera(camera, frames, geometry, error_law=False)
    assert found.range_mm is None  # (the ground's depth runs out to the backdrop, past the trusted 6.1 m)


def test_label_says_why_a_views_end_is_not_taken_for_the_range(d415_wheelchair, tmp_path, capsys):
    """`label` on frames whose view a wall closes 4 m ahead says that the scene, not
    the camera, ends there, and keeps the range (`camera.json`)."""
    walled = tmp_path / "walled"
    shutil.copytree(d415_wheelchair, walled)
    (walled / "camera.json").unlink()
    for path in sorted((walled / "depth_u16").glob("*.png")):
        depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        depth[(depth > 4000) | (depth == 0)] = 4000
        assert cv2.imwrite(str(path), depth)
    capsys.readouterr()
    assert main(["label", str(walled), "--out", str(tmp_path / "labels"), "--fx", str(CAMERAS["d415"].fx), "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "hold no depth beyond 4.00 m, but what stands on the ground beyond was measured" in said and "range is kept" in said
    recorded = json.loads((tmp_path / "labels" / "camera.json").read_text())["camera"]
    assert recorded["max_depth_mm"] > 4000


def test_a_bags_depth_is_measured_on_frames_spread_over_the_recording(tmp_path, capsys):
    """A recording often begins where the robot stands (its room, its dock): the
    frames measured are the first of five equal spans of the bag, not its first
    ones; where only its first frames are labelled (--max-frames), those are."""
    from helpers import scene_frame, write_bag

    from drivable.streams import open_bag

    frames = [scene_frame(k % 3)[:2] for k in range(10)]
    bag = write_bag(tmp_path / "drive", [(rgb, depth, 10**9 + k * 10**9) for k, (rgb, depth) in enumerate(frames)], fx=CAMERAS["d415"].fx / 2)
    stream = open_bag(bag)
    assert 9.0 <= stream.span_s() < 9.1
    assert [f.stamp_ns // 10**9 for f in stream.spread(5)] == [1, 3, 5, 7, 9]
    assert [f.stamp_ns // 10**9 for f in stream.spread(5, start_s=4.0)] == [5, 7, 8, 9, 10]
    capsys.readouterr()
    assert main(["label", str(bag), "--out", str(tmp_path / "labels"), "--quiet"]) == 0
    assert "depth noise measured on the ground of 5 frames" in capsys.readouterr().out
    assert main(["label", str(bag), "--out", str(tmp_path / "first"), "--max-frames", "3", "--quiet"]) == 0
    assert "depth noise measured on the ground of 1 frame:" in capsys.readouterr().out


def test_label_warns_where_a_cameras_own_law_is_far_smaller_than_its_frames_measure(d435_cart, tmp_path, capsys):
    """A D435's frames labelled with a camera file whose law is a D415-like 3 mm at 1 m
    (a law of its own: kept) measure some three times it: label says so and names
    the law measured; with the D435's own preset it says nothing."""
    own = tmp_path / "camera.json"
    own.write_text(json.dumps({"fx": D435.fx, "width": D435.width, "height": D435.height,
                               "noise": {"kind": "quadratic", "quadratic_mm_per_m2": 3.0}}))
    capsys.readouterr()
    assert main(["label", str(d435_cart), "--out", str(tmp_path / "own"), "--camera", str(own), "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "warning: the depth noise measured on the ground of 5 frames" in said and "Labelling with --depth-noise" not in said
    ratio = float(said.split("mm at 1 m, is ")[1].split("x the error law")[0])
    assert ratio > NOISIER_THAN_LAW
    assert json.loads((tmp_path / "own" / "camera.json").read_text())["camera"]["noise"]["quadratic_mm_per_m2"] == 3.0  # (kept)
    assert main(["label", str(d435_cart), "--out", str(tmp_path / "d435"), "--camera", "d435", "--quiet"]) == 0
    assert "depth noise" not in capsys.readouterr().out


def test_a_law_under_the_generic_one_is_not_judged_by_the_grounds_roughness(tmp_path, capsys):
    """A Kinect's structured light has a law of 1.4 mm at 1 m; its ground measures
    some 3 mm (the depth's millimetre steps and the ground's roughness), over 1.5x
    the law but under the generic 3.3: label keeps the law and says nothing."""
    data = tmp_path / "kinect"
    assert main(["synth", "--n", "5", "--out", str(data), "--camera", "kinect", "--mount", "robot", "--quiet"]) == 0
    choice = resolve_camera(data)
    measured = measure_noise(folder_sample(list_frames(data), choice.camera), choice.camera, choice.geometry)
    assert measured.ratio > NOISIER_THAN_LAW and measured.measured_mm < UNKNOWN_SENSOR_NOISE.quadratic_mm_per_m2
    assert not measured.noisier
    capsys.readouterr()
    assert main(["label", str(data), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "depth noise" not in capsys.readouterr().out


def test_the_sample_is_spread_over_a_folder_and_takes_each_of_a_few_frames(d415_wheelchair):
    refs = list_frames(d415_wheelchair)
    camera = CAMERAS["d415"]
    assert len(list(folder_sample(refs[:3], camera))) == 3  # (each of three, not the first twice)
    assert len(list(folder_sample(refs, camera, 2))) == 2 and len(list(folder_sample(refs[:1], camera))) == 1
    first, last = (np.array_equal(a[1], b[1]) for a, b in zip(folder_sample(refs, camera, 2), folder_sample([refs[0], refs[-1]], camera)))
    assert first and last


def test_label_warns_where_the_depth_units_look_wrong(d415_wheelchair, tmp_path, capsys):
    """Depth units ten times too small make the camera ten times too low (under the
    anomaly height); twenty times too large leave most depth beyond the camera's range."""
    capsys.readouterr()
    assert main(["label", str(d415_wheelchair), "--out", str(tmp_path / "mm"), "--quiet"]) == 0
    assert "are the depth units right" not in capsys.readouterr().out
    main(["label", str(d415_wheelchair), "--out", str(tmp_path / "small"), "--depth-scale", "0.1", "--quiet"])
    said = capsys.readouterr().out
    assert "the camera is found 0.0" in said and "under 0.05 m: are the depth units right" in said and "depth noise" not in said
    main(["label", str(d415_wheelchair), "--out", str(tmp_path / "large"), "--depth-scale", "20", "--quiet"])
    assert "lies outside the camera's range" in capsys.readouterr().out
