"""Over time: synthetic drives (``synth --sequence``) and the ground tracked over a stream."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from drivable.cameras import CAMERAS
from drivable.cli import main
from drivable.dataset import read_label
from drivable.geometry import D415, GMRPD_GEOMETRY, DepthNoise, default_geometry, disparity_camera
from drivable.sslg import generate_label, params_for_mode
from drivable.sslg.depth_smoothing import DepthSmoother
from drivable.sslg.ground import GroundPlane
from drivable.sslg.prepare import PreparedFrame
from drivable.sslg.tracking import PREVIOUS_FRAMES, GroundTracker, Prior, with_prior

from helpers import scene_frame


def test_a_synthetic_drive_moves_the_camera_through_one_scene(tmp_path):
    out = tmp_path / "drive"
    assert main(["synth", "--n", "4", "--out", str(out), "--sequence", "--camera", "kinect", "--mount", "wheelchair",
                 "--speed", "1.5", "--quiet"]) == 0
    records = [json.loads((out / "scene" / f"synth{k:05d}.json").read_text()) for k in range(4)]
    assert [r["travel_m"] for r in records] == pytest.approx([0.0, 0.05, 0.1, 0.15], abs=1e-4)
    assert len({r["seed"] for r in records}) == 1  # one scene
    for a, b in zip(records[:-1], records[1:]):  # objects come 5 cm closer per frame; the camera rocks a little
        assert [o["z_m"] - p["z_m"] for o, p in zip(a["objects"], b["objects"])] == pytest.approx([0.05] * len(a["objects"]), abs=2e-3)
        assert abs(a["camera"]["pitch_deg"] - b["camera"]["pitch_deg"]) < 0.2
    rows = list(csv.reader((out / "timestamps.csv").open()))
    assert rows[0] == ["name", "stamp_ns", "depth_stamp_ns"] and [int(r[1]) for r in rows[1:]] == [0, 33333333, 66666667, 100000000]
    assert len(list((out / "rgb").glob("*.png"))) == 4


def _pose(plane, cam=disparity_camera(D415, GMRPD_GEOMETRY)):
    return plane.camera_pose(cam, GMRPD_GEOMETRY)


def test_a_frame_without_ground_keeps_the_previous_frames_ground():
    rgb, depth, _ = scene_frame()
    params = params_for_mode("default")
    tracker = GroundTracker()
    first = generate_label(rgb, depth, params, prior=tracker.prior())
    tracker.update(first.plane, first.ground_method)
    hidden = depth.copy()
    hidden[:] = 900  # a wall 0.9 m ahead fills the view: no ground in this frame
    alone = generate_label(rgb, hidden, params)
    held = generate_label(rgb, hidden, params, prior=tracker.prior())
    assert alone.ground_method != PREVIOUS_FRAMES
    assert held.ground_method == PREVIOUS_FRAMES and held.ok
    assert held.camera_pose["height_m"] == pytest.approx(first.camera_pose["height_m"])
    tracker.update(held.plane, held.ground_method)
    assert tracker.age == 1
    for _ in range(tracker.max_age - 1):
        tracker.update(None, None)
    assert tracker.prior() is None  # the previous ground stands in for max_age frames at most


def test_an_outlying_plane_is_replaced_and_a_close_one_blended():
    cam = disparity_camera(D415, GMRPD_GEOMETRY)
    p0 = GroundPlane(0.0, 0.25, -40.0)
    tilted = GroundPlane(0.02, 0.25, -46.0)  # several degrees of roll in one frame
    assert abs(_pose(tilted)["roll_deg"] - _pose(p0)["roll_deg"]) > 2.0
    kept, method = with_prior(tilted, Prior(p0, 0.0), cam, GMRPD_GEOMETRY)
    assert kept == p0 and method == PREVIOUS_FRAMES
    near = GroundPlane(0.0, 0.252, -40.2)
    blended, method = with_prior(near, Prior(p0, 0.0), cam, GMRPD_GEOMETRY)
    assert method is None and (blended.a, blended.b, blended.c) == (near.a, near.b, near.c)  # weight 0: its own
    with pytest.raises(ValueError):
        GroundTracker(weight=1.0)


def test_label_tracks_the_ground_over_a_folder_in_order(tmp_path):
    data = tmp_path / "drive"
    assert main(["synth", "--n", "3", "--out", str(data), "--sequence", "--camera", "kinect", "--mount", "wheelchair", "--quiet"]) == 0
    out = tmp_path / "labels"
    assert main(["label", str(data), "--out", str(out), "--ground-tracking", "0.5", "--quiet"]) == 0
    manifest = json.loads((out / "drivable-run.json").read_text())
    assert manifest["settings"]["ground_tracking"] == 0.5
    assert main(["label", str(data), "--out", str(tmp_path / "l2"), "--ground-tracking", "--workers", "2", "--quiet"]) == 2


def _prepared(disparity):
    rgb = np.zeros(disparity.shape + (3,), np.uint8)
    ok = np.isfinite(disparity)
    return PreparedFrame(rgb, disparity.astype(np.float32), np.where(ok, np.floor(np.nan_to_num(disparity) + 0.5), -1).astype(np.int32))


def test_depth_smoothing_halves_the_noise_of_a_still_surface_and_keeps_its_steps():
    """D415 at GMRPD's geometry: 0.25 px of disparity noise, a new draw every frame.
    alpha 0.4 blending every frame leaves sqrt(0.4 / 1.6) = 0.5 of it; the default
    tolerance (1.5 sigma of the camera's error) takes the larger changes as they are
    (a change from the filtered value spreads by 1.1 sigma), which leaves 0.9;
    an object 10 px nearer arrives at once, and a pixel that loses its depth has none."""
    truth = np.full((60, 80), 20.0)

    def spread(smooth):
        rng = np.random.default_rng(0)
        outs = [smooth(_prepared(truth + rng.normal(0, 0.25, truth.shape))).disparity for _ in range(40)]
        return np.std(np.array(outs[10:]) - 20.0) / 0.25

    assert 0.45 < spread(DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.4, delta_sigmas=6.0)) < 0.55
    assert 0.75 < spread(DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.4, delta_sigmas=2.0)) < 0.85
    assert 0.88 < spread(DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.4)) < 0.96
    assert 0.98 < spread(DepthSmoother(D415, GMRPD_GEOMETRY, alpha=1.0)) < 1.02
    rng = np.random.default_rng(1)
    smooth = DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.4, delta_sigmas=6.0)  # (1.5 px: a 10 px step is still far beyond)
    for _ in range(10):
        smooth(_prepared(truth + rng.normal(0, 0.25, truth.shape)))
    step = truth + rng.normal(0, 0.25, truth.shape)
    step[:, :40] += 10.0
    step[0, 79] = np.nan
    out = smooth(_prepared(step))
    assert np.array_equal(out.disparity[:, :40], step[:, :40].astype(np.float32))  # a real change is taken as it is
    assert np.isnan(out.disparity[0, 79]) and out.disparity_int[0, 79] == -1
    assert np.array_equal(out.disparity_int[1:], np.floor(out.disparity[1:] + 0.5).astype(np.int32))
    assert np.std(out.disparity[1:, 40:] - 20.0) < 0.2  # the still part keeps being smoothed


def test_depth_smoothing_scales_with_the_cameras_error_law():
    """A time-of-flight camera's error (mm) does not grow with the square of the depth:
    its tolerance in disparity shrinks with distance; without an error law nothing is blended."""
    tof = CAMERAS["azure-kinect-nfov"]
    geometry = default_geometry(tof)
    near_far = np.array([[40.0, 4.0]], np.float32)
    tolerance = DepthSmoother(tof, geometry).tolerance(near_far)
    assert tolerance[0, 0] > 10 * tolerance[0, 1]  # (1/Z^2 between 10x the depth, the error grows a little)
    silent = DepthSmoother(replace(D415, noise=DepthNoise("none")), GMRPD_GEOMETRY)
    first = smooth_twice(silent, near_far)
    assert np.array_equal(first, near_far + 0.1)
    with pytest.raises(ValueError, match="alpha"):
        DepthSmoother(D415, GMRPD_GEOMETRY, alpha=0.0)


def smooth_twice(smoother, disparity):
    smoother(_prepared(disparity))
    return smoother(_prepared(disparity + np.float32(0.1))).disparity


def test_label_smooths_the_depth_of_a_stream(tmp_path):
    data = tmp_path / "drive"
    assert main(["synth", "--n", "3", "--out", str(data), "--sequence", "--preset", "d435", "--quiet"]) == 0
    plain, smoothed = tmp_path / "plain", tmp_path / "smoothed"
    assert main(["label", str(data), "--out", str(plain), "--quiet"]) == 0
    assert main(["label", str(data), "--out", str(smoothed), "--depth-smoothing", "--quiet"]) == 0
    assert json.loads((smoothed / "drivable-run.json").read_text())["settings"]["depth_smoothing"] == 0.4
    labels = [[read_label(d / "label" / f"synth{k:05d}.png") for k in range(3)] for d in (plain, smoothed)]
    assert np.array_equal(labels[0][0], labels[1][0])  # the first frame has nothing to be smoothed with
    assert not np.array_equal(labels[0][2], labels[1][2])
    assert np.mean(labels[0][2] == labels[1][2]) > 0.97
    assert main(["label", str(data), "--out", str(tmp_path / "l2"), "--depth-smoothing", "--workers", "2", "--quiet"]) == 2
    assert main(["label", str(data), "--out", str(tmp_path / "l3"), "--depth-smoothing", "1.5", "--quiet"]) == 2
    assert not (tmp_path / "l3").exists()  # a bad alpha writes nothing
