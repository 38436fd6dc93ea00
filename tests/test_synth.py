"""The synthetic scene generator: determinism, exact labels, the GMRPD layout, the demo."""

import json
from dataclasses import replace

import numpy as np
import pytest

from drivable.dataset import list_frames, read_depth, read_label, read_rgb
from drivable.synth import SynthConfig, generate_dataset, render_frame, sample_scene
from drivable.synth.objects import make_object
from drivable.synth.scene import Far, Side


def test_same_seed_same_files(tmp_path):
    a = generate_dataset(tmp_path / "a", 3, seed=5, workers=1, progress=False)
    b = generate_dataset(tmp_path / "b", 3, seed=5, workers=2, progress=False)
    assert a == b
    for sub in ("rgb", "depth_u16", "depth_u8", "label", "scene"):
        for name in sorted((tmp_path / "a" / sub).iterdir()):
            assert name.read_bytes() == (tmp_path / "b" / sub / name.name).read_bytes(), f"{sub}/{name.name} differs"
    c = generate_dataset(tmp_path / "c", 1, seed=6, workers=1, progress=False)
    assert (tmp_path / "c" / "rgb" / c[0]).read_bytes() != (tmp_path / "a" / "rgb" / a[0]).read_bytes()


def _plain_scene(objects):
    base = sample_scene(3)
    return replace(
        base,
        objects=tuple(objects),
        left=Side("open", 99.0),
        right=Side("open", 99.0),
        far=Far("open", 99.0, 0.0, (0.5, 0.5, 0.5)),
        slope_deg=0.0,
    )


def test_the_5cm_rule_on_constructed_objects():
    rng = np.random.default_rng(0)
    low = make_object("box_small", rng, -0.4, 2.5, (0.6, 0.2, 0.2))
    high = make_object("box_small", rng, 0.4, 2.5, (0.2, 0.2, 0.6))
    low = replace(low, height_m=0.04, category="low", parts=(replace(low.parts[0], dims=(0.15, 0.04, 0.15)),))
    high = replace(high, height_m=0.06, category="small", parts=(replace(high.parts[0], dims=(0.15, 0.06, 0.15)),))
    frame = render_frame(_plain_scene([low, high]), SynthConfig(render_scale=1))
    obj, label = frame["object_id"], frame["label"]
    assert (obj == 1).sum() > 200 and (obj == 2).sum() > 200
    assert np.all(label[obj == 1] == 1)  # 4 cm: drivable
    assert np.all(label[obj == 2] == 2)  # 6 cm: anomaly
    rec = {o["id"]: o for o in frame["record"]["objects"]}
    assert rec[1]["anomaly"] is False and rec[2]["anomaly"] is True


def test_depth_is_like_the_d415():
    frame = render_frame(_plain_scene([]))
    depth, truth = frame["depth_mm"], frame["true_depth_m"]
    assert depth.dtype == np.uint16 and depth.shape == (720, 1280)
    valid = (depth > 0) & (depth <= 10000)
    assert valid[:, :20].mean() < 0.05 and valid[700:].mean() < 0.05  # invalid left and bottom bands
    assert valid[:, 1260:].mean() < 0.05  # and right band
    both = valid & np.isfinite(truth) & (truth < 6)
    rel = np.abs(depth[both] / 1000.0 - truth[both]) / truth[both]
    assert np.median(rel) < 0.02  # accurate on the whole
    near, far = both & (truth < 2), both & (truth > 4)
    err_near = np.median(np.abs(depth[near] / 1000.0 - truth[near]))
    err_far = np.median(np.abs(depth[far] / 1000.0 - truth[far]))
    assert err_far > 3 * err_near  # error grows with distance (squared in theory)
    assert (depth[np.isinf(truth)] <= 10000).sum() == (depth[np.isinf(truth)] == 0).sum()  # sky: 0 or > 10 m


def test_layout_is_read_back(tmp_path):
    names = generate_dataset(tmp_path, 4, seed=1, progress=False)
    refs = list_frames(tmp_path)
    assert [r.name for r in refs] == names
    r = refs[0]
    assert read_rgb(r.rgb).shape == (720, 1280, 3)
    assert read_depth(r.depth).dtype == np.uint16
    assert set(np.unique(read_label(r.label))) <= {0, 1, 2}
    assert (tmp_path / "depth_u8" / r.name).is_file()
    scene = json.loads((tmp_path / "scene" / f"{r.stem}.json").read_text())
    assert {"camera", "objects", "ground"} <= set(scene)
    splits = [(tmp_path / f"{s}.txt").read_text().split() for s in ("train", "val", "test")]
    assert sorted(sum(splits, [])) == sorted(n[:-4] for n in names)
    assert [x.name for x in list_frames(tmp_path, split="train")] == [n + ".png" for n in splits[0]]


def test_demo_end_to_end(tmp_path):
    from drivable.demo import DemoSettings, run_demo

    out = tmp_path / "demo"
    report = run_demo(out, DemoSettings(n=4, workers=1, train_epochs=3), real_dir=None, progress=False)
    assert not report.problems
    text = report.path.read_text()
    assert "reference mode" in text and "default mode" in text
    # the report's numbers are the label generator's real scores on exact labels
    assert report.scores["synthetic/default"].miou > 0.7
    assert report.scores["synthetic/default"].miou > report.scores["synthetic/reference"].miou
    assert f"**{100 * report.scores['synthetic/default'].miou:.1f}**" in text
    for line in text.splitlines():
        if line.startswith("!["):
            assert (out / line[line.index("(") + 1 : -1]).is_file()
    assert (out / "report.html").is_file()
    # the paper's baselines beside the label generator, the paper's numbers next to ours
    assert "| evd | EVD |" in text and "| nlpr | NLPR |" in text and "52.2" in text and "30.4" in text
    assert report.scores["synthetic/evd"].classes["drivable"].iou > 0.7
    pytest.importorskip("torch")
    assert "fastrgbd trained on them" in text and "network" in report.scores


def test_demo_exits_non_zero_when_a_frame_fails(tmp_path, monkeypatch, capsys):
    import drivable.labelling
    from drivable.cli import main
    from drivable.geometry import FrameError

    real = drivable.labelling.generate_label_in_stream

    def flaky(rgb, depth, *args, **kwargs):
        if flaky.calls == 1:  # the second frame
            flaky.calls += 1
            raise FrameError("injected failure")
        flaky.calls += 1
        return real(rgb, depth, *args, **kwargs)

    flaky.calls = 0
    monkeypatch.setattr(drivable.labelling, "generate_label_in_stream", flaky)
    code = main(["demo", "--out", str(tmp_path / "demo"), "--n", "3", "--workers", "1", "--no-real", "--quiet", "--train-epochs", "0"])
    assert code == 1
    assert "injected failure" in capsys.readouterr().err
    assert "Frames that failed" in (tmp_path / "demo" / "report.md").read_text()


def test_a_presets_sensor_takes_the_cameras_own_stereo_error():
    """A camera file named as a preset but with its own disparity error (a D435
    measured noisier) is rendered with that error; the presets with their own."""
    from drivable.cameras import CAMERAS
    from drivable.geometry import DepthNoise
    from drivable.synth.sensor import SYNTH_SENSORS, sensor_for

    for camera in CAMERAS.values():
        assert sensor_for(camera) is SYNTH_SENSORS[camera.name]
        if camera.noise.kind == "stereo":
            assert sensor_for(camera).noise_px == pytest.approx(camera.noise.disparity_px)
    noisier = replace(CAMERAS["d435"], noise=DepthNoise("stereo", disparity_px=0.5))
    assert sensor_for(noisier).noise_px == 0.5 and sensor_for(noisier).left_band == SYNTH_SENSORS["d435"].left_band
