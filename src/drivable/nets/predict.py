"""Using a trained network: load a checkpoint, label frames in the label
generator's format (so that ``drivable evaluate`` scores both alike), and
export to ONNX."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..dataset import DatasetError, list_frames, read_depth, read_rgb, write_png
from ..geometry import GMRPD_GEOMETRY, FrameGeometry
from .data import depth_channel
from .models import build_model
from .train import CHECKPOINT_FORMAT

__all__ = ["load_checkpoint", "prepare_inputs", "predict_label", "predict_folder", "export_onnx"]


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> tuple[torch.nn.Module, dict]:
    """The model (in eval mode) and the checkpoint's metadata."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: checkpoint not found")
    try:
        ck = torch.load(path, map_location=device, weights_only=False)
    except Exception as exc:  # a truncated or foreign file
        raise DatasetError(f"{path}: not a readable checkpoint ({exc.__class__.__name__})") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise DatasetError(f"{path}: not a drivable checkpoint")
    model = build_model(ck["model"], ck["num_classes"], ck["width"])
    model.load_state_dict(ck["state_dict"])
    model.eval().to(device)
    return model, {k: v for k, v in ck.items() if k not in ("state_dict", "optimizer", "torch_rng")}


def prepare_inputs(rgb: np.ndarray, depth_mm: np.ndarray, meta: dict, geometry: FrameGeometry = GMRPD_GEOMETRY) -> tuple[torch.Tensor, torch.Tensor]:
    """Full-size frame -> normalised network inputs (batch of one)."""
    h, w = meta["input_size"]
    rgb_s = cv2.resize(geometry.crop(rgb), (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    rgb_s = (rgb_s - np.asarray(meta["rgb_mean"], np.float32)) / np.asarray(meta["rgb_std"], np.float32)
    d = cv2.resize(depth_channel(geometry.crop(depth_mm), meta["depth_input"]), (w, h), interpolation=cv2.INTER_NEAREST)
    return torch.from_numpy(rgb_s.transpose(2, 0, 1).copy())[None], torch.from_numpy(d[None, None].copy())


@torch.no_grad()
def predict_label(model: torch.nn.Module, meta: dict, rgb: np.ndarray, depth_mm: np.ndarray, geometry: FrameGeometry = GMRPD_GEOMETRY) -> np.ndarray:
    """uint8 label (0/1/2) at the processing size (640x480)."""
    x_rgb, x_d = prepare_inputs(rgb, depth_mm, meta, geometry)
    dev = next(model.parameters()).device
    logits = model(x_rgb.to(dev), x_d.to(dev))
    logits = F.interpolate(logits, size=geometry.proc_shape, mode="bilinear", align_corners=False)
    return logits.argmax(1)[0].to(torch.uint8).cpu().numpy()


def predict_folder(checkpoint: str | Path, data_dir: str | Path, out_dir: str | Path, vis: bool = False, progress: bool = True) -> list[tuple[str, str]]:
    """Label every frame of a folder; returns ``(name, problem)`` for the frames that failed."""
    from ..visualize import overlay

    model, meta = load_checkpoint(checkpoint)
    out = Path(out_dir)
    failed = []
    for ref in tqdm(list_frames(data_dir), desc=f"predicting ({meta['model']})", unit="frame", disable=not progress):
        try:
            if ref.depth is None:
                raise DatasetError(f"{ref.rgb}: no matching depth image depth_u16/{ref.name}")
            rgb, depth = read_rgb(ref.rgb), read_depth(ref.depth)
            if rgb.shape[:2] != depth.shape or rgb.shape[:2] != GMRPD_GEOMETRY.full_shape:
                raise DatasetError(f"{ref.rgb}: RGB {rgb.shape[1]}x{rgb.shape[0]} and depth {depth.shape[1]}x{depth.shape[0]} must both be 1280x720")
            label = predict_label(model, meta, rgb, depth)
            write_png(out / "label" / ref.name, label)
            if vis:
                write_png(out / "vis" / ref.name, overlay(GMRPD_GEOMETRY.area_to_proc(rgb), label), rgb=True)
        except (DatasetError, OSError) as exc:
            failed.append((ref.name, str(exc)))
    return failed


def export_onnx(checkpoint: str | Path, onnx_path: str | Path, opset: int = 17) -> dict:
    """Export to ONNX (inputs ``rgb`` and ``depth``, output ``logits``, at the
    checkpoint's input size) and check onnxruntime's output against PyTorch's.

    Returns ``{"max_abs_diff", "label_agreement", "seconds"}``.  PyTorch cannot
    export ``max_unpool2d``; SegNet and FuseNet therefore unpool with an
    equivalent scatter, which exports as ONNX ``ScatterElements``.  SegNet's
    graph has no ``depth`` input (it does not use it).
    """
    import onnxruntime as ort

    model, meta = load_checkpoint(checkpoint)
    h, w = meta["input_size"]
    rgb = torch.randn(1, 3, h, w)
    depth = torch.rand(1, 1, h, w)
    t0 = time.perf_counter()
    torch.onnx.export(
        model, (rgb, depth), str(onnx_path), input_names=["rgb", "depth"], output_names=["logits"], opset_version=opset, dynamo=False
    )
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    feeds = {"rgb": rgb.numpy(), "depth": depth.numpy()}
    got = sess.run(None, {i.name: feeds[i.name] for i in sess.get_inputs()})[0]
    with torch.no_grad():
        want = model(rgb, depth).numpy()
    return {
        "max_abs_diff": float(np.abs(got - want).max()),
        "label_agreement": float((got.argmax(1) == want.argmax(1)).mean()),
        "seconds": time.perf_counter() - t0,
    }
