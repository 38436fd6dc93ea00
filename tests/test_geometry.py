"""Geometric cases with known answers: a ground plane of known camera height,
pitch and roll, and boxes of known height standing on it (exact ray casting)."""

import numpy as np
import pytest

from drivable import D415, GMRPD_GEOMETRY, generate_label, params_for_mode
from drivable.geometry import CameraPose
from drivable.sslg.ground import GroundPlane
from drivable.synth.boxes import Box, render_boxes

POSES = [
    CameraPose(0.35, 4.0),
    CameraPose(0.35, 9.5),
    CameraPose(0.6, 8.0, 2.0),
    CameraPose(1.0, 15.0, -1.5),
    CameraPose(0.8, 5.0, -4.0),
]


def eq5_disparity(pose: CameraPose, rows: np.ndarray) -> np.ndarray:
    """Eq. (5): disparity * m / b = V cos(theta) + f sin(theta), V the centred full-res row."""
    sr, _ = GMRPD_GEOMETRY.scale
    _, cy = D415.principal_point
    V = (rows + 0.5) * sr - 0.5 + GMRPD_GEOMETRY.row_start - cy
    t = np.deg2rad(pose.pitch_deg)
    return D415.baseline_mm / (pose.height_m * 1000) * (V * np.cos(t) + D415.focal_px * np.sin(t))


@pytest.mark.parametrize("pose", [p for p in POSES if p.roll_deg == 0], ids=str)
@pytest.mark.parametrize("mode,tolerance", [("reference", 3.0), ("paper", 3.5)])
def test_vdisparity_line_follows_eq5(pose, mode, tolerance):
    scene = render_boxes(pose)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode(mode))
    line = result.lines.drivable
    assert result.ok and line is not None
    rows = np.arange(int(line.v1), int(line.v2) + 1)
    # Eq. (5) lies inside the +-3 px drivable band around the line (the Hough
    # line follows the small-disparity edge of the filtered band, ~2 px off; the
    # paper's reading takes the unextended segment of most votes, a little worse)
    dev = line.disparity_at(rows) - eq5_disparity(pose, rows)
    assert np.max(np.abs(dev)) < tolerance
    slope_eq5 = (eq5_disparity(pose, rows[-1:]) - eq5_disparity(pose, rows[:1]))[0] / (rows[-1] - rows[0])
    assert line.slope == pytest.approx(slope_eq5, rel=0.03)
    assert line.v2 - line.v1 > 150  # it spans most of the ground rows


@pytest.mark.parametrize("pose", [p for p in POSES if p.roll_deg == 0], ids=str)
def test_default_ground_plane_matches_eq5(pose):
    scene = render_boxes(pose)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default"))
    rows = np.arange(200, 480)
    plane = result.plane.disparity(GMRPD_GEOMETRY.proc_shape)
    np.testing.assert_allclose(plane[rows, 320], eq5_disparity(pose, rows), atol=0.2)


@pytest.mark.parametrize("pose", POSES, ids=str)
def test_camera_height_pitch_and_roll_recovered(pose):
    scene = render_boxes(pose)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default"))
    p = result.camera_pose
    assert p["height_m"] == pytest.approx(pose.height_m, abs=0.02)
    assert p["pitch_deg"] == pytest.approx(pose.pitch_deg, abs=0.5)
    assert p["roll_deg"] == pytest.approx(pose.roll_deg, abs=0.5)
    # the ground is labelled drivable within the trusted range (for the D415,
    # 0.25 px: 6.1 m, where its depth error reaches 12.5 cm, and no farther than
    # where a pixel's height error h Z 0.25 / (f b) reaches 5 / 3 cm), nothing is an anomaly
    assert not result.anomalies and not (result.label == 2).any()
    reach_mm = min(6137.6, (50.0 / 3) * D415.fb / (1000 * pose.height_m * 0.25))
    in_range = scene["hit_ground"] & (scene["depth_mm"] < reach_mm - 200)
    in_range = GMRPD_GEOMETRY.nearest_to_proc(in_range.astype(np.uint8)) > 0
    assert in_range.sum() > 20000
    assert (result.label[in_range] == 1).mean() > 0.97
    beyond = GMRPD_GEOMETRY.nearest_to_proc((scene["depth_mm"] > reach_mm + 300).astype(np.uint8)) > 0
    assert (result.label[beyond] == 0).mean() > 0.97


@pytest.mark.parametrize("pose", [p for p in POSES if p.roll_deg == 0], ids=str)
def test_pose_from_the_vdisparity_line_alone(pose):
    """Eq. (5) read backwards from the Hough line (the paper's model, no roll)."""
    scene = render_boxes(pose)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("reference"))
    p = GroundPlane.from_line(result.lines.drivable).camera_pose(D415, GMRPD_GEOMETRY)
    assert p["height_m"] == pytest.approx(pose.height_m, abs=0.02)
    assert p["pitch_deg"] == pytest.approx(pose.pitch_deg, abs=1.0)


@pytest.mark.parametrize("pose", POSES, ids=str)
def test_boxes_get_their_height_class(pose):
    near = 2.0 + 2.0 * (pose.height_m - 0.35)  # in view of higher cameras too
    boxes = (Box(0.0, near, 0.3, 0.3, 0.10), Box(-0.6, near + 1.0, 0.3, 0.3, 0.25))
    scene = render_boxes(pose, boxes)
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default"))
    found = sorted(result.anomalies, key=lambda a: a["height_cm"])
    assert [a["class"] for a in found] == ["small", "large"]
    assert found[0]["height_cm"] == pytest.approx(10.0, abs=1.0)
    assert found[1]["height_cm"] == pytest.approx(25.0, abs=1.5)
    assert near - 0.2 < found[0]["distance_m"] < near + 0.2  # between its front and back faces
    # the pixels of each box are labelled anomaly (processing geometry)
    obj = GMRPD_GEOMETRY.nearest_to_proc(scene["object_id"].astype(np.uint8))
    for k in (1, 2):
        assert (result.label[obj == k] == 2).mean() > 0.9


@pytest.mark.parametrize("pose", [CameraPose(0.35, 6.0), CameraPose(0.6, 10.0, 2.0)], ids=str)
def test_an_anomaly_reaches_down_to_where_it_stands(pose):
    """A 20 cm box in the ground's own colour: its lowest 5 cm (the pixels a 5 cm box
    at the same place covers) are too low for the depth evidence, yet part of the
    object; default mode carries the anomaly down to the box's contact with the
    ground, and the ground in front of the box stays drivable."""
    from drivable.geometry import camera_rotation, pixel_rays

    grey = (128, 128, 128)
    scene = render_boxes(pose, (Box(0.0, 2.5, 0.5, 0.4, 0.20, colour=grey),), ground_colour=grey)
    rays = pixel_rays(D415, camera_rotation(pose), dtype=np.float64)  # (world directions; t = camera-frame Z)
    height = pose.height_m - scene["depth_mm"] / 1000.0 * rays[..., 1]  # (of every pixel's point above the ground)
    on_box = scene["object_id"] == 1
    foot, box = (GMRPD_GEOMETRY.nearest_to_proc(m.astype(np.uint8)) > 0 for m in (on_box & (height < 0.045), on_box))
    labels = {on: generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default", anomaly_to_contact=on)).label
              for on in (False, True)}
    assert foot.sum() > 300 and (box & ~foot).sum() > 1000
    assert (labels[False][box & ~foot] == 2).mean() > 0.9  # (the upper part: found either way)
    assert (labels[False][foot] == 2).mean() < 0.6  # (the foot: too low for the evidence alone)
    assert (labels[True][foot] == 2).mean() > 0.8  # (its last rows follow the fitted plane, a few mm off the ground there)
    rows = np.flatnonzero(box.any(axis=1))
    front = np.zeros_like(box)
    front[rows[-1] + 3 : rows[-1] + 20] = box[rows[-1] - 5 : rows[-1]].any(axis=0)  # (the ground just in front of it)
    assert (labels[True][front] == 1).mean() > 0.95


def test_extension_to_the_ground_needs_a_face_in_front_of_the_ground():
    """No extension from an anomaly within the depth noise of the ground behind
    it (a blob of noise, a flat colour find), nor below an overhang that shows
    the ground beyond it."""
    from drivable.sslg.fusion import extend_to_ground_contact

    ground = np.tile(np.linspace(40.0, 52.0, 25)[:, None], (1, 3))  # (0.5 disparity a row)
    disparity = ground.copy()
    disparity[:13, 0] = ground[12, 0] + 0.2  # column 0: 0.2 px in front of the ground (the D415's sigma: 0.25 px)
    disparity[:13, 1] = ground[12, 1] + 4.0  # column 1: a face 4 px in front, standing at row 20
    disparity[13:20, 1] = disparity[0, 1]
    disparity[:13, 2] = ground[12, 2] + 4.0  # column 2: the same, but an overhang: the ground shows below it
    anomaly = np.zeros(ground.shape, bool)
    anomaly[:13] = True
    out = extend_to_ground_contact(anomaly, disparity, ground, D415, fb=D415.fb, row_focal_px=951.0)
    assert out[:, 0].tolist() == anomaly[:, 0].tolist()
    assert np.flatnonzero(out[:, 1]).max() == 19  # (the ground reaches the face's disparity at row 20)
    assert out[:, 2].tolist() == anomaly[:, 2].tolist()


def test_a_low_bump_is_not_an_anomaly():
    """A 3 cm bump is below the 5 cm anomaly height: drivable, not an anomaly."""
    pose = CameraPose(0.6, 8.0)
    scene = render_boxes(pose, (Box(0.0, 2.0, 0.4, 0.4, 0.03, colour=(128, 128, 128)),))
    result = generate_label(scene["rgb"], scene["depth_mm"], params_for_mode("default"))
    obj = GMRPD_GEOMETRY.nearest_to_proc(scene["object_id"].astype(np.uint8))
    assert (result.label[obj == 1] == 1).mean() > 0.9
    assert not result.anomalies


def test_camera_model_disparity_and_validity():
    depth = np.array([[0, 1000, 10000, 10001]], np.uint16)
    disp = D415.disparity_from_depth(depth)
    assert disp[0, 0] == 0 and disp[0, 3] == 0
    assert disp[0, 1] == pytest.approx(1367.6650 * 55.0871 / 1000, rel=1e-6)
    assert disp[0, 2] > 0


def test_label_round_trip_to_full_frame():
    label = np.zeros(GMRPD_GEOMETRY.proc_shape, np.uint8)
    label[100:200, 300:400] = 2
    full = GMRPD_GEOMETRY.label_to_full(label)
    assert full.shape == (720, 1280)
    assert full[690:].max() == 0 and full[:, :180].max() == 0 and full[:, 1100:].max() == 0
    back = GMRPD_GEOMETRY.nearest_to_proc(full)
    assert (back == label).mean() > 0.999


def _bent_ground(rise: str, start_m: float = 3.0, slope_deg: float = 5.0, step_m: float = 0.15):
    """A ground flat to ``start_m`` ahead, then a ramp rising at ``slope_deg`` or a
    ``step_m`` step up, ray cast exactly (noise-free camera 0.4 m up, pitched 8 deg)."""
    from drivable.geometry import CameraModel, DepthNoise, camera_rotation, pixel_rays, whole_frame_geometry

    cam = CameraModel(fx=500.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"), max_depth_mm=8000.0)
    pose = CameraPose(0.4, 8.0)
    rays = pixel_rays(cam, camera_rotation(pose), dtype=np.float64)  # world: Y down, Z ahead; t = camera depth
    h, ry, rz = pose.height_m, rays[..., 1], rays[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_flat = np.where(ry > 1e-9, h / ry, np.inf)
        if rise == "ramp":
            k = np.tan(np.radians(slope_deg))
            t_far = (h + start_m * k) / (ry + rz * k)
        else:
            t_far = np.where(ry > 1e-9, (h - step_m) / ry, np.inf)
    beyond = t_flat * rz > start_m
    t = np.where(beyond, t_far, t_flat)
    t[(t <= 0) | ~np.isfinite(t) | (t > 8.0)] = np.inf
    depth = np.where(np.isfinite(t), np.round(t * 1000), 0).astype(np.uint16)
    rng = np.random.default_rng(0)
    rgb = np.clip(128 + rng.normal(0, 6, depth.shape + (3,)), 0, 255).astype(np.uint8)
    return rgb, depth, cam, whole_frame_geometry(640, 480), np.isfinite(t) & beyond, t * rz


def test_a_ramp_beyond_a_slope_break_is_ground_and_a_step_is_not():
    rgb, depth, cam, g, far, z = _bent_ground("ramp")
    ramp = far & (z > 3.8) & (z < 6.0)
    with_profile = generate_label(rgb, depth, params_for_mode("default"), cam, g)
    one_plane = generate_label(rgb, depth, params_for_mode("default", ground_profile=False), cam, g)
    assert (with_profile.label[ramp] == 1).mean() > 0.9  # 7-26 cm above the near ground's plane, yet drivable
    assert (one_plane.label[ramp] == 1).mean() < 0.5
    rgb, depth, cam, g, far, z = _bent_ground("step")
    platform = far & (z < 4.5)
    stepped = generate_label(rgb, depth, params_for_mode("default"), cam, g)
    assert (stepped.label[platform] == 1).mean() < 0.05  # 15 cm up: not followed, not drivable


def test_an_anomalys_height_percentile_is_numpys():
    from drivable.sslg.anomalies import HEIGHT_PERCENTILE, _percentile

    rng = np.random.default_rng(0)
    for n in list(range(1, 40)) + [257, 1000, 2999]:
        for values in (rng.normal(80, 40, n).astype(np.float32), np.round(rng.normal(80, 40, n)).astype(np.float32)):
            for q in (HEIGHT_PERCENTILE, 50.0, 0.0, 100.0):
                assert _percentile(values, q) == float(np.percentile(values, q)), (n, q)
