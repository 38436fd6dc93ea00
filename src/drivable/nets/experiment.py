"""The paper's experiment (Table I): every network trained on the label
generator's labels and on the hand labels, scored on the test split against the
hand labels, next to the label generator itself.

Without split lists the frames are split 60/20/20 by name (test at least one).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..dataset import list_frames, read_depth, read_label, read_rgb, read_split
from ..geometry import GMRPD_GEOMETRY
from ..labelling import LabelJob, label_frames
from ..metrics import Scores, confusion_matrix, format_table, scores_from_confusion
from .predict import load_checkpoint, predict_label
from .train import TrainConfig, train

__all__ = ["run_experiment", "splits_of"]


def splits_of(data_dir: Path) -> dict[str, list[str]]:
    """Frame stems of the train/val/test splits (the folder's lists, or 60/20/20 by name)."""
    if all((data_dir / f"{s}.txt").is_file() for s in ("train", "val", "test")):
        return {s: read_split(data_dir, s) for s in ("train", "val", "test")}
    stems = [r.stem for r in list_frames(data_dir)]
    n = len(stems)
    n_test = max(1, round(0.2 * n))
    n_val = max(1, round(0.2 * n)) if n >= 3 else 0
    train_part = stems[: n - n_test - n_val] or stems[:1]
    return {"train": train_part, "val": stems[len(train_part) : len(train_part) + n_val] or train_part, "test": stems[n - n_test :]}


def _score_labels(data_dir: Path, names: list[str], label_of) -> Scores:
    conf = np.zeros((3, 3), np.int64)
    for stem in names:
        gt = GMRPD_GEOMETRY.nearest_to_proc(read_label(data_dir / "label" / f"{stem}.png"))
        conf += confusion_matrix(label_of(stem), gt)
    return scores_from_confusion(conf)


def run_experiment(
    data_dir: str | Path,
    out_dir: str | Path,
    models: list[str],
    label_sources: list[str],
    config: TrainConfig = TrainConfig(),
    sslg_mode: str = "default",
    workers: int = 1,
    progress: bool = True,
) -> dict[str, Scores]:
    """Rows of Table I, the label generator's first; also writes ``table.txt`` and ``results.json``."""
    data, out = Path(data_dir), Path(out_dir)
    splits = splits_of(data)
    sslg_dir = out / f"sslg-{sslg_mode}"
    refs = list_frames(data)
    label_frames(refs, LabelJob(sslg_dir, sslg_mode), workers, progress)
    rows: dict[str, Scores] = {}
    rows[f"SSLG ({sslg_mode})"] = _score_labels(data, splits["test"], lambda s: read_label(sslg_dir / "label" / f"{s}.png"))
    for model in models:
        for source in label_sources:
            labels = str(sslg_dir) if source == "sslg" else "manual"
            run = out / f"{model}-{source}"
            cfg = replace(config, model=model)
            train(data, labels, run, cfg, progress=progress, train_names=splits["train"], val_names=splits["val"])
            net, meta = load_checkpoint(run / "best.pt")
            rows[f"{model} ({source})"] = _score_labels(
                data,
                splits["test"],
                lambda s: predict_label(net, meta, read_rgb(data / "rgb" / f"{s}.png"), read_depth(data / "depth_u16" / f"{s}.png")),
            )
    table = format_table(rows)
    (out / "table.txt").write_text(table + "\n")
    (out / "results.json").write_text(
        json.dumps(
            {
                "splits": {k: len(v) for k, v in splits.items()},
                "config": {"epochs": config.epochs, "size": list(config.data.size), "width": config.width},
                "rows": {k: {"mean": v.mean.as_dict(), **{c: s.as_dict() for c, s in v.classes.items()}} for k, v in rows.items()},
            },
            indent=2,
        )
    )
    return rows
