"""Trust: the user's files are never written over, checkpoints are data, every
failure is a message, interrupted batches resume to the same outputs, and
scores do not flatter (README, "Reliability")."""

from __future__ import annotations

import csv
import io
import json
import os
import pickle
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from drivable.cli import main
from drivable.dataset import DatasetError, list_frames, read_split, write_png
from drivable.metrics import evaluate_folders, format_table, scores_from_confusion, scores_to_json
from drivable.outputs import MANIFEST

from helpers import synthetic_dataset

torch = pytest.importorskip("torch")

CLI = [sys.executable, "-m", "drivable.cli"]


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture()
def data(tmp_path, gmrpd_dir) -> Path:
    """A writable copy of the real frames (with their hand labels)."""
    d = tmp_path / "data"
    shutil.copytree(gmrpd_dir, d)
    return d


# --------------------------------------------------------------------------- 1. inputs are read-only
def test_no_command_writes_into_its_inputs(data, tmp_path, capsys):
    before = _tree(data)
    for argv in (
        ["label", str(data), "--out", str(data)],
        ["label", str(data), "--out", str(data / "labels")],
        ["label", str(data / "label" / ".."), "--out", str(data / "label")],
        ["synth", "--n", "2", "--out", str(data)],  # a real dataset: its split lists and frames stay
        ["label", str(data), "--out", str(data), "--overwrite"],  # --overwrite never applies to inputs
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and "Traceback" not in err
    assert _tree(data) == before
    # a folder of someone else's files is refused too, whatever the flags
    other = tmp_path / "notes"
    other.mkdir()
    (other / "todo.txt").write_text("mine")
    for argv in (["label", str(data), "--out", str(other)], ["synth", "--n", "1", "--out", str(other), "--overwrite"]):
        assert main(argv) == 2
        assert "did not write" in capsys.readouterr().err
    assert (other / "todo.txt").read_text() == "mine" and len(list(other.iterdir())) == 1


def test_a_second_run_resumes_and_other_settings_are_refused(data, tmp_path, capsys):
    out = tmp_path / "labels"
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    first = _tree(out)
    assert json.loads((out / MANIFEST).read_text())["settings"]["mode"] == "default"
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    assert "nothing to do: all 5 frames" in capsys.readouterr().out
    assert _tree(out) == first  # nothing relabelled
    # a frame whose record is missing (a kill before it was written) is done again
    (out / "label" / "example03.json").unlink()
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    assert "1 labelled" in capsys.readouterr().out and (out / "label" / "example03.json").is_file()
    # another mode into the same folder would leave a silent mix: refused, with the differences
    assert main(["label", str(data), "--out", str(out), "--mode", "reference", "--quiet"]) == 2
    assert "mode: 'default' -> 'reference'" in capsys.readouterr().err
    assert main(["label", str(data), "--out", str(out), "--mode", "reference", "--quiet", "--overwrite"]) == 0
    assert json.loads((out / "label" / "example01.json").read_text())["mode"] == "reference"


def test_outputs_get_the_users_umask_and_no_temporaries(data, tmp_path):
    out = tmp_path / "labels"
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    mask = os.umask(0)
    os.umask(mask)
    for p in out.rglob("*"):
        if p.is_file():
            assert p.stat().st_mode & 0o777 == 0o666 & ~mask, p
    assert not list(out.rglob(".*.tmp"))


def test_unusable_outputs_are_one_line_errors(data, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = {
        "exists and is not a folder": ["label", str(data), "--out", str(afile)],
        "Not a directory": ["label", str(data), "--out", str(afile / "sub")],
        "--json is a folder": ["evaluate", str(data), str(data), "--json", str(tmp_path)],
        "not a scores file": ["evaluate", str(data / "reference-sslg"), str(data), "--json", str(afile)],
    }
    for expected, argv in cases.items():
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert afile.read_text() == "x"
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        assert main(["label", str(data), "--out", str(locked / "out")]) == 2
        assert "ermission denied" in capsys.readouterr().err
    elif Path("/proc/self").is_dir():  # where not even root can make a folder
        assert main(["label", str(data), "--out", "/proc/drivable-out"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: /proc/drivable-out") and len(err.strip().splitlines()) == 1, err


# --------------------------------------------------------------------------- 2. checkpoints are data
class _RunsCode:
    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    """A tiny synthetic dataset and a checkpoint trained on it for one epoch."""
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.train import train
    from drivable.synth import SynthConfig, generate_dataset
    from drivable.cameras import CAMERAS

    root = tmp_path_factory.mktemp("trust")
    generate_dataset(root / "data", 6, seed=3, config=SynthConfig(camera=CAMERAS["kinect"]), progress=False)
    cfg = TrainConfig(model="fastrgbd", width=0.25, data=DataConfig(size=(32, 48)), epochs=1, seed=0)
    result = train(root / "data", "manual", root / "run", cfg, progress=False)
    return root / "data", result.last_checkpoint


def _crafted_checkpoints(folder: Path, good: Path, marker: Path) -> dict[str, Path]:
    """Ten files that are not usable checkpoints; none may run code or be accepted."""
    folder.mkdir()
    files: dict[str, Path] = {}

    def add(name: str, data: bytes) -> None:
        files[name] = folder / f"{name}.pt"
        files[name].write_bytes(data)

    buf = io.BytesIO()
    torch.save({"format": "drivable-checkpoint-1", "model": "fastrgbd", "x": _RunsCode(marker)}, buf)
    add("torch-save-running-code", buf.getvalue())
    add("raw-pickle-running-code", pickle.dumps({"format": "drivable-checkpoint-1", "x": _RunsCode(marker)}))
    buf = io.BytesIO()
    torch.save(torch.nn.Conv2d(1, 1, 1), buf)  # a whole module: classes to import
    add("whole-module", buf.getvalue())
    good_bytes = good.read_bytes()
    add("truncated-half", good_bytes[: len(good_bytes) // 2])
    add("truncated-head", good_bytes[:64])
    add("random", np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    add("empty", b"")
    buf = io.BytesIO()
    torch.save({"weights": torch.zeros(3)}, buf)
    add("foreign-tensors", buf.getvalue())
    ck = torch.load(good, weights_only=True)
    buf = io.BytesIO()
    torch.save({**ck, "model": "no-such-net"}, buf)
    add("edited-model-name", buf.getvalue())
    buf = io.BytesIO()
    torch.save({**ck, "width": 1.0}, buf)  # another model's size: the weights do not fit
    add("another-width", buf.getvalue())
    return files


def test_ten_crafted_checkpoints_run_no_code_and_are_refused_everywhere(trained, tmp_path, capsys):
    data, good = trained
    marker = tmp_path / "code-ran"
    files = _crafted_checkpoints(tmp_path / "crafted", good, marker)
    assert len(files) == 10
    for name, path in files.items():
        run = tmp_path / f"run-{name}"
        shutil.copytree(good.parent, run)  # the run's own folder, its last.pt replaced
        shutil.copy(path, run / "last.pt")
        resume = ["train", str(data), "--out", str(run), "--model", "fastrgbd", "--width", "0.25", "--size", "32", "48",
                  "--epochs", "2", "--resume", "--quiet"]
        for argv in (
            resume,
            ["predict", str(data), "--checkpoint", str(path), "--out", str(tmp_path / f"pred-{name}"), "--quiet"],
            ["export", str(path), str(tmp_path / f"{name}.onnx")],
        ):
            assert main(argv) == 2, (name, argv[0])
            err = capsys.readouterr().err
            assert (str(path) if argv is not resume else str(run / "last.pt")) in err and "Traceback" not in err, (name, err)
        assert not (tmp_path / f"{name}.onnx").exists()
    assert not marker.exists(), "a crafted checkpoint ran code"


def test_resume_checks_its_checkpoint_and_settings(trained, tmp_path, capsys):
    data, good = trained
    base = ["train", str(data), "--out", str(tmp_path / "run"), "--model", "fastrgbd", "--width", "0.25", "--size", "32", "48", "--quiet"]
    assert main(base + ["--resume"]) == 2
    assert "no training run to continue" in capsys.readouterr().err
    assert main(base + ["--epochs", "1"]) == 0
    assert main(base + ["--epochs", "1"]) == 2
    assert "--resume continues it, --overwrite starts it over" in capsys.readouterr().err
    assert main(base + ["--epochs", "2", "--lr", "0.5", "--resume"]) == 2
    assert "lr: 0.001 -> 0.5" in capsys.readouterr().err
    assert main(base[:6] + ["--model", "segnet", "--width", "0.25", "--size", "32", "48", "--resume", "--quiet"]) == 2
    assert "'fastrgbd' -> 'segnet'" in capsys.readouterr().err
    # a damaged last.pt is refused with its path, not a traceback
    (tmp_path / "run" / "last.pt").write_bytes(good.read_bytes()[:100])
    assert main(base + ["--epochs", "2", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "last.pt: truncated" in err and "Traceback" not in err
    assert main(base + ["--epochs", "0"]) == 2
    assert "epochs must be at least 1" in capsys.readouterr().err


def test_predict_never_writes_into_its_data_and_takes_a_split(trained, tmp_path, capsys):
    data, good = trained
    before = _tree(data)
    assert main(["predict", str(data), "--checkpoint", str(good), "--out", str(data), "--quiet"]) == 2
    assert main(["predict", str(data), "--checkpoint", str(good), "--out", str(good.parent), "--quiet"]) == 2  # holds the checkpoint
    assert "read-only" in capsys.readouterr().err
    assert _tree(data) == before
    out = tmp_path / "pred"
    assert main(["predict", str(data), "--checkpoint", str(good), "--out", str(out), "--split", "test", "--quiet"]) == 0
    assert sorted(p.name for p in (out / "label").glob("*.png")) == [f"{s}.png" for s in read_split(data, "test")]
    assert main(["evaluate", str(out), str(data), "--split", "test"]) == 0


# --------------------------------------------------------------------------- 3. atomic, honest export
def test_export_refuses_to_write_over_what_is_not_its_own_and_fails_loudly(trained, tmp_path, monkeypatch, capsys):
    import onnxruntime

    _, good = trained
    onnx_path = tmp_path / "new" / "folder" / "model.onnx"  # a missing folder is made
    assert main(["export", str(good), str(onnx_path)]) == 0
    first = onnx_path.read_bytes()
    assert main(["export", str(good), str(onnx_path)]) == 2
    assert "--overwrite replaces it" in capsys.readouterr().err
    assert main(["export", str(good), str(onnx_path), "--overwrite"]) == 0
    assert onnx_path.read_bytes() == first  # the export is deterministic
    theirs = tmp_path / "theirs.onnx"
    theirs.write_bytes(b"someone's model")
    assert main(["export", str(good), str(theirs), "--overwrite"]) == 2
    assert "not a model drivable exported" in capsys.readouterr().err and theirs.read_bytes() == b"someone's model"
    assert main(["export", str(good), str(good)]) == 2
    # onnxruntime disagreeing with PyTorch: loud, and nothing replaces the good file
    real_run = onnxruntime.InferenceSession.run
    monkeypatch.setattr(onnxruntime.InferenceSession, "run", lambda self, *a, **k: [o + 1.0 for o in real_run(self, *a, **k)])
    assert main(["export", str(good), str(onnx_path), "--overwrite"]) == 2
    assert "differ from PyTorch's" in capsys.readouterr().err
    assert onnx_path.read_bytes() == first


# --------------------------------------------------------------------------- 4. names are names
def test_split_lists_hold_exact_names(tmp_path):
    root = synthetic_dataset(tmp_path / "d", 2)
    for k, name in enumerate(["cam.v2.png", "cam.png"]):
        (root / "rgb" / f"frame{k:02d}.png").rename(root / "rgb" / name)
        (root / "depth_u16" / f"frame{k:02d}.png").rename(root / "depth_u16" / name)
    (root / "test.txt").write_bytes("\ufeffcam.v2\n# a comment\n\n".encode())
    assert read_split(root, "test") == ["cam.v2"]
    assert [r.name for r in list_frames(root, "test")] == ["cam.v2.png"]
    (root / "val.txt").write_text("cam.png\n")
    assert [r.name for r in list_frames(root, "val")] == ["cam.png"]
    for bad in ("../cam", "sub/cam", "..\\cam"):
        (root / "train.txt").write_text(bad + "\n")
        with pytest.raises(DatasetError, match=r"train.txt, line 1: .* is not a frame name"):
            read_split(root, "train")


# --------------------------------------------------------------------------- 5. stopped and resumed
def _comparable(root: Path) -> dict[str, object]:
    """Every file of an output tree, timings aside; checkpoints by their tensors."""
    out: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        if not p.is_file():
            continue
        key = str(p.relative_to(root))
        if p.suffix == ".json":
            out[key] = _drop_timings(json.loads(p.read_text()))
        elif p.suffix == ".csv":
            out[key] = [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(p.open())]
        elif p.suffix == ".pt":
            ck = torch.load(p, weights_only=True)
            out[key] = ({k: v.numpy().tobytes() for k, v in ck["state_dict"].items()}, ck["epoch"], _drop_timings(ck["history"]))
        else:
            out[key] = p.read_bytes()
    return out


def _drop_timings(record):
    if isinstance(record, dict):
        return {k: _drop_timings(v) for k, v in record.items() if k not in ("timings_ms", "seconds")}
    if isinstance(record, list):
        return [_drop_timings(v) for v in record]
    return record


def _timed(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(CLI + argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _killed_then_finished(first: list[str], again: list[str], started, seconds: float, rng: random.Random) -> None:
    """Kill -9 the command twice at random moments, then run it to its end
    (``again`` once ``started()`` says an earlier attempt left something)."""
    for _ in range(2):
        p = subprocess.Popen(CLI + (again if started() else first), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.3, 0.95) * seconds)
        p.kill()
        p.wait()
    done = subprocess.run(CLI + (again if started() else first), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert done.returncode == 0, done.stderr


def test_kill_9_at_random_moments_then_resume_gives_the_uninterrupted_outputs(data, trained, tmp_path):
    rng = random.Random(20261214)
    synth_data, good = trained
    train_args = ["train", str(synth_data), "--model", "fastrgbd", "--width", "0.25", "--size", "64", "96", "--epochs", "10", "--quiet"]
    jobs = {  # command, what a re-run adds once an attempt has started, the output
        "label": (["label", str(data), "--vis", "--quiet", "--out"], [], "dir"),
        "synth": (["synth", "--n", "8", "--camera", "kinect", "--quiet", "--out"], [], "dir"),
        "train": (train_args + ["--out"], ["--resume"], "dir"),
        "export": (["export", str(good)], ["--overwrite"], "file"),
    }
    for name, (argv, again_extra, kind) in jobs.items():
        ref, out = tmp_path / f"{name}-ref", tmp_path / f"{name}-killed"
        if kind == "file":
            ref, out = ref.with_suffix(".onnx"), out.with_suffix(".onnx")
        seconds = _timed(argv + [str(ref)])
        started = (lambda o=out: o.is_file()) if kind == "file" else (lambda o=out: (o / MANIFEST).is_file())
        _killed_then_finished(argv + [str(out)], argv + [str(out)] + again_extra, started, seconds, rng)
        if kind == "file":
            assert out.read_bytes() == ref.read_bytes()
            assert not list(tmp_path.glob(".*.tmp"))
            continue
        assert not list(out.rglob(".*.tmp")), f"{name}: a temporary file is left"
        got, want = _comparable(out), _comparable(ref)
        assert got.keys() == want.keys(), name
        for key in want:
            assert got[key] == want[key], f"{name}: {key} differs from the uninterrupted run"


def _ctrl_c_as_in_a_terminal() -> None:
    """A command started from a terminal has SIGINT's default action; a background
    job (this suite run with ``&``) has it ignored, and its children inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigterm_and_ctrl_c_stop_cleanly_with_a_summary(data, tmp_path):
    # SIGTERM goes to the command; Ctrl-C's SIGINT to its whole process group (workers included)
    many = tmp_path / "many"  # (the real frames four times over: the batch still runs when the signal comes)
    for sub in ("rgb", "depth_u16"):
        (many / sub).mkdir(parents=True)
        for f in sorted((data / sub).glob("*.png")):
            for k in range(4):
                shutil.copy(f, many / sub / f"{f.stem}-{k}{f.suffix}")
    data = many
    for sig, status, group, workers in ((signal.SIGTERM, 143, False, "2"), (signal.SIGINT, 130, True, "2"), (signal.SIGTERM, 143, False, "1")):
        out = tmp_path / f"out-{sig}-{workers}"
        p = subprocess.Popen(CLI + ["label", str(data), "--out", str(out), "--vis", "--workers", workers, "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                             preexec_fn=_ctrl_c_as_in_a_terminal)
        for _ in range(400):  # wait until the batch runs
            if (out / MANIFEST).is_file():
                break
            time.sleep(0.02)
        time.sleep(0.3)
        os.killpg(p.pid, sig) if group else p.send_signal(sig)
        _, err = p.communicate(timeout=60)
        assert p.returncode == status, err
        assert "Traceback" not in err and "BrokenPipe" not in err, err
        assert "stopped:" in err and "re-run the same command" in err, err
        assert subprocess.run(CLI + ["label", str(data), "--out", str(out), "--vis", "--quiet"], capture_output=True).returncode == 0
        assert len(list((out / "label").glob("*.json"))) == 20


def test_a_closed_pipe_is_not_a_traceback(data, tmp_path):
    p = subprocess.Popen(CLI + ["evaluate", str(data / "reference-sslg"), str(data)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader went away, as with `| head -0`
    err = p.stderr.read().decode()
    p.wait()
    assert "Traceback" not in err, err


# --------------------------------------------------------------------------- 6. every failure a message
def test_an_internal_error_is_marked_as_a_bug(monkeypatch, capsys, tmp_path):
    import drivable.cli as cli

    def broken(args):
        raise ZeroDivisionError("oops")

    monkeypatch.setitem(cli.HANDLERS, "evaluate", broken)
    assert main(["evaluate", str(tmp_path), str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "ZeroDivisionError" in err and "a bug in drivable" in err


# --------------------------------------------------------------------------- 7. scores that do not flatter
def test_a_class_never_predicted_has_no_precision_and_the_mean_says_so():
    conf = np.array([[50, 5, 0], [5, 40, 0], [3, 2, 0]])  # anomalies present, never predicted
    s = scores_from_confusion(conf)
    assert np.isnan(s.classes["anomaly"].precision) and s.classes["anomaly"].recall == 0.0
    assert s.mean_over["precision"] == ("unknown", "drivable")
    assert s.mean.precision == pytest.approx(np.mean([50 / 58, 40 / 47]))
    table = format_table({"net": s})
    assert "     -" in table and "anomaly precision" in table
    js = scores_to_json(s, {})
    assert js["classes"]["anomaly"]["precision"] is None and json.dumps(js)  # valid JSON, no NaN


def test_evaluate_split_and_ignore_index(data, tmp_path, capsys):
    (data / "test.txt").write_text("example02\nexample04.png\n")
    ev = evaluate_folders(data / "reference-sslg", data, split="test")
    assert sorted(ev.frames) == ["example02", "example04"]
    assert main(["evaluate", str(data / "reference-sslg"), str(data), "--split", "test"]) == 0
    assert "2 frames" in capsys.readouterr().out
    # ground truth that marks pixels to ignore with 255
    gt = tmp_path / "gt"
    from drivable.dataset import read_label

    for name in ("example01.png",):
        label = read_label(data / "label" / name)
        label[:100] = 255
        write_png(gt / "label" / name, label)
    assert main(["evaluate", str(data / "reference-sslg"), str(gt)]) == 2  # 255 is not a class
    assert "--ignore-index" in capsys.readouterr().err
    assert main(["evaluate", str(data / "reference-sslg"), str(gt), "--ignore-index", "255"]) == 0


# --------------------------------------------------------------------------- 8. defaults for this machine
def test_help_shows_every_default():
    from drivable.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        formatter = p._get_formatter()
        for action in p._actions:
            if action.option_strings and action.dest != "help" and action.help:
                assert "%(default)" in formatter._get_help_string(action), (name, action.dest)


def test_a_long_training_run_is_estimated_and_a_quick_recipe_offered():
    from drivable.nets.config import TrainConfig
    from drivable.nets.train import QUICK_CPU_RECIPE, _estimate_note

    note = _estimate_note(TrainConfig(), seconds_per_batch=2.0, batches=100, epochs_left=400)
    assert "about 25.6 h" in note and QUICK_CPU_RECIPE in note
    assert _estimate_note(TrainConfig(), seconds_per_batch=0.01, batches=10, epochs_left=10) is None


def test_bf16_on_a_cpu_that_emulates_it_gets_a_note(tmp_path, monkeypatch):
    import torch

    from drivable.nets import train
    from drivable.nets.config import TrainConfig

    cpus = {"amx": "flags\t\t: fpu sse2 avx2 amx_bf16 amx_tile\n", "avx512": "flags : avx2 avx512f avx512_bf16\n",
            "avx2": "processor : 0\nflags\t\t: fpu sse2 avx avx2\n", "none": "processor : 0\n"}
    for name, text in cpus.items():
        (tmp_path / name).write_text(text)
    found = {name: train.native_bf16(tmp_path / name) for name in cpus}
    assert found == {"amx": True, "avx512": True, "avx2": False, "none": None}
    assert train.native_bf16(tmp_path / "missing") is None
    monkeypatch.setattr(train, "native_bf16", lambda: False)
    note = train.bf16_note(TrainConfig(bf16=True), torch.device("cpu"))
    assert "--bf16" in note and "emulated" in note and "leave --bf16 out" in note
    assert train.bf16_note(TrainConfig(bf16=False), torch.device("cpu")) is None
    assert train.bf16_note(TrainConfig(bf16=True), torch.device("cuda")) is None
    monkeypatch.setattr(train, "native_bf16", lambda: True)
    assert train.bf16_note(TrainConfig(bf16=True), torch.device("cpu")) is None


@pytest.mark.parametrize("argv, expected", [
    (["label", "{data}", "--out", "{tmp}/o", "--proc-size", "0", "0"], "too small"),
    (["label", "{data}", "--out", "{tmp}/o", "--crop", "0", "0", "0", "0"], "does not fit"),
    (["label", "{data}", "--out", "{tmp}/o", "--camera", "{tmp}/bad.yaml"], "unreadable camera file"),
    (["label", "{data}", "--out", "{tmp}/o", "--camera", "nosuch"], "neither a camera file nor a preset"),
    (["label", "{data}", "--out", "{tmp}/o", "--workers", "0"], "at least 1"),
    (["label", "{data}", "--out", "{tmp}/o", "--split", "test"], "split list not found"),
    (["train", "{data}", "--out", "{tmp}/o", "--labels", "{tmp}/nope"], "labels folder not found"),
    (["train", "{data}", "--out", "{tmp}/o", "--model", "nosuch"], "unknown model"),
    (["train", "{data}", "--out", "{tmp}/o", "--size", "0", "0"], "at least 8x8"),
    (["predict", "{data}", "--checkpoint", "{tmp}", "--out", "{tmp}/o"], "checkpoint not found"),
    (["export", "{tmp}/none.pt", "{tmp}/m.onnx"], "checkpoint not found"),
    (["evaluate", "{tmp}/nope", "{data}"], "folder not found"),
    (["synth", "--n", "0", "--out", "{tmp}/o"], "at least 1"),
])
def test_bad_arguments_are_one_line_errors(data, tmp_path, capsys, argv, expected):
    (tmp_path / "bad.yaml").write_text("a: [1, 2\n")
    argv = [a.format(data=data, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expected in err and len(err.strip().splitlines()) == 1, err


def test_workers_start_with_ctrl_c_ignored():
    # a SIGINT to the process group while a worker is still starting must not reach it
    # (before init_worker runs): the fork server the workers come from ignores it
    import multiprocessing as mp

    from drivable.parallel import _pool

    if "forkserver" not in mp.get_all_start_methods():
        pytest.skip("no fork server on this platform")
    before = signal.getsignal(signal.SIGINT)  # (SIG_IGN where the suite runs as a background job)
    with _pool(1) as pool:
        assert pool.map(signal.getsignal, [signal.SIGINT]) == [signal.SIG_IGN]
    with mp.get_context("forkserver").Pool(1) as bare:  # (no initializer: what a worker starts with)
        assert bare.map(signal.getsignal, [signal.SIGINT]) == [signal.SIG_IGN]
    assert signal.getsignal(signal.SIGINT) is before
