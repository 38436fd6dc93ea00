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
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from tqdm import tqdm

from ..cameras import labels_camera
from ..dataset import DatasetError, read_split, write_bytes
from ..outputs import open_output_dir, read_manifest, settings_differences
from ..parallel import stopped_as
from ..geometry import CameraModel, FrameGeometry
from ..metrics import ConfusionAccumulator
from .checkpoint import checkpoint_meta, load_pretrained, read_checkpoint, save_checkpoint
from .config import TrainConfig, config_from_dict
from .data import RGBDSegmentationDataset, class_weights
from .models import build_model

__all__ = ["TrainResult", "train", "learning_rate", "evaluate_model"]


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


def native_bf16(cpuinfo: str | Path = "/proc/cpuinfo") -> bool | None:
    """Whether this CPU computes bfloat16 natively (its flags name AMX-BF16 or
    AVX512-BF16); None where the flags cannot be read (not Linux).  Elsewhere
    PyTorch emulates bf16 autocast, several times slower than fp32."""
    try:
        text = Path(cpuinfo).read_text(errors="replace")
    except OSError:
        return None
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), None)
    return None if flags is None else bool({"amx_bf16", "avx512_bf16"} & set(flags))


_NOTED: set[str] = set()


def _note_once(note: str | None) -> None:
    """Print ``note`` on stderr once a process (an experiment trains many networks)."""
    if note and note not in _NOTED:
        _NOTED.add(note)
        print(note, file=sys.stderr)


def bf16_note(config: TrainConfig, device: torch.device) -> str | None:
    """A note for ``--bf16`` on a CPU that emulates bfloat16."""
    if not config.bf16 or device.type != "cpu" or native_bf16() is not False:
        return None
    return ("note: --bf16 on this CPU (no AMX-BF16 or AVX512-BF16 among its flags) is emulated: a training step "
            "takes several times as long as in fp32, up to 28x for the paper's networks (benchmarks/bench_nets.py); "
            "leave --bf16 out here")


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


def evaluate_model(
    model: torch.nn.Module, ds: RGBDSegmentationDataset, device: torch.device, batch_size: int = 4, bf16: bool = False
) -> ConfusionAccumulator:
    """The model's pooled confusion matrix on a dataset (at the network's input size)."""
    model.eval()
    acc = ConfusionAccumulator()
    with torch.no_grad():
        for idx in _batches(list(range(len(ds))), batch_size):
            rgb, depth, label = _collate(ds, idx, device)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                pred = model(rgb, depth).argmax(1)
            acc.add(pred.cpu().numpy(), label.cpu().numpy())
    return acc


@dataclass
class _State:
    """What an epoch changes, and what a checkpoint restores."""

    model: torch.nn.Module
    opt: torch.optim.Optimizer
    start: int = 0
    best: float = -1.0
    best_epoch: int = -1
    history: list[dict] = field(default_factory=list)


def _data_camera(data_dir, labels, camera: CameraModel | None, geometry: FrameGeometry | None) -> tuple[CameraModel, FrameGeometry]:
    if camera is not None and geometry is not None:
        return camera, geometry
    choice = labels_camera(data_dir, labels)
    return camera or choice.camera, geometry or choice.geometry


def _datasets(data_dir, labels, val_labels, config, train_names, val_names, camera, geometry):
    """Training and validation sets: the folder's train/val lists, the given names, or every frame for both."""
    data_dir = Path(data_dir)
    has_splits = (data_dir / "train.txt").is_file() and (data_dir / "val.txt").is_file()
    train_split, val_split = ("train", "val") if has_splits and train_names is None else (None, None)
    if train_split and not read_split(data_dir, "val"):
        train_split, val_split = "train", "train"
    common = {"seed": config.seed, "camera": camera, "geometry": geometry}
    train_ds = RGBDSegmentationDataset(data_dir, labels, train_split, config.data, names=train_names, **common)
    val_ds = RGBDSegmentationDataset(
        data_dir, val_labels or labels, val_split, replace(config.data, augment=False), names=val_names or train_names, **common
    )
    if len(train_ds) == 0:
        raise DatasetError(f"{data_dir}: no training frames")
    return train_ds, val_ds


def _loss_weights(train_ds: RGBDSegmentationDataset, config: TrainConfig, device: torch.device) -> torch.Tensor | None:
    if config.class_weighting == "none":
        return None
    weights = class_weights(train_ds).to(device)
    return weights.sqrt() if config.class_weighting == "sqrt_median_frequency" else weights


def _run_settings(data_dir, labels, val_labels, config: TrainConfig, train_names, val_names, camera, geometry, init_weights) -> dict:
    """What a run folder's manifest records: everything but the number of epochs (a resumed run may train longer)."""
    cfg = config.as_dict()
    cfg.pop("epochs")
    where = lambda p: p if p in (None, "manual") else str(Path(p).resolve())  # noqa: E731
    return {"data": str(Path(data_dir).resolve()), "labels": where(labels), "val_labels": where(val_labels), "config": cfg,
            "train_names": train_names, "val_names": val_names, "camera": camera.as_dict(), "geometry": asdict(geometry),
            "init_weights": where(init_weights)}


def _open_run_dir(out: Path, settings: dict, inputs: list, resume: bool, overwrite: bool) -> None:
    """Refuse a run folder that cannot be used as asked (see :func:`train`)."""
    if resume and overwrite:
        raise DatasetError("--resume continues a run and --overwrite starts it over: give one of them")
    inputs = [p for p in inputs if p not in (None, "manual")]
    has_run = (out / "last.pt").is_file()
    if resume and not has_run and read_manifest(out) is None:
        raise DatasetError(f"{out}: --resume, but it holds no training run to continue (no last.pt)")
    if has_run and not resume and not overwrite:
        raise DatasetError(f"{out}: holds a training run (last.pt); --resume continues it, --overwrite starts it over")
    open_output_dir(out, "train", settings, inputs, overwrite=overwrite)
    if resume and not has_run:
        print(f"note: {out} holds no finished epoch (an interrupted first epoch): training starts at epoch 1", file=sys.stderr)
    if overwrite:
        for name in ("last.pt", "best.pt", "log.csv"):
            (out / name).unlink(missing_ok=True)


def _resume(state: _State, path: Path, config: TrainConfig, device: torch.device) -> None:
    """Continue from ``path``: weights, optimiser, progress and the dropout RNG."""
    ck = read_checkpoint(path, device)
    try:
        saved = config_from_dict(ck.get("config", {}))
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: its training settings cannot be read ({exc})") from None
    if (ck["model"], float(ck["width"])) != (saved.model, float(saved.width)):
        raise DatasetError(f"{path}: inconsistent checkpoint (model {ck['model']!r} width {ck['width']!r}, "
                           f"but trained as {saved.model!r} width {saved.width!r})")
    if replace(saved, epochs=config.epochs) != config:
        mine, theirs = config.as_dict(), saved.as_dict()
        mine.pop("epochs"), theirs.pop("epochs")
        raise DatasetError(f"{path}: was trained with other settings ({'; '.join(settings_differences(theirs, mine))}); "
                           "use the same settings to continue it, or another --out")
    try:
        state.model.load_state_dict(ck["state_dict"])
        state.opt.load_state_dict(ck["optimizer"])
        state.start, state.best, state.best_epoch = int(ck["epoch"]) + 1, float(ck["best_miou"]), int(ck["best_epoch"])
        state.history = list(ck["history"])
        torch.set_rng_state(ck["torch_rng"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DatasetError(f"{path}: not a checkpoint of this run ({exc.__class__.__name__}: {str(exc)[:200]})") from None


SLOW_RUN_S = 1800.0
"""A run estimated to take longer than this gets a note on how to shorten it."""
QUICK_CPU_RECIPE = "--model fastrgbd --width 0.5 --size 120 160 --epochs 30 --channels-last"
"""(Add ``--bf16`` on a CPU with AMX-BF16 or AVX512-BF16.)"""


def _estimate_note(config: TrainConfig, seconds_per_batch: float, batches: int, epochs_left: int) -> str | None:
    """After the first steps: the run's expected length, and how to shorten it when it is long."""
    total = seconds_per_batch * batches * epochs_left * 1.15  # validation costs about 15 % more
    if total < SLOW_RUN_S:
        return None
    hours = total / 3600.0
    return (f"note: at this pace the {epochs_left} epochs left take about {hours:.1f} h "
            f"({config.model}, width {config.width}, {config.data.size[0]}x{config.data.size[1]}); "
            f"Ctrl-C stops (finished epochs are kept) and --resume continues. "
            f"A run of minutes on a CPU: {QUICK_CPU_RECIPE}{' --bf16' if native_bf16() else ''}")


def _train_epoch(net, ds, state: _State, config: TrainConfig, epoch: int, weights, device, show: bool) -> float:
    """One epoch of SGD; returns the mean loss.  In a run's first epoch, after
    three steps, a long run's estimated length is printed (when ``show``)."""
    rank, world = _distributed()
    for group in state.opt.param_groups:
        group["lr"] = learning_rate(config, epoch)
    ds.set_epoch(epoch)
    net.train()
    order = _epoch_order(len(ds), config.seed, epoch, rank, world)
    total, steps = 0.0, 0
    batches = _batches(order, config.batch_size, training=True)
    bar = tqdm(batches, desc=f"epoch {epoch + 1}/{config.epochs}", unit="batch", disable=not show, leave=False)
    t0 = time.perf_counter()
    for idx in bar:
        rgb, depth, label = _collate(ds, idx, device)
        if config.channels_last:
            rgb, depth = rgb.contiguous(memory_format=torch.channels_last), depth.contiguous(memory_format=torch.channels_last)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.bf16):
            logits = net(rgb, depth)
        loss = F.cross_entropy(logits.float(), label, weight=weights)
        state.opt.zero_grad(set_to_none=True)
        loss.backward()
        state.opt.step()
        total += float(loss.detach())
        steps += 1
        bar.set_postfix(loss=f"{total / steps:.4f}")
        if show and epoch == state.start and steps == min(3, len(batches)):
            note = _estimate_note(config, (time.perf_counter() - t0) / steps, len(batches), config.epochs - epoch)
            if note:
                tqdm.write(note, file=sys.stderr)
    bar.close()
    return total / max(steps, 1)


def _build(config: TrainConfig, device: torch.device, world: int, init_weights: str | Path | None) -> tuple[_State, torch.nn.Module]:
    """The model (optionally started from local weights), its DDP wrapper and SGD as the paper."""
    model = build_model(config.model, width=config.width)
    if init_weights is not None:
        load_pretrained(model, init_weights)
    model = model.to(device)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    opt = torch.optim.SGD(model.parameters(), lr=config.lr, momentum=config.momentum, weight_decay=config.weight_decay)
    return _State(model, opt), net


def _fit_epoch(net, train_ds, val_ds, state: _State, config: TrainConfig, epoch: int, weights, device, show: bool) -> dict:
    """Train one epoch, validate, note the best epoch; returns the log row."""
    t0 = time.perf_counter()
    loss = _train_epoch(net, train_ds, state, config, epoch, weights, device, show)
    scores = evaluate_model(state.model, val_ds, device, config.batch_size, config.bf16).scores()
    row = {"epoch": epoch + 1, "loss": loss, "val_miou": scores.miou}
    row.update({f"val_iou_{k}": v.iou for k, v in scores.classes.items()})
    row.update(lr=state.opt.param_groups[0]["lr"], seconds=time.perf_counter() - t0)
    state.history.append(row)
    if scores.miou > state.best:
        state.best, state.best_epoch = scores.miou, epoch + 1
    return row


def _epochs(net, train_ds, val_ds, state: _State, config: TrainConfig, weights, device, out: Path, meta: dict, tb, show: bool, stop) -> None:
    """The epochs from ``state.start``, each recorded (rank 0) before the next begins, until ``stop(epoch)``."""
    rank, _ = _distributed()
    for epoch in range(state.start, config.epochs):
        row = _fit_epoch(net, train_ds, val_ds, state, config, epoch, weights, device, show)
        if rank == 0:
            _record_epoch(out, state, meta, row, epoch, tb)
        if stop(epoch):
            break


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter

        return SummaryWriter(str(out / "tensorboard"))
    except Exception:  # TensorBoard is optional
        return None


def _record_epoch(out: Path, state: _State, meta: dict, row: dict, epoch: int, tb) -> None:
    """Checkpoints (``last.pt`` every epoch, ``best.pt`` when it is the best), ``log.csv``, TensorBoard."""
    payload = {
        **meta,
        "state_dict": state.model.state_dict(),
        "optimizer": state.opt.state_dict(),
        "epoch": epoch,
        "best_miou": state.best,
        "best_epoch": state.best_epoch,
        "history": state.history,
        "torch_rng": torch.get_rng_state(),
    }
    # best.pt and log.csv first, last.pt last: a run killed in between redoes this epoch on --resume
    if state.best_epoch == epoch + 1:
        save_checkpoint(out / "best.pt", payload)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(row))
    writer.writeheader()
    writer.writerows(state.history)
    write_bytes(out / "log.csv", text.getvalue().encode())
    save_checkpoint(out / "last.pt", payload)
    if tb is not None:
        for k, v in row.items():
            if k != "epoch":
                tb.add_scalar(k, v, epoch + 1)


def _pretrain_mam(model, train_ds, config: TrainConfig, device: torch.device, out: Path, show: bool, world: int) -> None:
    """MaM's colourisation and mix-and-match stages before its segmentation
    training (:mod:`drivable.nets.mam`); their losses in ``mam-pretraining.json``."""
    import json

    from .mam import pretrain_mam

    if world > 1:
        raise ValueError("mam's pre-training stages run in one process: train it without torchrun")
    log = pretrain_mam(model, train_ds, config, device, show)
    write_bytes(out / "mam-pretraining.json", json.dumps(log, indent=1).encode())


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
    camera: CameraModel | None = None,
    geometry: FrameGeometry | None = None,
    init_weights: str | Path | None = None,
    overwrite: bool = False,
) -> TrainResult:
    """Train ``config.model`` on ``data_dir`` with ``labels`` (``"manual"`` or a label
    generator's output folder), validate with ``val_labels`` (default: the same);
    splits from ``train.txt``/``val.txt`` or ``train_names``/``val_names`` (else
    every frame serves both).  Writes ``out_dir/last.pt``, ``best.pt``, ``log.csv``.

    ``camera``/``geometry`` (default :func:`~drivable.cameras.labels_camera`) go
    into the checkpoint; ``init_weights``: :func:`~drivable.nets.checkpoint.load_pretrained`.
    The run folder (:func:`~drivable.outputs.open_output_dir`) holding a run is
    continued with ``resume`` (same settings; more epochs allowed), started over
    with ``overwrite``, refused otherwise.  ``stop_after_epoch`` ends the run early
    (as an interruption would), ``time_budget_s`` after the epoch exceeding it."""
    t_start = time.perf_counter()
    rank, world = _distributed()
    device = _device()
    out = Path(out_dir)
    rank == 0 and _note_once(bf16_note(config, device))
    camera, geometry = _data_camera(data_dir, labels, camera, geometry)
    if rank == 0:
        settings = _run_settings(data_dir, labels, val_labels, config, train_names, val_names, camera, geometry, init_weights)
        _open_run_dir(out, settings, [data_dir, labels, val_labels, init_weights], resume, overwrite)
    torch.manual_seed(config.seed)
    np.random.seed(config.seed % 2**32)
    train_ds, val_ds = _datasets(data_dir, labels, val_labels, config, train_names, val_names, camera, geometry)

    state, net = _build(config, device, world, init_weights)
    weights = _loss_weights(train_ds, config, device)
    if resume and (out / "last.pt").is_file():
        _resume(state, out / "last.pt", config, device)
    elif config.model == "mam":
        _pretrain_mam(state.model, train_ds, config, device, out, progress and rank == 0, world)
    meta = checkpoint_meta(config, camera, geometry)
    tb = _tensorboard(out) if rank == 0 else None

    def stop(epoch: int) -> bool:
        return epoch + 1 >= (stop_after_epoch or config.epochs) or time.perf_counter() - t_start > (time_budget_s or float("inf"))

    with stopped_as(lambda: f"training stopped in epoch {len(state.history) + 1} of {config.epochs}; the {len(state.history)} "
                    f"finished epochs are in {out / 'last.pt'} (best validation mIoU {state.best:.4f}); --resume continues"):
        _epochs(net, train_ds, val_ds, state, config, weights, device, out, meta, tb, progress and rank == 0, stop)
    tb is not None and tb.close()
    world > 1 and dist.barrier()
    return TrainResult(state.best, state.best_epoch, out / "last.pt", out / "best.pt", state.history)
