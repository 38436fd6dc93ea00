"""The ``drivable`` command end to end."""

import json
import subprocess
import sys

import pytest

from drivable.cli import main
from drivable.dataset import read_label

from helpers import synthetic_dataset


def test_label_and_evaluate_end_to_end(tmp_path, capsys):
    data = synthetic_dataset(tmp_path / "data", n=3)
    out = tmp_path / "out"
    assert main(["label", str(data), "--out", str(out), "--vis", "--full-size", "--workers", "2", "--quiet"]) == 0
    for k in range(3):
        name = f"frame{k:02d}"
        label = read_label(out / "label" / f"{name}.png")
        assert label.shape == (480, 640)
        assert read_label(out / "label_full" / f"{name}.png").shape == (720, 1280)
        assert (out / "vis" / f"{name}.png").stat().st_size > 0
        assert (out / "stages" / f"{name}.png").stat().st_size > 0
        record = json.loads((out / "label" / f"{name}.json").read_text())
        assert record["status"] == "ok"
        assert record["camera"]["height_m"] == pytest.approx(0.5, abs=0.02)
        assert record["camera"]["pitch_deg"] == pytest.approx(6.0, abs=0.5)
        assert [a["class"] for a in record["anomalies"]] == ["small"]
        assert record["anomalies"][0]["height_cm"] == pytest.approx(12.0, abs=1.0)
    assert not list((out / "label").glob("*.tmp"))  # atomic writes leave no temporaries

    js = tmp_path / "scores.json"
    assert main(["evaluate", str(out), str(data), "--json", str(js)]) == 0
    printed = capsys.readouterr().out
    assert "Anomaly" in printed and "All" in printed
    scores = json.loads(js.read_text())
    assert set(scores) == {"classes", "mean", "mean_over", "frames"}
    assert set(scores["frames"]) == {"frame00", "frame01", "frame02"}
    for cls in ("unknown", "drivable", "anomaly"):
        for key in ("precision", "recall", "iou", "f1"):
            assert 0.0 <= scores["classes"][cls][key] <= 1.0
    assert scores["classes"]["anomaly"]["iou"] > 0.8  # an exact box is found


def test_full_size_predictions_are_evaluated_in_the_processing_geometry(tmp_path):
    data = synthetic_dataset(tmp_path / "data", n=1)
    out = tmp_path / "out"
    assert main(["label", str(data), "--out", str(out), "--full-size", "--quiet"]) == 0
    small, full = tmp_path / "s.json", tmp_path / "f.json"
    assert main(["evaluate", str(out / "label"), str(data), "--json", str(small)]) == 0
    assert main(["evaluate", str(out / "label_full"), str(data), "--json", str(full)]) == 0
    a, b = json.loads(small.read_text()), json.loads(full.read_text())
    assert a["mean"]["iou"] == pytest.approx(b["mean"]["iou"], abs=0.005)


def test_real_frames_through_the_command(gmrpd_dir, tmp_path):
    out = tmp_path / "out"
    assert main(["label", str(gmrpd_dir), "--out", str(out), "--mode", "reference", "--quiet"]) == 0
    js = tmp_path / "scores.json"
    assert main(["evaluate", str(out), str(gmrpd_dir), "--json", str(js)]) == 0
    assert json.loads(js.read_text())["mean"]["iou"] == pytest.approx(0.78, abs=0.01)


def test_console_script_help():
    proc = subprocess.run([sys.executable, "-m", "drivable.cli", "label", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0
    assert "--workers" in proc.stdout and "--vis" in proc.stdout and "--mode" in proc.stdout


def test_a_wrong_out_is_named_before_any_frame_is_read(tmp_path, capsys, monkeypatch):
    """``label``, ``baseline`` and ``run`` refuse an output inside their input, or a
    file, at once: before the frames are sampled to judge the camera (seconds on a
    large recording) and before any frame is labelled."""
    import drivable.noise

    data = synthetic_dataset(tmp_path / "data", n=2)
    (tmp_path / "a-file").write_text("mine")

    def sampled(*args, **kwargs):
        raise AssertionError("frames were sampled before the output was checked")

    monkeypatch.setattr(drivable.noise, "folder_sample", sampled)
    for argv, said in ((["label", str(data), "--out", str(data / "labels")], "inside the input"),
                       (["baseline", "evd", str(data), "--out", str(data)], "is also an input"),
                       (["run", str(data), "--out", str(data / "run")], "inside the input"),
                       (["label", str(data), "--out", str(tmp_path / "a-file")], "is not a folder")):
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        assert said in captured.err and "Traceback" not in captured.err, argv
        assert "camera:" not in captured.out, argv
    assert (tmp_path / "a-file").read_text() == "mine" and not (data / "labels").exists() and not (data / "run").exists()
