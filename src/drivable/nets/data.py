"""Training data: RGB, a depth input and labels in the label generator's geometry.

Frames are cropped and resized like the label generator's (crop rows 0..689,
columns 180..1099, then the network's input size), so that network outputs and
self-supervised labels are pixel-aligned.  Labels come from a label-generator
output folder (``self-supervised``: ``LABELS/label/NAME.png``) or from the
dataset's hand labels (``manual``).  Decoded frames are cached in memory at the
input size (5 bytes a pixel), so later epochs do no PNG decoding.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from ..dataset import DatasetError, FrameRef, frame_stem, list_frames, read_frame, read_label, require_depth
from ..geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameGeometry
from ..labels import N_CLASSES
from ..sslg.mounting import turned
from .checkpoint import frame_inputs, input_tensors, normalise_rgb
from .config import DataConfig

__all__ = ["RGBDSegmentationDataset", "class_weights"]


class RGBDSegmentationDataset(Dataset):
    """(rgb, depth, label) tensors of one GMRPD-layout folder.

    ``labels``: ``"manual"`` for ``DATA/label/``, or the path of a label
    generator output folder (holding ``label/``).  ``split`` picks a split list,
    ``names`` (frame names or stems) a subset.
    """

    def __init__(
        self,
        data_dir: str | Path,
        labels: str | Path = "manual",
        split: str | None = None,
        config: DataConfig = DataConfig(),
        geometry: FrameGeometry = GMRPD_GEOMETRY,
        camera: CameraModel = D415,
        seed: int = 0,
        names: list[str] | None = None,
    ) -> None:
        self.refs: list[FrameRef] = list_frames(data_dir, split)
        if names is not None:
            wanted = {frame_stem(n) for n in names}
            self.refs = [r for r in self.refs if r.stem in wanted]
        if labels == "manual":
            self.label_dir = Path(data_dir) / "label"
        else:
            root = Path(labels)
            if not root.is_dir():
                raise DatasetError(f"{root}: labels folder not found (give 'manual' or the --out folder of 'drivable label')")
            self.label_dir = root / "label" if (root / "label").is_dir() else root
        missing = [r.name for r in self.refs if not (self.label_dir / r.name).is_file()]
        if missing:
            raise DatasetError(f"{self.label_dir}: no label for {len(missing)} frames, e.g. {missing[0]}")
        for ref in self.refs:
            require_depth(ref)
        self.config, self.geometry, self.camera, self.seed = config, geometry, camera, seed
        self.epoch = 0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.refs)

    def set_epoch(self, epoch: int) -> None:
        """Augmentations are a function of (seed, epoch, index): runs are repeatable and resumable."""
        self.epoch = epoch

    def _load(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if i not in self._cache:
            ref = self.refs[i]
            g, (h, w) = self.geometry, self.config.size
            colour, raw = read_frame(ref)
            try:
                rgb, depth = frame_inputs(
                    colour, self.camera.depth_to_mm(raw), size=(h, w), depth_input=self.config.depth_input, camera=self.camera, geometry=g
                )
                label = g.nearest_to_proc(read_label(self.label_dir / ref.name))
                if self.camera.mounted_roll:  # (as frame_inputs turns its frame upright)
                    label = turned(label, self.camera.mounted_roll)
            except ValueError as exc:
                raise DatasetError(f"{ref.rgb}: {exc} (the camera of the training data: {self.camera.name})") from None
            label = cv2.resize(label, (w, h), interpolation=cv2.INTER_NEAREST)
            self._cache[i] = (rgb, depth.astype(np.float16), label)
        return self._cache[i]

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        rgb, depth, label = self._load(i)
        depth = depth.astype(np.float32)
        rgb_f = rgb.astype(np.float32) / 255.0
        if self.config.augment:
            rng = np.random.default_rng((self.seed, self.epoch, i))
            rgb_f, depth, label = _augment(rgb_f, depth, label, rng)
        x_rgb, x_depth = input_tensors(normalise_rgb(rgb_f), depth)
        return x_rgb, x_depth, torch.from_numpy(np.ascontiguousarray(label.astype(np.int64)))


def _augment(rgb: np.ndarray, depth: np.ndarray, label: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h, w = label.shape
    if rng.random() < 0.5:
        rgb, depth, label = rgb[:, ::-1], depth[:, ::-1], label[:, ::-1]
    scale = rng.uniform(0.8, 1.0)
    ch, cw = int(h * scale), int(w * scale)
    y0, x0 = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
    sl = (slice(y0, y0 + ch), slice(x0, x0 + cw))
    rgb = cv2.resize(np.ascontiguousarray(rgb[sl]), (w, h), interpolation=cv2.INTER_LINEAR)
    depth = cv2.resize(np.ascontiguousarray(depth[sl]), (w, h), interpolation=cv2.INTER_NEAREST)
    label = cv2.resize(np.ascontiguousarray(label[sl]), (w, h), interpolation=cv2.INTER_NEAREST)
    gain = rng.uniform(0.75, 1.25, 3).astype(np.float32) * np.float32(rng.uniform(0.8, 1.2))
    rgb = np.clip(rgb * gain + np.float32(rng.uniform(-0.05, 0.05)), 0, 1)
    return rgb, depth, label


def class_weights(dataset: RGBDSegmentationDataset, num_classes: int = N_CLASSES) -> torch.Tensor:
    """Median-frequency balancing (Eigen and Fergus): ``median(f) / f_c`` with
    ``f_c`` the share of class c among the pixels of the frames holding it.
    The remedy for road anomalies being about 1 % of the pixels."""
    counts = np.zeros(num_classes)
    present = np.zeros(num_classes)
    for i in range(len(dataset)):
        label = dataset._load(i)[2]
        c = np.bincount(label.ravel(), minlength=num_classes)[:num_classes]
        counts += c
        present += (c > 0) * label.size
    freq = np.where(present > 0, counts / np.maximum(present, 1), 0)
    med = np.median(freq[freq > 0]) if (freq > 0).any() else 1.0
    w = np.where(freq > 0, med / np.maximum(freq, 1e-12), 0.0)
    return torch.tensor(w, dtype=torch.float32)
