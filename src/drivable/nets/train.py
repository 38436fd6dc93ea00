"""Training as in the paper (SGD, learning rate 0.001, momentum 0.9, weight decay
5e-4, the best epoch chosen on the validation split), with a progress bar, a CSV
log (and TensorBoard when installed), seeds, checkpoints that carry everything
needed to use them, exact resumption, and distributed data parallelism under
``torchrun`` (gloo on CPU, NCCL on GPUs).

Repeatability: the order of the frames and their augmentation are functions of
(seed, epoch) only, and each epoch's checkpoint holds the weights, the
optimiser's momentum and the random state of dropout, so a run resumed from
epoch k ends with the same weights as one that was never interrupted.
"""

from __future__ import annotations

import csv
import io
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from tqdm import tqdm

from ..dataset import DatasetError, _atomic_write, read_split
from ..fusion import CLASS_NAMES
from ..geometry import D415, GMRPD_GEOMETRY
from ..metrics import confusion_matrix, scores_from_confusion
from .data import RGB_MEAN, RGB_STD, DataConfig, RGBDSegmentationDataset, class_weights
from .models import build_model

__all__ = ["TrainConfig", "TrainResult", "train", "CHECKPOINT_FORMAT"]

CHECKPOINT_FORMAT = "drivable-checkpoint-1"


@dataclass(frozen=True)
class TrainConfig:
    model: str = "fusenet"
    width: float = 1.0
    num_classes: int = 3
    data: DataConfig = field(default_factory=DataConfig)
    epochs: int = 400
    batch_size: int = 4
    lr: float = 1e-3
    momentum: float = 0.9
    weight_decay: float = 5e-4
    lr_schedule: Literal["constant", "poly"] = "constant"
    """The paper's base learning rate throughout, or poly decay
    ``lr * (1 - epoch / epochs) ** 0.9`` per epoch (measured: see README)."""
    class_weighting: Literal["median_frequency", "sqrt_median_frequency", "none"] = "sqrt_median_frequency"
    """Class weights of the cross-entropy: the square root of median-frequency
    balancing (measured best: see README, Table I), the full weights, or none."""
    seed: int = 0
    bf16: bool = False
    """bfloat16 autocast (fast on CPUs with AMX and on GPUs)."""
    channels_last: bool = False


@dataclass
class TrainResult:
    best_miou: float
    best_epoch: int
    last_checkpoint: Path
    best_checkpoint: Path
    history: list[dict]


def learning_rate(config: TrainConfig, epoch: int) -> float:
    """The learning rate of an epoch (0-based): constant, or poly decay."""
    if config.lr_schedule == "poly":
        return config.lr * (1.0 - epoch / config.epochs) ** 0.9
    return config.lr


def _distributed() -> tuple[int, int]:
    """(rank, world size); initialises the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    if world > 1:
        return dist.get_rank(), world
    return 0, 1


def _device() -> torch.device:
    if torch.cuda.is_available():
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
    return torch.device("cpu")


def _epoch_order(n: int, seed: int, epoch: int, rank: int, world: int) -> list[int]:
    g = torch.Generator().manual_seed(seed * 100_003 + epoch)
    order = torch.randperm(n, generator=g).tolist()
    per = -(-n // world)
    order = (order + order[: per * world - n])[: per * world]  # pad so that every rank has as many
    return order[rank::world]


def _batches(order: list[int], batch_size: int, training: bool = False) -> list[list[int]]:
    """Consecutive batches; in training a last batch of one frame is dropped
    (batch norm cannot normalise a single 1x1 feature map)."""
    batches = [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
    if training and len(batches) > 1 and len(batches[-1]) == 1:
        batches.pop()
    return batches


def _collate(ds: RGBDSegmentationDataset, idx: list[int], device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    items = [ds[i] for i in idx]
    return tuple(torch.stack([it[k] for it in items]).to(device) for k in range(3))  # type: ignore[return-value]


def evaluate_model(model: torch.nn.Module, ds: RGBDSegmentationDataset, device: torch.device, batch_size: int = 4, bf16: bool = False) -> np.ndarray:
    """Pooled confusion matrix of the model on a dataset."""
    model.eval()
    conf = np.zeros((3, 3), np.int64)
    with torch.no_grad():
        for idx in _batches(list(range(len(ds))), batch_size):
            rgb, depth, label = _collate(ds, idx, device)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                pred = model(rgb, depth).argmax(1)
            conf += confusion_matrix(pred.cpu().numpy(), label.cpu().numpy())
    return conf


def checkpoint_meta(config: TrainConfig) -> dict:
    """Everything needed to use the weights, besides the weights."""
    return {
        "format": CHECKPOINT_FORMAT,
        "model": config.model,
        "width": config.width,
        "num_classes": config.num_classes,
        "class_names": list(CLASS_NAMES),
        "input_size": list(config.data.size),
        "depth_input": config.data.depth_input,
        "rgb_mean": list(RGB_MEAN),
        "rgb_std": list(RGB_STD),
        "geometry": asdict(GMRPD_GEOMETRY),
        "camera": asdict(D415),
        "config": {**asdict(config), "data": asdict(config.data)},
    }


def _save(path: Path, payload: dict) -> None:
    buf = io.BytesIO()
    torch.save(payload, buf)
    _atomic_write(path, buf.getvalue())


def train(
    data_dir: str | Path,
    labels: str | Path,
    out_dir: str | Path,
    config: TrainConfig = TrainConfig(),
    val_labels: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
    stop_after_epoch: int | None = None,
    train_names: list[str] | None = None,
    val_names: list[str] | None = None,
    time_budget_s: float | None = None,
) -> TrainResult:
    """Train ``config.model`` on ``data_dir`` with ``labels`` (``"manual"`` or a
    label-generator output folder); validate with ``val_labels`` (default: the
    same source).  The splits are ``train.txt`` and ``val.txt`` of the data
    folder (or ``train_names`` / ``val_names``; without any, every frame serves
    both).  Writes ``out_dir/last.pt``, ``best.pt``, ``log.csv``.
    ``stop_after_epoch`` ends the run early (as an interruption would);
    ``time_budget_s`` ends it after the first epoch that exceeds the budget."""
    t_start = time.perf_counter()
    rank, world = _distributed()
    device = _device()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed % 2**32)

    has_splits = (Path(data_dir) / "train.txt").is_file() and (Path(data_dir) / "val.txt").is_file()
    train_split, val_split = ("train", "val") if has_splits and train_names is None else (None, None)
    if train_split and not read_split(Path(data_dir), "val"):
        train_split, val_split = "train", "train"
    train_ds = RGBDSegmentationDataset(data_dir, labels, train_split, config.data, seed=config.seed, names=train_names)
    val_ds = RGBDSegmentationDataset(
        data_dir, val_labels or labels, val_split, replace(config.data, augment=False), seed=config.seed, names=val_names or train_names
    )
    if len(train_ds) == 0:
        raise DatasetError(f"{data_dir}: no training frames")

    model = build_model(config.model, config.num_classes, config.width).to(device)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    opt = torch.optim.SGD(model.parameters(), lr=config.lr, momentum=config.momentum, weight_decay=config.weight_decay)
    weights = None
    if config.class_weighting != "none":
        weights = class_weights(train_ds, config.num_classes).to(device)
        if config.class_weighting == "sqrt_median_frequency":
            weights = weights.sqrt()

    start, best, best_epoch, history = 0, -1.0, -1, []
    last_path, best_path = out / "last.pt", out / "best.pt"
    if resume and last_path.is_file():
        ck = torch.load(last_path, map_location=device, weights_only=False)
        model.load_state_dict(ck["state_dict"])
        opt.load_state_dict(ck["optimizer"])
        start, best, best_epoch, history = ck["epoch"] + 1, ck["best_miou"], ck["best_epoch"], ck["history"]
        torch.set_rng_state(ck["torch_rng"])

    tb = None
    if rank == 0:
        try:
            from torch.utils.tensorboard import SummaryWriter

            tb = SummaryWriter(str(out / "tensorboard"))
        except Exception:  # TensorBoard is optional
            tb = None

    for epoch in range(start, config.epochs):
        t0 = time.perf_counter()
        for group in opt.param_groups:
            group["lr"] = learning_rate(config, epoch)
        train_ds.set_epoch(epoch)
        net.train()
        order = _epoch_order(len(train_ds), config.seed, epoch, rank, world)
        total, steps = 0.0, 0
        bar = tqdm(_batches(order, config.batch_size, training=True), desc=f"epoch {epoch + 1}/{config.epochs}", unit="batch", disable=not progress or rank != 0, leave=False)
        for idx in bar:
            rgb, depth, label = _collate(train_ds, idx, device)
            if config.channels_last:
                rgb, depth = rgb.contiguous(memory_format=torch.channels_last), depth.contiguous(memory_format=torch.channels_last)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.bf16):
                logits = net(rgb, depth)
            loss = F.cross_entropy(logits.float(), label, weight=weights)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach())
            steps += 1
            bar.set_postfix(loss=f"{total / steps:.4f}")
        bar.close()
        scores = scores_from_confusion(evaluate_model(model, val_ds, device, config.batch_size, config.bf16))
        row = {
            "epoch": epoch + 1,
            "loss": total / max(steps, 1),
            "val_miou": scores.miou,
            **{f"val_iou_{k}": v.iou for k, v in scores.classes.items()},
            "lr": opt.param_groups[0]["lr"],
            "seconds": time.perf_counter() - t0,
        }
        history.append(row)
        if scores.miou > best:
            best, best_epoch = scores.miou, epoch + 1
        if rank == 0:
            payload = {
                **checkpoint_meta(config),
                "state_dict": model.state_dict(),
                "optimizer": opt.state_dict(),
                "epoch": epoch,
                "best_miou": best,
                "best_epoch": best_epoch,
                "history": history,
                "torch_rng": torch.get_rng_state(),
            }
            _save(last_path, payload)
            if best_epoch == epoch + 1:
                _save(best_path, payload)
            with (out / "log.csv").open("w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(row))
                writer.writeheader()
                writer.writerows(history)
            if tb is not None:
                for k, v in row.items():
                    if k != "epoch":
                        tb.add_scalar(k, v, epoch + 1)
        if stop_after_epoch is not None and epoch + 1 >= stop_after_epoch:
            break
        if time_budget_s is not None and time.perf_counter() - t_start > time_budget_s:
            break
    if tb is not None:
        tb.close()
    if world > 1:
        dist.barrier()
    return TrainResult(best, best_epoch, last_path, best_path, history)
