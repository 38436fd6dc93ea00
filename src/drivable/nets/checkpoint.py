"""Checkpoints and the one preprocessing of the networks' inputs.

A checkpoint holds the weights and everything needed to use them: the model's
name and width (what rebuilds it), the input size, the depth input, the RGB
normalisation, the class names, the camera and the frame geometry.  It is read
with ``torch.load(weights_only=True)``: tensors and plain containers only,
nothing that could run code.

The same :func:`frame_inputs` serves training data and prediction, so a
network sees at run time exactly what it learnt from.  A camera mounted rolled
(upside down, on its side) has its frames turned upright first (:mod:`~drivable.sslg.mounting`): every
network sees the ground at the bottom, whatever camera trained it.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import torch

from ..dataset import DatasetError, write_bytes
from ..geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameGeometry, disparity_camera, normalised_depth
from ..labels import CLASS_NAMES, N_CLASSES
from ..sslg.mounting import upright_frame
from .config import DepthInput, TrainConfig, config_from_dict
from .models import build_model

__all__ = [
    "CHECKPOINT_FORMAT",
    "RGB_MEAN",
    "RGB_STD",
    "checkpoint_meta",
    "save_checkpoint",
    "read_checkpoint",
    "load_checkpoint",
    "load_pretrained",
    "camera_of",
    "geometry_of",
    "meta_camera_record",
    "depth_channel",
    "frame_inputs",
    "normalise_rgb",
    "input_tensors",
]

CHECKPOINT_FORMAT = "drivable-checkpoint-1"
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)
"""ImageNet statistics, the usual input normalisation of these architectures."""
METRIC_SCALE_MM = 10000.0
"""``metric`` depth input: millimetres / this (the D415's 10 m range maps to 1)."""
DISPARITY_SCALE_PX = 100.0
"""``disparity`` depth input: pixels / this."""


# --------------------------------------------------------------------------- preprocessing
def depth_channel(
    depth_mm: np.ndarray, kind: DepthInput, camera: CameraModel = D415, geometry: FrameGeometry = GMRPD_GEOMETRY
) -> np.ndarray:
    """The network's depth input, float32, 0 where depth is invalid (``disparity``
    in the label generator's camera-independent unit for ``geometry``).

    Examples
    --------
    >>> depth_channel(np.array([[0, 2000, 4000]], np.uint16), "metric").tolist()
    [[0.0, 0.20000000298023224, 0.4000000059604645]]
    """
    if kind == "normalised":
        return normalised_depth(depth_mm, camera)
    if kind == "metric":
        valid = camera.valid_depth(depth_mm)
        return np.where(valid, np.asarray(depth_mm, np.float32) / METRIC_SCALE_MM, 0).astype(np.float32)
    if kind == "disparity":
        return disparity_camera(camera, geometry).disparity_from_depth(depth_mm) / np.float32(DISPARITY_SCALE_PX)
    raise ValueError(f"unknown depth input {kind!r}")


def frame_inputs(
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    *,
    size: tuple[int, int],
    depth_input: DepthInput,
    camera: CameraModel = D415,
    geometry: FrameGeometry = GMRPD_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """A full-size frame in the label generator's crop, resized to the network's
    ``size`` (height, width): uint8 RGB (area average) and the float32 depth
    channel (nearest neighbour, no mixing across depth edges); a camera mounted
    rolled (``mounted_roll``: upside down, on its side) has its frame turned upright first."""
    h, w = size
    if camera.mounted_roll:
        rgb, depth_mm, camera, geometry = upright_frame(rgb, depth_mm, camera, geometry)
    rgb_s = cv2.resize(geometry.crop(rgb), (w, h), interpolation=cv2.INTER_AREA)
    depth = depth_channel(geometry.crop(depth_mm), depth_input, camera, geometry)
    return rgb_s, cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)


def normalise_rgb(rgb01: np.ndarray, mean: tuple[float, ...] = RGB_MEAN, std: tuple[float, ...] = RGB_STD) -> np.ndarray:
    """RGB in [0, 1] (H x W x 3) -> the normalised network input (float32)."""
    return (rgb01 - np.asarray(mean, np.float32)) / np.asarray(std, np.float32)


def input_tensors(rgb_norm: np.ndarray, depth: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """``(3, H, W)`` and ``(1, H, W)`` tensors of a normalised RGB image and a depth channel."""
    return (
        torch.from_numpy(np.ascontiguousarray(rgb_norm.transpose(2, 0, 1), np.float32)),
        torch.from_numpy(np.ascontiguousarray(depth[None], np.float32)),
    )


# --------------------------------------------------------------------------- checkpoints
def checkpoint_meta(config: TrainConfig, camera: CameraModel = D415, geometry: FrameGeometry = GMRPD_GEOMETRY) -> dict:
    """Everything needed to use the weights, besides the weights."""
    return {
        "format": CHECKPOINT_FORMAT,
        "model": config.model,
        "width": config.width,
        "num_classes": N_CLASSES,
        "class_names": list(CLASS_NAMES),
        "input_size": list(config.data.size),
        "depth_input": config.data.depth_input,
        "rgb_mean": list(RGB_MEAN),
        "rgb_std": list(RGB_STD),
        "geometry": asdict(geometry),
        "camera": asdict(camera),
        "config": config.as_dict(),
    }


def camera_of(meta: dict) -> CameraModel:
    """The camera a checkpoint's network was trained with."""
    return CameraModel.from_dict(meta["camera"])


def geometry_of(meta: dict) -> FrameGeometry:
    """The frame geometry a checkpoint's network was trained with."""
    return FrameGeometry(**meta["geometry"])


def meta_camera_record(meta: dict) -> dict:
    """The camera and geometry of a checkpoint as ``camera.json`` holds them."""
    return {"camera": camera_of(meta).as_dict(), "geometry": asdict(geometry_of(meta))}


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """Write a checkpoint atomically."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    write_bytes(path, buf.getvalue())


def _unreadable(path: Path, exc: Exception) -> DatasetError:
    """Why ``torch.load(weights_only=True)`` refused a file, in words."""
    text = str(exc)
    if "GLOBAL" in text:
        why = "it holds Python objects, not only tensors and plain values; refused unread, as loading them could run code"
    elif exc.__class__.__name__ == "UnpicklingError":
        why = "not a file torch.save wrote (a raw pickle, or damaged); refused unread"
    elif isinstance(exc, EOFError) or "zip" in text.lower() or "PytorchStreamReader" in text:
        why = "truncated or damaged, or not a PyTorch file"
    else:
        why = f"not a PyTorch checkpoint ({exc.__class__.__name__}: {text.splitlines()[0][:120] if text else ''})"
    return DatasetError(f"{path}: {why}")


def read_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> dict:
    """A checkpoint's contents, read safely (``weights_only``: tensors and plain
    containers, nothing that could run code); a clear
    :class:`~drivable.dataset.DatasetError` naming the file for anything that
    is not a drivable checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: checkpoint not found")
    if path.stat().st_size == 0:
        raise DatasetError(f"{path}: empty file, not a checkpoint")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch's notes on pickle protocols: the message below says it
            ck = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # truncated, foreign, or holding objects that could run code
        raise _unreadable(path, exc) from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise DatasetError(f"{path}: a PyTorch file but not a checkpoint of 'drivable train' (no format {CHECKPOINT_FORMAT!r})")
    missing = [k for k in ("model", "width", "class_names", "state_dict", "input_size", "depth_input") if k not in ck]
    if missing:
        raise DatasetError(f"{path}: an incomplete drivable checkpoint (no {', '.join(missing)})")
    return ck


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> tuple[torch.nn.Module, dict]:
    """The model (rebuilt from the checkpoint's own config, in eval mode) and its metadata."""
    ck = read_checkpoint(path, device)
    try:
        model = build_model(ck["model"], len(ck["class_names"]), ck["width"])
        model.load_state_dict(ck["state_dict"])
    except (KeyError, ValueError, RuntimeError, TypeError, AttributeError) as exc:
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else exc.__class__.__name__
        raise DatasetError(f"{path}: its weights do not fit its model {ck.get('model')!r} (width {ck.get('width')!r}): {first}") from None
    model.eval().to(device)
    meta = {k: v for k, v in ck.items() if k not in ("state_dict", "optimizer", "torch_rng")}
    meta["train_config"] = config_from_dict(ck.get("config", {}))
    return model, meta


def load_pretrained(model: torch.nn.Module, path: str | Path) -> tuple[int, int]:
    """Copy into ``model`` every tensor of a local weights file whose name and
    shape match (a drivable checkpoint or a plain state dict, e.g. a backbone
    converted to this project's layer names).  Nothing is downloaded.

    Returns ``(tensors copied, tensors of the model left as initialised)``.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: weights file not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise _unreadable(path, exc) from None
    if not isinstance(state, dict):
        raise DatasetError(f"{path}: not a weights file (a state dict or a drivable checkpoint)")
    if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
        state = state["state_dict"]
    own = model.state_dict()
    matched = {k: v for k, v in state.items() if k in own and getattr(v, "shape", None) == own[k].shape}
    if not matched:
        raise DatasetError(f"{path}: no tensor matches the model's layers by name and shape")
    model.load_state_dict({**own, **matched})
    return len(matched), len(own) - len(matched)
