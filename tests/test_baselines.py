"""The paper's baselines (issue 13): EVD finds the ground plane, NLPR the box; both
through the command line as ``drivable label`` works; each a method of its own."""

import json

import numpy as np
import pytest

from drivable.baselines import evd_label, nlpr_label
from drivable.baselines.evd import u_disparity_obstacles
from drivable.baselines.superpixels import slic
from drivable.cameras import CAMERAS
from drivable.cli import main
from drivable.geometry import CameraModel, CameraPose, DepthNoise, default_geometry, whole_frame_geometry
from drivable.metrics import evaluate_folders
from drivable.synth.boxes import Box, render_boxes

from helpers import synthetic_dataset

EXACT = CameraModel(fx=500.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"), name="exact-640")


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.mark.parametrize("height_m, pitch_deg", [(0.3, 0.0), (0.5, 10.0), (1.2, 30.0)])
def test_evd_finds_a_tilted_ground_plane(height_m, pitch_deg):
    s = render_boxes(CameraPose(height_m, pitch_deg), (Box(0.6, 3.0, 0.4, 0.4, 0.5),), camera=EXACT)
    r = evd_label(s["rgb"], s["depth_mm"], EXACT, whole_frame_geometry(640, 480))
    ground = s["hit_ground"] & (s["object_id"] == 0)
    assert r.ok and _iou(r.label == 1, ground) > 0.9
    box = s["object_id"] == 1
    assert (r.label[box] == 1).mean() < 0.3  # (only the foot of the box, within the band of the ground)
    assert set(np.unique(r.label)) <= {0, 1}  # EVD never labels anomalies


@pytest.mark.parametrize("preset", ["kinect", "d435", "azure-kinect-nfov"])
def test_evd_holds_for_other_cameras(preset):
    cam = CAMERAS[preset]
    s = render_boxes(CameraPose(0.45, 8.0), (), camera=cam, max_range_m=cam.max_depth_mm / 1000.0)
    r = evd_label(s["rgb"], s["depth_mm"], cam, default_geometry(cam))
    share = (r.label == 1).sum() / max(int(np.count_nonzero(np.isfinite(r.frame.disparity))), 1)  # (all depth is ground)
    assert r.ok and share > 0.9, (preset, share)


def test_u_disparity_marks_upright_surfaces_not_the_ground():
    s = render_boxes(CameraPose(0.5, 5.0), (Box(0.0, 2.5, 1.0, 0.3, 0.8),), camera=EXACT)
    r = evd_label(s["rgb"], s["depth_mm"], EXACT, whole_frame_geometry(640, 480))
    obstacles = r.maps["obstacles"]
    box, ground = s["object_id"] == 1, s["hit_ground"] & (s["object_id"] == 0)
    assert obstacles[box].mean() > 0.8 and obstacles[ground].mean() < 0.05
    assert not u_disparity_obstacles(np.full((5, 5), -1, np.int32), 55.0).any()


def test_evd_without_ground_says_so():
    wall = np.full((480, 640), 2000, np.uint16)  # a wall 2 m ahead fills the view
    r = evd_label(np.zeros((480, 640, 3), np.uint8), wall, EXACT, whole_frame_geometry(640, 480))
    assert r.status == "no_ground_line" and not r.label.any()


def test_nlpr_finds_the_box():
    s = render_boxes(CameraPose(0.5, 10.0), (Box(-0.3, 2.5, 0.4, 0.4, 0.5),), camera=EXACT)
    r = nlpr_label(s["rgb"], s["depth_mm"], EXACT, whole_frame_geometry(640, 480))
    box = s["object_id"] == 1
    assert _iou(r.label == 2, box) > 0.6
    assert set(np.unique(r.label)) <= {0, 2}  # NLPR never labels drivable area
    assert 0.0 <= r.maps["saliency"].min() and r.maps["saliency"].max() <= 1.0


def test_slic_follows_a_colour_edge_and_covers_the_image():
    f = np.zeros((60, 80, 3), np.float32)
    f[:, 37:] = (80.0, 20.0, -20.0)
    labels = slic(f, n_segments=12)
    assert labels.shape == (60, 80) and labels.min() == 0
    left, right = set(labels[:, :37].ravel()), set(labels[:, 37:].ravel())
    assert not left & right and 6 <= labels.max() + 1 <= 16


@pytest.mark.parametrize("method", ["evd", "nlpr"])
def test_baseline_command_end_to_end(tmp_path, method, capsys):
    data = synthetic_dataset(tmp_path / "data", n=2)
    out = tmp_path / method
    assert main(["baseline", method, str(data), "--out", str(out), "--quiet", "--vis"]) == 0
    assert sorted(p.name for p in (out / "label").glob("*.png")) == ["frame00.png", "frame01.png"]
    assert (out / "vis" / "frame00.png").is_file() and (out / "camera.json").is_file() and not (out / "stages").exists()
    record = json.loads((out / "label" / "frame00.json").read_text())
    assert record["method"] == method and record["status"] == "ok" and "mode" not in record
    ev = evaluate_folders(out, data, inside_drivable_gt=method == "nlpr")
    scores = ev.pooled.classes["drivable" if method == "evd" else "anomaly"]
    assert scores.iou > (0.9 if method == "evd" else 0.3), scores
    assert main(["baseline", method, str(data), "--out", str(out), "--quiet", "--vis"]) == 0  # a second run resumes
    assert "nothing to do" in capsys.readouterr().out


def test_baseline_command_bad_input(tmp_path, capsys):
    assert main(["baseline", "evd", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "missing" in capsys.readouterr().err
    data = synthetic_dataset(tmp_path / "data", n=2)
    (data / "depth_u16" / "frame01.png").write_bytes(b"not a png")
    assert main(["baseline", "nlpr", str(data), "--out", str(tmp_path / "o2"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "frame01.png" in err and "FAILED" in err
    assert (tmp_path / "o2" / "label" / "frame00.png").is_file()  # the good frame is kept


def test_baselines_are_methods_of_their_own():
    """Neither baseline uses the label generator's pipeline: they share only the
    frame preparation (and an upside-down camera's frames turned upright) and the
    v-disparity histogram with it."""
    import ast
    from pathlib import Path

    import drivable.baselines as b

    for path in Path(b.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        sslg = {m for m in mods if m.startswith("sslg") or m.startswith("drivable.sslg")}
        assert sslg <= {"sslg.prepare", "sslg.vdisparity", "sslg.mounting"}, (path.name, sslg)
        assert not any(m.startswith("nets") for m in mods), path.name


def test_figure_panels_follow_the_paper_and_skip_missing_rows():
    from drivable.paper import _panels_for, paper_name

    blank = lambda stem: np.zeros((4, 6), np.uint8)  # noqa: E731
    rows = ["GT", "SSLG (default)", "fusenet (sslg)", "rtfnet50 (sslg)", "fastrgbd (sslg)", "evd", "nlpr", "segnet (manual)"]
    label_of = {r: blank for r in rows}
    assert list(_panels_for("fig5", label_of, ["a", "b"])) == ["GT", "SSLG (default)", "FSL: fusenet (sslg)", "RSL: rtfnet50 (sslg)"]
    assert list(_panels_for("fig6", label_of, ["a"])) == ["GT", "RSL: rtfnet50 (sslg)", "EVD"]
    assert list(_panels_for("fig7", label_of, ["a"])) == ["NLPR", "FSL: fusenet (sslg)", "RSL: rtfnet50 (sslg)"]
    assert paper_name("segnet (manual)") == "SML" and paper_name("fastrgbd (sslg)") is None


def test_a_baseline_labels_a_bag_as_its_extracted_folder(tmp_path):
    from helpers import scene_frame, write_bag

    rgb, depth, _ = scene_frame(0)
    bag = write_bag(tmp_path / "drive", [(rgb, depth, 10**9 + k * 33_333_333) for k in range(2)], fx=1367.665)
    assert main(["extract", str(bag), "--out", str(tmp_path / "frames"), "--quiet"]) == 0
    assert main(["baseline", "evd", str(bag), "--out", str(tmp_path / "from-bag"), "--quiet"]) == 0
    assert main(["baseline", "evd", str(tmp_path / "frames"), "--out", str(tmp_path / "from-folder"), "--quiet"]) == 0
    for name in ("frame000000.png", "frame000001.png"):
        a = (tmp_path / "from-bag" / "label" / name).read_bytes()
        assert a == (tmp_path / "from-folder" / "label" / name).read_bytes()
