"""Quality floors on the five real GMRPD frames (pooled like Table I)."""

import numpy as np
import pytest

from drivable import generate_label, params_for_mode
from drivable.metrics import ConfusionAccumulator


def run_mode(frames, mode, **overrides):
    params = params_for_mode(mode, **overrides)
    acc, agreement = ConfusionAccumulator(), {}
    for name, f in frames.items():
        result = generate_label(f["rgb"], f["depth"], params)
        assert result.ok, result.message
        assert result.label.shape == (480, 640) and result.label.dtype == np.uint8
        acc.add(result.label, f["gt"], name=name)
        agreement[name] = float((result.label == f["reference"]).mean())
    return acc.scores(), {k: v.miou for k, v in acc.frames.items()}, agreement


@pytest.fixture(scope="module")
def reference_run(real_frames):
    return run_mode(real_frames, "reference")


@pytest.fixture(scope="module")
def default_run(real_frames):
    return run_mode(real_frames, "default")


def test_reference_mode_reproduces_the_published_demo(reference_run):
    pooled, per_frame, agreement = reference_run
    for name, share in agreement.items():
        assert share >= 0.95, f"{name}: only {share:.3f} of pixels agree with reference-sslg"
    assert pooled.miou == pytest.approx(0.78, abs=0.01)
    # the data README's per-frame scores of the authors' labels
    published = {"example01.png": 0.759, "example02.png": 0.726, "example03.png": 0.656, "example04.png": 0.799, "example05.png": 0.752}
    for name, miou in published.items():
        assert per_frame[name] == pytest.approx(miou, abs=0.01)


def test_default_mode_beats_the_reference(default_run, reference_run):
    pooled, per_frame, _ = default_run
    assert pooled.miou >= 0.86
    assert pooled.classes["anomaly"].iou >= 0.68
    # boundaries are no anomalies: precision well above the 76.5 % of the rule-less
    # default mode, at the same recall (78.9 %)
    assert pooled.classes["anomaly"].precision >= 0.84
    assert pooled.classes["anomaly"].recall >= 0.78
    ref_frames = reference_run[1]
    for name, miou in per_frame.items():
        assert miou >= ref_frames[name], f"{name}: default {miou:.3f} < reference {ref_frames[name]:.3f}"


def test_paper_mode_runs_with_the_paper_reading_of_the_lines(real_frames):
    pooled, per_frame, _ = run_mode(real_frames, "paper")
    # the paper's multi-line reading is measurably worse than the demo's single line
    assert 0.5 < pooled.miou < 0.78


def test_default_mode_reports_a_plausible_camera_pose(real_frames):
    for name, f in real_frames.items():
        result = generate_label(f["rgb"], f["depth"], params_for_mode("default"))
        pose = result.camera_pose
        assert 0.30 < pose["height_m"] < 0.42, name  # the wheelchair camera sits ~35 cm up
        assert 2.0 < pose["pitch_deg"] < 12.0, name
        assert abs(pose["roll_deg"]) < 3.0, name
        # every frame holds an anomaly; the records describe the label's anomaly
        # pixels and their class follows their height
        assert result.anomalies, name
        assert sum(a["pixels"] for a in result.anomalies) <= int((result.label == 2).sum())
        assert sum(a["pixels"] for a in result.anomalies) >= 0.9 * (result.label == 2).sum(), name
        for a in result.anomalies:
            h = a["height_cm"]
            if h is not None and abs(h - 15) > 0.1 and abs(h - 5) > 0.1:  # (rounded to 1 mm)
                expected = "large" if h > 15 else "small" if h >= 5 else "low"
                assert a["class"] == expected, a
                assert 1.0 < a["distance_m"] < 6.5, a


def test_the_real_frames_recorded_at_640x360(real_frames, gmrpd_dir):
    """The D415 at 640x360 (a smaller stream; its camera and GMRPD's crop scaled by
    half, processed at 640x480): the walkway's kerb, cut off where the smaller
    image's trusted range ends, bounds the drivable area and is no anomaly."""
    from dataclasses import replace

    import cv2

    from drivable.dataset import read_label
    from drivable.geometry import D415, FrameGeometry

    cx, cy = D415.principal_point
    camera = replace(D415, fx=D415.fx / 2, width=640, height=360, cx=(cx + 0.5) / 2 - 0.5, cy=(cy + 0.5) / 2 - 0.5)
    geometry = FrameGeometry(360, 640, 0, 345, 90, 550, 480, 640)  # (GMRPD's crop, halved)
    acc = ConfusionAccumulator()
    for name, f in real_frames.items():
        small = [cv2.resize(a, (640, 360), interpolation=i) for a, i in ((f["rgb"], cv2.INTER_AREA), (f["depth"], cv2.INTER_NEAREST),
                                                                       (read_label(gmrpd_dir / "label" / name), cv2.INTER_NEAREST))]
        result = generate_label(small[0], small[1], params_for_mode("default"), camera, geometry)
        acc.add(result.label, geometry.nearest_to_proc(small[2]), name=name)
    frames = {k: round(v.miou, 3) for k, v in acc.frames.items()}
    assert acc.scores().miou > 0.87 and min(frames.values()) > 0.8, (acc.scores().miou, frames)


def test_frames_of_another_size_without_a_camera_keep_the_d415s_field_of_view(real_frames):
    """GMRPD's frames brought to 640x360 with no camera given: the D415 is taken with
    its field of view (its focal length halved), so the camera is found as high above
    the ground as at full size (with the full size's 1367.7 px it was found half as high)."""
    import cv2

    from drivable.cameras import resolve_camera

    choice = resolve_camera(None, frame_size=(640, 360))
    assert choice.camera.fx == pytest.approx(1367.665 / 2) and "field of view" in choice.warning
    for name, f in list(real_frames.items())[:3]:
        full = generate_label(f["rgb"], f["depth"], params_for_mode("default")).camera_pose["height_m"]
        small = [cv2.resize(a, (640, 360), interpolation=i) for a, i in ((f["rgb"], cv2.INTER_AREA), (f["depth"], cv2.INTER_NEAREST))]
        result = generate_label(*small, params_for_mode("default"), choice.camera, choice.geometry)
        assert result.camera_pose["height_m"] == pytest.approx(full, abs=0.01), name
