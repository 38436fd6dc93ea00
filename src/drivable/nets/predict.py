"""Using a trained network: load a checkpoint, label frames in the label
generator's format (so that ``drivable evaluate`` scores both alike), and
export to ONNX."""

from __future__ import annotations

import hashlib
import io
import json
import time
import warnings
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..dataset import DatasetError, frame_stem, list_frames, read_frame, write_json, write_png
from ..outputs import open_output_dir
from ..parallel import RESUME_HINT, stopped_as
from ..geometry import CameraModel, FrameError, FrameGeometry, check_rgbd
from .config import EXPORT_TOLERANCE
from ..sslg.mounting import turned
from .checkpoint import camera_of, frame_inputs, geometry_of, input_tensors, load_checkpoint, meta_camera_record, normalise_rgb

__all__ = ["load_checkpoint", "prepare_inputs", "predict_label", "predict_folder", "predict_stream", "export_onnx"]


def prepare_inputs(
    rgb: np.ndarray, depth_mm: np.ndarray, meta: dict, camera: CameraModel | None = None, geometry: FrameGeometry | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Full-size frame (depth in mm) -> the network's inputs (batch of one), with
    the checkpoint's input size, depth input and normalisation, and its camera
    and geometry unless the frame's own are given."""
    camera = camera or camera_of(meta)
    geometry = geometry or geometry_of(meta)
    try:
        check_rgbd(rgb, depth_mm, geometry)
    except FrameError as exc:
        raise DatasetError(f"frame does not fit the camera ({camera.name}): {exc}") from None
    rgb_s, depth = frame_inputs(
        rgb, depth_mm, size=tuple(meta["input_size"]), depth_input=meta["depth_input"], camera=camera, geometry=geometry
    )
    x_rgb, x_depth = input_tensors(normalise_rgb(rgb_s.astype(np.float32) / 255.0, meta["rgb_mean"], meta["rgb_std"]), depth)
    return x_rgb[None], x_depth[None]


@torch.inference_mode()
def predict_label(
    model: torch.nn.Module, meta: dict, rgb: np.ndarray, depth_mm: np.ndarray,
    camera: CameraModel | None = None, geometry: FrameGeometry | None = None,
) -> np.ndarray:
    """uint8 label (0/1/2) of a full-size frame at the processing size of
    ``geometry`` (default: the checkpoint's), on the frame as recorded (a camera
    mounted rolled, upside down or on its side, is seen upright by the network, its label turned back)."""
    x_rgb, x_d = prepare_inputs(rgb, depth_mm, meta, camera, geometry)
    dev = next(model.parameters()).device
    logits = model(x_rgb.to(dev), x_d.to(dev))
    roll = (camera or camera_of(meta)).mounted_roll
    upright = (geometry or geometry_of(meta)).turned(roll)  # (the network sees the frame turned upright: its processing shape)
    logits = F.interpolate(logits, size=upright.proc_shape, mode="bilinear", align_corners=False)
    label = logits.argmax(1)[0].to(torch.uint8).cpu().numpy()
    return turned(label, -roll) if roll else label


def predict_folder(
    checkpoint: str | Path,
    data_dir: str | Path,
    out_dir: str | Path,
    vis: bool = False,
    progress: bool = True,
    camera: CameraModel | None = None,
    geometry: FrameGeometry | None = None,
    split: str | None = None,
    overwrite: bool = False,
) -> list[tuple[str, str]]:
    """Label every frame of a folder (with ``camera`` and ``geometry``, default the
    checkpoint's); writes ``label/`` (a PNG and, last, a JSON record per frame),
    ``camera.json`` (and ``vis/``); returns ``(name, problem)`` for the frames
    that failed.  The output folder is opened with
    :func:`~drivable.outputs.open_output_dir`: a re-run with the same settings
    (checkpoint contents included) skips finished frames, ``overwrite`` redoes them."""
    from ..cameras import write_camera_json

    model, meta = load_checkpoint(checkpoint)
    camera, geometry = camera or camera_of(meta), geometry or geometry_of(meta)
    refs = list_frames(data_dir, split)
    settings = {"data": str(Path(data_dir).resolve()), "checkpoint": str(Path(checkpoint).resolve()),
                "checkpoint_sha256": _sha256(checkpoint), "camera": camera.as_dict(), "geometry": asdict(geometry), "vis": vis}
    opened = open_output_dir(out_dir, "predict", settings, inputs=[data_dir, checkpoint], overwrite=overwrite)
    out = opened.path
    write_camera_json(out, camera, geometry)
    todo = [r for r in refs if not (opened.resumed and (out / "label" / f"{r.stem}.json").is_file())]
    failed: list[tuple[str, str]] = []
    finished: list[str] = []
    with stopped_as(lambda: f"predicting: stopped after {len(finished)} of {len(todo)} frames; {RESUME_HINT}"):
        _predict_frames(todo, model, meta, camera, geometry, out, vis, progress, finished, failed)
    return failed


def _predict_frames(todo, model, meta, camera, geometry, out: Path, vis: bool, progress: bool, finished: list, failed: list) -> None:
    """Predict and write each frame; appends to ``finished`` and ``failed`` as it goes."""
    for ref in tqdm(todo, desc=f"predicting ({meta['model']})", unit="frame", disable=not progress):
        try:
            rgb, depth = read_frame(ref)
            _predict_one(ref.name, rgb, depth, model, meta, camera, geometry, out, vis, {"rgb": str(ref.rgb), "depth": str(ref.depth)})
        except DatasetError as exc:
            failed.append((ref.name, f"{ref.rgb}: {exc}" if str(ref.rgb) not in str(exc) else str(exc)))
        except OSError as exc:
            failed.append((ref.name, str(exc)))
        finished.append(ref.name)


def _predict_one(name: str, rgb, depth, model, meta, camera, geometry, out: Path, vis: bool, source: dict) -> None:
    """One frame's label (and overlay), then its record, written last."""
    from ..visualize import overlay

    label = predict_label(model, meta, rgb, camera.depth_to_mm(depth), camera, geometry)
    write_png(out / "label" / name, label)
    if vis:
        write_png(out / "vis" / name, overlay(geometry.area_to_proc(rgb), label), rgb=True)
    record = {"name": name, "model": f"{meta['model']}:{meta['width']}", **source}
    write_json(out / "label" / f"{frame_stem(name)}.json", record)  # last: it marks the frame as finished


def predict_stream(
    checkpoint: str | Path, stream, out_dir: str | Path, *, vis: bool = False, progress: bool = True,
    camera: CameraModel | None = None, geometry: FrameGeometry | None = None, every: int = 1,
    start_s: float | None = None, end_s: float | None = None, max_frames: int | None = None, overwrite: bool = False,
) -> list[tuple[str, str]]:
    """:func:`predict_folder` for a recorded stream (a :class:`~drivable.streams.BagStream`),
    frame by frame: the labels of extracting first; records name the bag and stamps."""
    from ..cameras import write_camera_json

    model, meta = load_checkpoint(checkpoint)
    camera, geometry = camera or camera_of(meta), geometry or geometry_of(meta)
    settings = {"source": str(Path(stream.path).resolve()), "rgb_topic": stream.rgb_topic, "depth_topic": stream.depth_topic,
                "checkpoint": str(Path(checkpoint).resolve()), "checkpoint_sha256": _sha256(checkpoint), "camera": camera.as_dict(),
                "geometry": asdict(geometry), "vis": vis, "every": every, "start_s": start_s, "end_s": end_s, "max_frames": max_frames}
    opened = open_output_dir(out_dir, "predict", settings, inputs=[stream.path, checkpoint], overwrite=overwrite)
    write_camera_json(opened.path, camera, geometry)
    failed: list[tuple[str, str]] = []
    count = 0
    frames = stream.selected(every, start_s, end_s, max_frames)
    with stopped_as(lambda: f"predicting {stream.path}: stopped after {count} frames; {RESUME_HINT}"):
        for f in tqdm(frames, desc=f"predicting ({meta['model']})", unit="frame", disable=not progress, total=max_frames):
            if not (opened.resumed and (opened.path / "label" / f"{frame_stem(f.name)}.json").is_file()):
                try:
                    _predict_one(f.name, f.rgb, f.depth_mm, model, meta, camera, geometry, opened.path, vis,
                                 {"source": str(stream.path), "stamp_ns": f.stamp_ns, "depth_stamp_ns": f.depth_stamp_ns})
                except (DatasetError, OSError) as exc:
                    failed.append((f.name, str(exc)))
            count += 1
    return failed + [(p, p) for p in stream.stats.undecodable]


def _sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_onnx_target(onnx_path: Path, checkpoint: Path, overwrite: bool) -> None:
    """Refuse to write over the checkpoint, a folder, or a file that is not our own export."""
    import onnx

    from ..outputs import refuse_inputs

    refuse_inputs(onnx_path, [checkpoint])
    if onnx_path.is_dir():
        raise DatasetError(f"{onnx_path}: is a folder; give the ONNX file's name")
    if not onnx_path.exists():
        return
    if not overwrite:
        raise DatasetError(f"{onnx_path}: exists; --overwrite replaces it (only a model drivable exported)")
    try:
        props = {p.key for p in onnx.load(str(onnx_path), load_external_data=False).metadata_props}
    except Exception:
        props = set()
    if "drivable.model" not in props:
        raise DatasetError(f"{onnx_path}: exists and is not a model drivable exported; it is left as it is, choose another name")


def export_onnx(
    checkpoint: str | Path, onnx_path: str | Path, opset: int = 17, overwrite: bool = False, tolerance: float = EXPORT_TOLERANCE
) -> dict:
    """Export to ONNX (inputs ``rgb`` and ``depth``, output ``logits``, at the
    checkpoint's input size) and check onnxruntime's output against PyTorch's
    on a fixed random frame: above ``tolerance`` (relative to the largest
    logit) nothing is written and :class:`~drivable.dataset.DatasetError` says
    by how much they differ.

    The model's metadata (``drivable.*`` properties) carries what a runtime needs
    to prepare its inputs: the camera and frame geometry, input size, depth input,
    RGB normalisation and class names.  The file is written atomically, never
    over the checkpoint or a file that drivable did not export (``overwrite``
    replaces an earlier export).

    Returns ``{"max_abs_diff", "relative_diff", "label_agreement", "seconds"}``.
    PyTorch cannot export ``max_unpool2d``; SegNet and FuseNet therefore unpool
    with an equivalent scatter, which exports as ONNX ``ScatterElements``.
    SegNet's graph has no ``depth`` input (it does not use it).
    """
    import onnx
    import onnxruntime as ort

    from ..dataset import write_bytes

    onnx_path, checkpoint = Path(onnx_path), Path(checkpoint)
    _check_onnx_target(onnx_path, checkpoint, overwrite)
    model, meta = load_checkpoint(checkpoint)
    h, w = meta["input_size"]
    g = torch.Generator().manual_seed(0)
    rgb = torch.randn(1, 3, h, w, generator=g)
    depth = torch.rand(1, 1, h, w, generator=g)
    t0 = time.perf_counter()
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on constant shapes: the parity check below is what counts
        torch.onnx.export(model, (rgb, depth), buf, input_names=["rgb", "depth"], output_names=["logits"], opset_version=opset, dynamo=False)
    proto = onnx.load_from_string(buf.getvalue())
    for key, value in _onnx_metadata(meta).items():
        proto.metadata_props.add(key=key, value=value)
    data = proto.SerializeToString()
    sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    feeds = {"rgb": rgb.numpy(), "depth": depth.numpy()}
    got = sess.run(None, {i.name: feeds[i.name] for i in sess.get_inputs()})[0]
    with torch.no_grad():
        want = model(rgb, depth).numpy()
    diff = float(np.abs(got - want).max())
    relative = diff / max(1.0, float(np.abs(want).max()))
    if not relative <= tolerance:
        raise DatasetError(
            f"{checkpoint}: onnxruntime's logits differ from PyTorch's by {diff:.3g} ({relative:.3g} of the largest, "
            f"tolerance {tolerance:g}); {onnx_path} was not written"
        )
    write_bytes(onnx_path, data)
    return {
        "max_abs_diff": diff,
        "relative_diff": relative,
        "label_agreement": float((got.argmax(1) == want.argmax(1)).mean()),
        "seconds": time.perf_counter() - t0,
    }


DEPTH_CHANNELS = {
    "metric": "depth_mm * drivable.depth_gain where drivable.depth_valid_mm[0] <= depth_mm <= [1] and depth_mm > 0, else 0",
    "disparity": "the label generator's virtual disparity (drivable.geometry.disparity_camera) * drivable.depth_gain, 0 where invalid",
    "normalised": "depth_mm / the frame's largest valid depth, 0 where invalid (GMRPD's depth_u8 / 255)",
}
"""What the ``depth`` input holds, per depth input (``drivable.depth_channel`` of an exported model)."""


def _onnx_metadata(meta: dict) -> dict[str, str]:
    """The ``drivable.*`` properties of an exported model: all a runtime needs to
    prepare a frame (crop, size, normalisation, depth channel) and read the output."""
    from .checkpoint import DISPARITY_SCALE_PX, METRIC_SCALE_MM

    record = meta_camera_record(meta)
    camera = camera_of(meta)
    h, w = meta["input_size"]
    inputs = [{"name": "rgb", "shape": [1, 3, h, w], "dtype": "float32"}]
    if meta["model"] != "segnet":
        inputs.append({"name": "depth", "shape": [1, 1, h, w], "dtype": "float32"})
    gain = {"metric": 1.0 / METRIC_SCALE_MM, "disparity": 1.0 / DISPARITY_SCALE_PX}.get(meta["depth_input"], 1.0)
    return {
        "drivable.camera": json.dumps(record["camera"]),
        "drivable.geometry": json.dumps(record["geometry"]),
        "drivable.inputs": json.dumps(inputs),
        "drivable.output": json.dumps({"name": "logits", "shape": [1, len(meta["class_names"]), h, w], "classes": "argmax over axis 1"}),
        "drivable.input_size": json.dumps(meta["input_size"]),
        "drivable.depth_input": meta["depth_input"],
        "drivable.depth_channel": DEPTH_CHANNELS[meta["depth_input"]],
        "drivable.depth_gain": repr(gain),
        "drivable.depth_valid_mm": json.dumps([camera.min_depth_mm, camera.max_depth_mm]),
        "drivable.depth_units_mm": repr(camera.depth_scale_mm),
        "drivable.rgb_mean": json.dumps(meta["rgb_mean"]),
        "drivable.rgb_std": json.dumps(meta["rgb_std"]),
        "drivable.rgb": "RGB order, the crop resized with area averaging, / 255, minus rgb_mean, over rgb_std; depth resized nearest",
        "drivable.class_names": json.dumps(meta["class_names"]),
        "drivable.model": f"{meta['model']}:{meta['width']}",
    }
