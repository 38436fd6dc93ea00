"""Bad input: a clear error naming the file, the batch goes on, non-zero exit."""

import json

import cv2
import numpy as np
import pytest

from drivable import FrameError, generate_label
from drivable.cli import main
from drivable.dataset import DatasetError, list_frames, read_depth, write_png

from helpers import scene_frame, synthetic_dataset, write_frame


def run_label(data, out, capsys, *extra):
    code = main(["label", str(data), "--out", str(out), "--quiet", *extra])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_missing_and_empty_folders(tmp_path, capsys):
    code, text = run_label(tmp_path / "nope", tmp_path / "out", capsys)
    assert code == 2 and "no such folder" in text
    (tmp_path / "empty" / "rgb").mkdir(parents=True)
    code, text = run_label(tmp_path / "empty", tmp_path / "out", capsys)
    assert code == 2 and "no PNG images" in text
    (tmp_path / "flat").mkdir()
    code, text = run_label(tmp_path / "flat", tmp_path / "out", capsys)
    assert code == 2 and "no rgb/ folder" in text


def test_each_bad_frame_is_named_and_the_batch_goes_on(tmp_path, capsys):
    data = synthetic_dataset(tmp_path / "data", n=1)  # frame00 is good
    rgb, depth, _ = scene_frame(1)
    # RGB without depth
    write_png(data / "rgb" / "nodepth.png", rgb, rgb=True)
    # truncated PNG
    write_frame(data, "truncated.png", rgb, depth)
    raw = (data / "depth_u16" / "truncated.png").read_bytes()
    (data / "depth_u16" / "truncated.png").write_bytes(raw[: len(raw) // 3])
    # 8-bit depth where 16-bit is expected
    write_frame(data, "depth8.png", rgb, (depth // 40).astype(np.uint8))
    # size mismatch (another aspect: a half-size depth of the same aspect is registered on a coarser grid, and resampled)
    write_frame(data, "mismatch.png", rgb, cv2.resize(depth, (640, 480), interpolation=cv2.INTER_NEAREST))
    # all-invalid depth
    write_frame(data, "nodepthvalues.png", rgb, np.zeros_like(depth))
    # unreadable RGB
    write_frame(data, "garbage.png", rgb, depth)
    (data / "rgb" / "garbage.png").write_bytes(b"not a png")

    out = tmp_path / "out"
    code, text = run_label(data, out, capsys)
    assert code == 1
    assert (out / "label" / "frame00.png").is_file()  # the good frame is labelled
    expectations = {
        "nodepth.png": "no matching depth image",
        "truncated.png": "unreadable or truncated",
        "depth8.png": "8-bit",
        "mismatch.png": "RGB is 1280x720 but depth is 640x480",
        "nodepthvalues.png": "all depth is invalid",
        "garbage.png": "unreadable or truncated",
    }
    for name, message in expectations.items():
        line = next((ln for ln in text.splitlines() if ln.startswith(f"FAILED {name}")), None)
        assert line is not None, f"{name} not reported:\n{text}"
        assert message in line, line
        assert name in line.split(":", 1)[1]  # the file itself is named
        assert not (out / "label" / name).exists()
    assert "1 labelled" in text and "6 failed" in text


def test_a_frame_without_ground_is_all_unknown_and_said_so(tmp_path, capsys):
    # a camera looking straight at a wall: no ground line in the v-disparity map
    wall = np.full((720, 1280), 2000, np.uint16)
    rgb = np.full((720, 1280, 3), 120, np.uint8)
    data = tmp_path / "data"
    write_frame(data, "wall.png", rgb, wall)
    out = tmp_path / "out"
    code, text = run_label(data, out, capsys)
    assert code == 0
    assert "wall.png" in text and "no ground" in text
    label = cv2.imread(str(out / "label" / "wall.png"), cv2.IMREAD_UNCHANGED)
    assert label.shape == (480, 640) and label.max() == 0
    record = json.loads((out / "label" / "wall.json").read_text())
    assert record["status"] == "no_ground_line"


def test_direct_api_rejects_wrong_dtypes_and_sizes():
    rgb, depth, _ = scene_frame(0)
    with pytest.raises(FrameError, match="uint16"):
        generate_label(rgb, depth.astype(np.float32))
    with pytest.raises(FrameError, match="uint8"):
        generate_label(rgb.astype(np.float32), depth)
    with pytest.raises(FrameError, match="1280x720"):
        generate_label(rgb[:360, :640], depth[:360, :640])
    with pytest.raises(FrameError, match="all depth is invalid"):
        generate_label(rgb, np.full_like(depth, 20000))


def test_dataset_reader_errors_name_the_file(tmp_path):
    p = tmp_path / "d.png"
    write_png(p, np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(DatasetError, match="single-channel"):
        read_depth(p)
    with pytest.raises(DatasetError, match="file not found"):
        read_depth(tmp_path / "missing.png")
    root = tmp_path / "ds"
    write_frame(root, "a.png", *scene_frame(0)[:2])
    (root / "train.txt").write_text("a\nb\n")
    with pytest.raises(DatasetError, match="train.txt"):
        list_frames(root, split="train")
    (root / "val.txt").write_text("a.png\n")
    assert [f.name for f in list_frames(root, split="val")] == ["a.png"]


def test_evaluate_reports_missing_predictions(tmp_path, capsys):
    data = synthetic_dataset(tmp_path / "data", n=2)
    for k in range(2):
        write_png(data / "label" / f"frame{k:02d}.png", scene_frame(k)[2])
    out = tmp_path / "out"
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    (out / "label" / "frame01.png").unlink()
    code = main(["evaluate", str(out), str(data)])
    text = capsys.readouterr()
    assert code == 1
    assert "frame01.png" in text.err and "no prediction" in text.err


def test_a_full_disk_stops_the_batch_and_the_same_command_finishes_it(tmp_path, capsys, monkeypatch):
    """A full output disk fails every frame alike: the batch stops at the first
    write it refuses (not one failure per remaining frame, each labelled first),
    says so in one line, keeps what was finished whole, and the same command, once
    there is room, does the rest: the labels of an uninterrupted run."""
    import errno
    import os
    import pickle

    import drivable.dataset
    from drivable.dataset import OutputDiskError

    data = synthetic_dataset(tmp_path / "data", n=4, labels=False)
    assert run_label(data, tmp_path / "whole", capsys)[0] == 0
    real_replace, records = os.replace, []

    def full_after_one_frame(src, dst):
        if str(dst).endswith(".json"):
            records.append(dst)
            if len(records) > 3:  # (the manifest, camera.json and the first frame's record)
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(drivable.dataset.os, "replace", full_after_one_frame)
    out = tmp_path / "out"
    code, text = run_label(data, out, capsys)
    assert code == 2 and "No space left on device" in text and "run the same command again" in text, text
    assert "Traceback" not in text and text.count("No space left") == 1 and len(records) == 4, text  # (no frame after it)
    assert [p.name for p in (out / "label").glob("*.json")] == ["frame00.json"] and not list(out.rglob("*.tmp"))
    monkeypatch.setattr(drivable.dataset.os, "replace", real_replace)
    code, text = run_label(data, out, capsys)
    assert code == 0 and "3 frames" in text, text
    for ref in list_frames(data):
        assert np.array_equal(cv2.imread(str(out / "label" / ref.name), cv2.IMREAD_UNCHANGED),
                              cv2.imread(str(tmp_path / "whole" / "label" / ref.name), cv2.IMREAD_UNCHANGED))
    # a worker's stops its batch too: the pool hands the exception back to the parent, pickled
    again = pickle.loads(pickle.dumps(OutputDiskError("x.png: cannot be written")))
    assert isinstance(again, OutputDiskError) and str(again) == "x.png: cannot be written"
