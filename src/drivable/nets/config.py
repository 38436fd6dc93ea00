"""Configuration of the networks' data and training: two frozen dataclasses whose
defaults are the paper's settings (Sec. IV-A) and what the CLI offers.

The command line builds its options from these defaults, so a default is
written once, here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

__all__ = ["EXPORT_TOLERANCE", "DepthInput", "LRSchedule", "ClassWeighting", "DataConfig", "TrainConfig", "config_from_dict"]

EXPORT_TOLERANCE = 1e-3
"""``drivable export``: the largest accepted difference between onnxruntime's and
PyTorch's logits, relative to the largest logit (at least 1)."""

DepthInput = Literal["normalised", "metric", "disparity"]
LRSchedule = Literal["constant", "poly"]
ClassWeighting = Literal["median_frequency", "sqrt_median_frequency", "none"]


@dataclass(frozen=True)
class DataConfig:
    size: tuple[int, int] = (240, 320)
    """Network input (height, width)."""
    depth_input: DepthInput = "metric"
    """``metric``: metres / 10, the same for every camera (the default);
    ``disparity``: the label generator's camera-independent disparity
    (:func:`~drivable.geometry.disparity_camera`) / 100; ``normalised``: depth /
    the frame's largest valid depth, as GMRPD's ``depth_u8`` (the paper's input;
    it depends on the camera's range and on each scene).  0 where depth is invalid."""
    augment: bool = True
    """Random horizontal flip, random crop-and-resize (scale 0.8-1) and colour
    jitter, applied alike to image, depth and label."""


@dataclass(frozen=True)
class TrainConfig:
    model: str = "fusenet"
    width: float = 1.0
    """Channel width multiplier (1.0 = the published network)."""
    data: DataConfig = field(default_factory=DataConfig)
    epochs: int = 400
    """The paper trains every network for 400 epochs."""
    batch_size: int = 4
    lr: float = 1e-3
    """The paper's base learning rate (SGD)."""
    momentum: float = 0.9
    weight_decay: float = 5e-4
    lr_schedule: LRSchedule = "constant"
    """The base learning rate throughout, or poly decay
    ``lr * (1 - epoch / epochs) ** 0.9`` per epoch (measured: see README)."""
    class_weighting: ClassWeighting = "sqrt_median_frequency"
    """Class weights of the cross-entropy: the square root of median-frequency
    balancing (measured best: see README, Table I), the full weights, or none."""
    seed: int = 0
    bf16: bool = False
    """bfloat16 autocast (fast on GPUs and on CPUs with AMX-BF16 or AVX512-BF16; emulated, and
    many times slower than fp32, on other CPUs: :func:`~drivable.nets.train.native_bf16`)."""
    channels_last: bool = False
    """Channels-last memory format (faster with ``bf16`` on CPUs)."""
    proxy_epochs: int = 0
    """``mam`` only: epochs of its colourisation pre-training and of its
    mix-and-match tuning, each (0: a quarter of ``epochs`` each)."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.proxy_epochs < 0:
            raise ValueError(f"proxy_epochs must be 0 or more, got {self.proxy_epochs}")
        for name in ("width", "lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if min(self.data.size) < 8:
            raise ValueError(f"the network input size must be at least 8x8, got {self.data.size}")

    def as_dict(self) -> dict:
        return {**asdict(self), "data": asdict(self.data)}


def config_from_dict(d: dict) -> TrainConfig:
    """The inverse of :meth:`TrainConfig.as_dict` (a checkpoint's saved config).

    Examples
    --------
    >>> cfg = TrainConfig(model="fastrgbd", data=DataConfig(size=(64, 96)))
    >>> config_from_dict(cfg.as_dict()) == cfg
    True
    """
    data = d.get("data", {})
    data = DataConfig(**{**data, "size": tuple(data.get("size", DataConfig.size))})
    known = set(TrainConfig.__dataclass_fields__) - {"data"}
    return TrainConfig(**{k: v for k, v in d.items() if k in known}, data=data)
