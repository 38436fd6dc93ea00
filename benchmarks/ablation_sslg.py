"""Measured effect of every design choice of the label generator on labelled frames.

    python benchmarks/ablation_sslg.py [--data DIR]

Prints a Markdown table: pooled mean IoU and per-class IoU (as Table I) of the
three modes, of the paper's reading of several Hough lines, and of ``default``
mode with one of its changes undone at a time, on the real frames, and the
pooled mean and anomaly IoU on ``--synthetic N`` synthetic frames (exact
labels), so that no choice is judged on five frames alone.  Also the share of
pixels that agree with the authors' own labels (``reference-sslg/``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from drivable import generate_label, params_for_mode
from drivable.dataset import example_data_dir  # noqa: E402
from drivable.dataset import list_frames, read_depth, read_label, read_rgb
from drivable.geometry import GMRPD_GEOMETRY
from drivable.metrics import ConfusionAccumulator
from drivable.synth import generate_dataset

ROWS: list[tuple[str, str, dict]] = [
    ("reference (authors' demo, quirks included)", "reference", {}),
    ("reference + the paper's reading of several lines", "reference", {"line_reading": "paper"}),
    ("paper (the text: several lines, global normalisation, kappa 0.3)", "paper", {}),
    ("paper with the demo's single longest line", "paper", {"line_reading": "longest"}),
    ("**default**", "default", {}),
    ("default, no range limit (range_limit=False)", "default", {"range_limit": False}),
    ("default, boundaries as anomalies (boundaries=False)", "default", {"boundaries": False}),
    ("default, markings as anomalies (ground_markings=False)", "default", {"ground_markings": False}),
    ("default, no 3-D plane fallback (ground_fallback=False)", "default", {"ground_fallback": False}),
    ("default, one ground plane, no profile along the view (ground_profile=False)", "default", {"ground_profile": False}),
    ("default, missing depth counts as ground (evidence 0)", "default", {"missing_depth_evidence": 0.0}),
    ("default, missing depth counts as anomaly (evidence 1)", "default", {"missing_depth_evidence": 1.0}),
    ("default, anomalies kept on hardly measured ground (min_measured_around=0)", "default", {"min_measured_around": 0.0}),
    ("default, anomalies not carried down to where they stand (anomaly_to_contact=False)", "default", {"anomaly_to_contact": False}),
    ("default, no hysteresis (anomaly_seed=None)", "default", {"anomaly_seed": None}),
    ("default, no 5x5 median on anomalies", "default", {"anomaly_median": 0}),
    ("default, RGB map min-max normalised (paper)", "default", {"rgb_normalisation": "global"}),
    ("default, RGB surround = whole image (Algorithm 1)", "default", {"rgb_surround": "image"}),
    ("default, RGB map at full resolution", "default", {"rgb_work_scale": 1, "rgb_blur_downsample": 4}),
    ("default, area-averaged resize", "default", {"resize": "area"}),
    ("default, MATLAB Canny before the Hough transform", "default", {"edge_detector": "matlab"}),
    ("default, the paper's reading of several lines as seed", "default", {"line_reading": "paper"}),
    ("default, colour scale delta_e 30 instead of 40", "default", {"rgb_delta_e": 30.0}),
    ("default, colour scale delta_e 50 instead of 40", "default", {"rgb_delta_e": 50.0}),
    ("default, hole must touch the drivable area as much as far ground (contact 1)", "default", {"hole_contact": 1.0}),
    ("default, the strongest Hough cell as ground, sloped or not", "default", {"ground_line": "strongest"}),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=example_data_dir())
    ap.add_argument("--synthetic", type=int, default=60, help="synthetic frames (0: none)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    frames = []
    for ref in list_frames(args.data):
        ref_path = args.data / "reference-sslg" / ref.name
        frames.append(
            (
                ref.stem,
                read_rgb(ref.rgb),
                read_depth(ref.depth),
                GMRPD_GEOMETRY.nearest_to_proc(read_label(ref.label)),
                read_label(ref_path) if ref_path.is_file() else None,
            )
        )
    synth_frames = []
    if args.synthetic > 0:
        with tempfile.TemporaryDirectory() as tmp:
            generate_dataset(Path(tmp), args.synthetic, seed=1, workers=2, progress=False)
            for ref in list_frames(tmp):
                synth_frames.append((read_rgb(ref.rgb), read_depth(ref.depth), GMRPD_GEOMETRY.nearest_to_proc(read_label(ref.label))))
    print(f"{len(frames)} frames of {args.data} and {len(synth_frames)} synthetic frames (seed 1); pooled IoU as Table I\n")
    names = [f[0] for f in frames]
    print("| variant | mIoU | unknown | drivable | anomaly | worst frame mIoU | agrees with reference-sslg | synthetic mIoU | synthetic anomaly |")
    print("|---|---|---|---|---|---|---|---|---|")
    for title, mode, overrides in ROWS:
        params = params_for_mode(mode, **overrides)
        syn = ConfusionAccumulator()
        for rgb, depth, gt in synth_frames:
            syn.add(generate_label(rgb, depth, params).label, gt)
        ss = syn.scores() if synth_frames else None
        syn_txt = f"{ss.miou:.3f} | {ss.classes['anomaly'].iou:.3f}" if ss else "- | -"
        real = ConfusionAccumulator()
        agree = []
        for name, rgb, depth, gt, ref in frames:
            label = generate_label(rgb, depth, params).label
            real.add(label, gt, name=name)
            if ref is not None:
                agree.append(float((label == ref).mean()))
        per_frame = [v.miou for v in real.frames.values()]
        s = real.scores()
        worst = int(np.argmin(per_frame))
        agree_txt = f"{100 * min(agree):.1f}-{100 * max(agree):.1f} %" if agree else "-"
        print(
            f"| {title} | {s.miou:.3f} | {s.classes['unknown'].iou:.3f} | {s.classes['drivable'].iou:.3f} | "
            f"{s.classes['anomaly'].iou:.3f} | {per_frame[worst]:.3f} ({names[worst]}) | {agree_txt} | {syn_txt} |"
        )


if __name__ == "__main__":
    main()
