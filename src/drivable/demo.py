"""The built-in demo: synthesise scenes with exact labels, label them with the
label generator, score the labels, and write a report with pictures.

It needs no dataset; when the real GMRPD example frames are at hand (see
:func:`default_real_dir`) they are labelled and scored against their hand
labels as well.
"""

from __future__ import annotations

import html
import json
import os
import time
from pathlib import Path

import numpy as np

from .dataset import list_frames, read_depth, read_label, read_rgb, write_png
from .geometry import GMRPD_GEOMETRY
from .labelling import LabelJob, label_frames
from .metrics import Scores, confusion_matrix, evaluate_folders, format_table, scores_from_confusion
from .visualize import overlay

__all__ = ["default_real_dir", "run_demo"]

MODES = ("reference", "default")


def default_real_dir() -> Path | None:
    """The real example frames: ``$DRIVABLE_DATA/gmrpd-examples``, else
    ``../shared/data/gmrpd-examples`` next to the working directory or the
    project; None when none of them exists."""
    candidates = []
    if os.environ.get("DRIVABLE_DATA"):
        candidates.append(Path(os.environ["DRIVABLE_DATA"]) / "gmrpd-examples")
    candidates.append(Path.cwd().parent / "shared" / "data" / "gmrpd-examples")
    candidates.append(Path(__file__).resolve().parents[3] / "shared" / "data" / "gmrpd-examples")
    for c in candidates:
        if (c / "rgb").is_dir() and (c / "label").is_dir():
            return c
    return None


def _score_row(name: str, s: Scores) -> str:
    c = s.classes
    return (
        f"| {name} | {100 * c['unknown'].iou:.1f} | {100 * c['drivable'].iou:.1f} | {100 * c['anomaly'].iou:.1f} "
        f"| {100 * s.mean.precision:.1f} | {100 * s.mean.recall:.1f} | **{100 * s.miou:.1f}** |"
    )


def _label_and_score(data: Path, out: Path, workers: int, progress: bool) -> dict[str, tuple[Scores, float]]:
    refs = list_frames(data)
    results = {}
    for mode in MODES:
        t0 = time.perf_counter()
        outcomes = label_frames(refs, LabelJob(out / f"labels-{mode}", mode), workers, progress)
        elapsed = time.perf_counter() - t0
        failed = [o for o in outcomes if o.failed]
        if failed:
            raise RuntimeError(f"demo: {len(failed)} frames failed, e.g. {failed[0].message}")
        ev = evaluate_folders(out / f"labels-{mode}", data)
        results[mode] = (ev.pooled, len(refs) / elapsed)
    return results


def _pose_errors(synth: Path, labels: Path) -> tuple[float, float]:
    """Mean absolute error of the recovered camera height (cm) and pitch (deg)."""
    dh, dp = [], []
    for scene_file in sorted((synth / "scene").glob("*.json")):
        truth = json.loads(scene_file.read_text())["camera"]
        rec_file = labels / "label" / f"{scene_file.stem}.json"
        if not rec_file.is_file():
            continue
        cam = json.loads(rec_file.read_text()).get("camera") or {}
        if "height_m" in cam:
            dh.append(abs(cam["height_m"] - truth["height_m"]) * 100)
            dp.append(abs(cam["pitch_deg"] - truth["pitch_deg"]))
    return (float(np.mean(dh)), float(np.mean(dp))) if dh else (float("nan"), float("nan"))


def _gallery(data: Path, labels: Path, out: Path, names: list[str], tag: str) -> list[str]:
    """Side-by-side pictures: RGB | hand/exact label | reference | default."""
    rows = []
    for name in names:
        rgb = GMRPD_GEOMETRY.area_to_proc(read_rgb(data / "rgb" / name))
        gt = GMRPD_GEOMETRY.nearest_to_proc(read_label(data / "label" / name))
        panels = [rgb, overlay(rgb, gt)]
        for mode in MODES:
            panels.append(overlay(rgb, read_label(labels / f"labels-{mode}" / "label" / name)))
        strip = np.concatenate([p[::2, ::2] for p in panels], axis=1)
        rel = f"pictures/{tag}-{Path(name).stem}.png"
        write_png(out / rel, strip, rgb=True)
        rows.append(rel)
    return rows


def run_demo(
    out_dir: str | Path,
    n: int = 24,
    seed: int = 0,
    workers: int = 2,
    real_dir: Path | None = None,
    progress: bool = True,
    train_seconds: float = 60.0,
) -> Path:
    """Run the demo into ``out_dir``; returns the path of ``report.md`` (an
    HTML copy, ``report.html``, sits next to it)."""
    from .synth import generate_dataset

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    synth = out / "synthetic"
    t0 = time.perf_counter()
    generate_dataset(synth, n, seed, workers, progress=progress)
    synth_rate = n / (time.perf_counter() - t0)
    synth_scores = _label_and_score(synth, out / "synthetic-labels", workers, progress)
    pose_err = _pose_errors(synth, out / "synthetic-labels" / "labels-default")

    lines = [
        "# drivable demo report",
        "",
        f"Self-supervised labels for {n} synthetic RGB-D frames (seed {seed}), made with the label generator of "
        "Wang, Sun and Liu (RA-L 2019), scored against the frames' exact labels "
        "(pooled confusion matrix, as Table I of the paper; IoU in %).",
        "",
        "| labels | unknown IoU | drivable IoU | anomaly IoU | mean precision | mean recall | mean IoU |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [_score_row(f"{mode} mode", s) for mode, (s, _) in synth_scores.items()]
    lines += [
        "",
        f"Camera pose recovered by `default` mode from the ground plane: mean error {pose_err[0]:.1f} cm in height, "
        f"{pose_err[1]:.2f} deg in pitch.",
        "",
        f"Speed here: {synth_rate:.1f} synthetic frames/s; labelling "
        + ", ".join(f"{mode} {rate:.1f} frames/s" for mode, (_, rate) in synth_scores.items())
        + f" ({workers} worker processes, PNG reading and writing included).",
        "",
        "Pictures: RGB | exact label | reference mode | default mode (blue unknown, green drivable, red anomaly).",
        "",
    ]
    names = [r.name for r in list_frames(synth)][: min(4, n)]
    lines += [f"![{p}]({p})" for p in _gallery(synth, out / "synthetic-labels", out, names, "synthetic")]
    if real_dir is not None:
        real_scores = _label_and_score(Path(real_dir), out / "real-labels", workers, progress)
        lines += [
            "",
            f"## Real GMRPD frames ({real_dir.name}, hand labels)",
            "",
            "| labels | unknown IoU | drivable IoU | anomaly IoU | mean precision | mean recall | mean IoU |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [_score_row(f"{mode} mode", s) for mode, (s, _) in real_scores.items()]
        lines += ["", "Table I style:", "", "```", format_table({m: s for m, (s, _) in real_scores.items()}), "```", ""]
        real_names = [r.name for r in list_frames(real_dir)][:5]
        lines += [f"![{p}]({p})" for p in _gallery(Path(real_dir), out / "real-labels", out, real_names, "real")]
    if train_seconds > 0:
        lines += _network_section(synth, out, progress, train_seconds)
    lines += ["", f"Demo run time: {time.perf_counter() - t_start:.0f} s."]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    (out / "report.html").write_text(_to_html(lines))
    return report


def _network_section(synth: Path, out: Path, progress: bool, budget_s: float = 60.0) -> list[str]:
    """Train the small network for about a minute on the label generator's
    labels of the synthetic training frames (self-supervised: no exact label is
    used), and score it and the labels on the held-out test frames."""
    try:
        import torch

        from .nets.data import DataConfig
        from .nets.experiment import splits_of
        from .nets.predict import load_checkpoint, predict_label
        from .nets.train import TrainConfig, train
    except ImportError:
        return ["", "(PyTorch is not installed: `pip install -e '.[nets]'` adds a trained network to this report.)"]
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    splits = splits_of(synth)
    sslg = out / "synthetic-labels" / "labels-default"
    cfg = TrainConfig(model="fastrgbd", width=0.5, data=DataConfig(size=(120, 160), augment=True), epochs=500, batch_size=4, lr=0.02)
    t0 = time.perf_counter()
    result = train(synth, sslg, out / "network", cfg, progress=progress, train_names=splits["train"], val_names=splits["val"], time_budget_s=budget_s)
    elapsed = time.perf_counter() - t0
    net, meta = load_checkpoint(result.best_checkpoint)
    conf_net = np.zeros((3, 3), np.int64)
    conf_sslg = np.zeros((3, 3), np.int64)
    for stem in splits["test"]:
        gt = GMRPD_GEOMETRY.nearest_to_proc(read_label(synth / "label" / f"{stem}.png"))
        rgb = read_rgb(synth / "rgb" / f"{stem}.png")
        pred = predict_label(net, meta, rgb, read_depth(synth / "depth_u16" / f"{stem}.png"))
        conf_net += confusion_matrix(pred, gt)
        conf_sslg += confusion_matrix(read_label(sslg / "label" / f"{stem}.png"), gt)
    return [
        "",
        "## A network trained on the self-supervised labels",
        "",
        f"`fastrgbd` (width 0.5, 120x160 input) trained for {elapsed:.0f} s ({len(result.history)} epochs) on the "
        f"default-mode labels of the {len(splits['train'])} training frames, best epoch {result.best_epoch} on "
        f"{len(splits['val'])} validation frames; scored on the {len(splits['test'])} test frames against their exact labels:",
        "",
        "| labels | unknown IoU | drivable IoU | anomaly IoU | mean precision | mean recall | mean IoU |",
        "|---|---|---|---|---|---|---|",
        _score_row("label generator (default mode)", scores_from_confusion(conf_sslg)),
        _score_row("fastrgbd trained on them", scores_from_confusion(conf_net)),
        "",
        "A minute of training on a CPU is far from the paper's 400 epochs: this row shows the whole path works, not "
        "what the networks reach (`drivable experiment` runs the comparison).",
    ]


def _to_html(lines: list[str]) -> str:
    """A plain HTML rendering of the report's Markdown subset."""
    body, in_table, in_pre = [], False, False
    for ln in lines:
        if ln.startswith("```"):
            body.append("</pre>" if in_pre else "<pre>")
            in_pre = not in_pre
            continue
        if in_pre:
            body.append(html.escape(ln))
            continue
        if ln.startswith("|"):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            if set("".join(cells)) <= set("-"):
                continue
            if not in_table:
                body.append("<table border='1' cellpadding='4'>")
                in_table = True
            body.append("<tr>" + "".join(f"<td>{html.escape(c).replace('**', '')}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if ln.startswith("# "):
            body.append(f"<h1>{html.escape(ln[2:])}</h1>")
        elif ln.startswith("## "):
            body.append(f"<h2>{html.escape(ln[3:])}</h2>")
        elif ln.startswith("!["):
            src = ln[ln.index("(") + 1 : -1]
            body.append(f"<p><img src='{html.escape(src)}' style='max-width:100%'></p>")
        elif ln.strip():
            body.append(f"<p>{html.escape(ln).replace('`', '')}</p>")
    if in_table:
        body.append("</table>")
    return "<!doctype html><meta charset='utf-8'><title>drivable demo</title>\n" + "\n".join(body) + "\n"
