"""Smoothing the ground over time, measured on synthetic drives (``synth --sequence``).

    python benchmarks/sequence.py [--sequences 4] [--n 60] [--smoothing none 0.5 d0.4 0.5+d0.4] [--cameras d415 d435-depth]

Each sequence is one drive through one scene at 1 m/s and 30 fps with the
camera rocking as ``drivable.synth.sequence.Motion`` describes; every frame is
labelled in default mode with each smoothing: ``none`` (every frame on its own), a
ground tracker's weight ``W``, depth smoothing ``dA`` (alpha A), or both, ``W+dA``.  Printed per camera and weight: pooled mIoU and anomaly IoU
against the exact labels, the camera height and pitch errors (mean and worst),
the pose jitter (standard deviation of the frame-to-frame change of the pitch
error: what the estimate shakes beyond the true motion), the label flicker (share
of pixels whose class changes between consecutive frames) beside the exact
labels' own flicker, and the frames whose ground came from the previous frames.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from drivable.cameras import CAMERAS  # noqa: E402
from drivable.dataset import list_frames, read_depth, read_label, read_rgb  # noqa: E402
from drivable.geometry import default_geometry  # noqa: E402
from drivable.metrics import ConfusionAccumulator, label_flicker  # noqa: E402
from drivable.sslg import generate_label_in_stream, params_for_mode  # noqa: E402
from drivable.sslg.tracking import PREVIOUS_FRAMES, stream_tracker  # noqa: E402
from drivable.synth import SynthConfig, generate_dataset  # noqa: E402
from drivable.synth.scene import ranges_for  # noqa: E402
from drivable.synth.sequence import Motion  # noqa: E402


def drive(root: Path, camera_name: str, seed: int, n: int, motion: Motion) -> list[dict]:
    camera = CAMERAS[camera_name]
    mount = "gmrpd" if camera_name == "d415" else "wheelchair"
    out = root / f"{camera_name}-{seed}"
    generate_dataset(out, n, seed, 2, SynthConfig(camera=camera, ranges=ranges_for(camera, mount)), progress=False, sequence=motion)
    frames = []
    for ref in list_frames(out):
        truth = json.loads((out / "scene" / f"{ref.stem}.json").read_text())["camera"]
        frames.append({"rgb": read_rgb(ref.rgb), "depth": read_depth(ref.depth), "label": read_label(out / "label" / ref.name),
                       "pose": truth})
    return frames


def smoothing(spec: str) -> tuple[float | None, float | None]:
    """``none``, ``W``, ``dA`` or ``W+dA``: (ground tracking weight, depth smoothing alpha)."""
    weight = alpha = None
    for part in spec.split("+"):
        if part.startswith("d"):
            alpha = float(part[1:])
        elif part != "none":
            weight = float(part)
    return weight, alpha


def label_drive(frames: list[dict], camera_name: str, spec: str, acc: ConfusionAccumulator) -> dict:
    camera = CAMERAS[camera_name]
    geometry = default_geometry(camera)
    params = params_for_mode("default")
    tracker = stream_tracker(camera, geometry, *smoothing(spec))
    labels, dh, dp, held = [], [], [], 0
    for f in frames:
        r = generate_label_in_stream(f["rgb"], f["depth"], params, camera, geometry, tracker)
        acc.add(r.label, f["label"])
        labels.append(r.label)
        held += r.ground_method == PREVIOUS_FRAMES
        if r.camera_pose:
            dh.append(100 * (r.camera_pose["height_m"] - f["pose"]["height_m"]))
            dp.append(r.camera_pose["pitch_deg"] - f["pose"]["pitch_deg"])
        else:
            dh.append(np.nan)
            dp.append(np.nan)
    truth = [acc.to_processing(f["label"], "ground truth") for f in frames]
    return {"labels": labels, "dh": np.array(dh), "dp": np.array(dp), "flicker": label_flicker(labels),
            "true_flicker": label_flicker(truth), "held": held}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=4)
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--smoothing", nargs="+", default=["none", "0.5", "d0.4", "0.5+d0.4"],
                    help="none: every frame on its own; W: ground tracker weight W; dA: depth smoothing alpha A; W+dA: both")
    ap.add_argument("--cameras", nargs="+", default=["d415", "d435-depth"])  # (the README's tables)
    ap.add_argument("--wobble", type=float, nargs=3, default=None, metavar=("PITCH", "ROLL", "HEIGHT_MM"),
                    help="the camera's rocking (default: Motion()'s); 0 0 0 for a camera that glides")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    motion = Motion() if args.wobble is None else Motion(pitch_deg=args.wobble[0], roll_deg=args.wobble[1], height_m=args.wobble[2] / 1000)
    print(f"{args.sequences} drives of {args.n} frames per camera (1 m/s, 30 fps, {motion.pitch_deg} deg pitch, "
          f"{motion.roll_deg} deg roll and {1000 * motion.height_m:g} mm rocking); default mode against the exact labels and poses\n")
    print("| camera | smoothing | mIoU | anomaly IoU | height error cm (mean / max) | pitch error deg (mean / max) "
          "| pose jitter deg | label flicker % (exact labels) | ground from previous frames |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for cam in args.cameras:
            drives = [drive(Path(tmp), cam, args.seed + k, args.n, motion) for k in range(args.sequences)]
            for name in args.smoothing:
                acc = ConfusionAccumulator(default_geometry(CAMERAS[cam]))
                runs = [label_drive(frames, cam, name, acc) for frames in drives]
                s = acc.scores()
                dh = np.abs(np.concatenate([r["dh"] for r in runs]))
                dp = np.abs(np.concatenate([r["dp"] for r in runs]))
                jitter = np.nanmean([np.nanstd(np.diff(r["dp"])) for r in runs])
                flicker = np.mean([r["flicker"] for r in runs])
                true_flicker = np.mean([r["true_flicker"] for r in runs])
                held = sum(r["held"] for r in runs)
                print(f"| {cam} | {name} | {100 * s.miou:.2f} | {100 * s.classes['anomaly'].iou:.2f} | "
                      f"{np.nanmean(dh):.2f} / {np.nanmax(dh):.2f} | {np.nanmean(dp):.3f} / {np.nanmax(dp):.3f} | {jitter:.3f} | "
                      f"{100 * flicker:.3f} ({100 * true_flicker:.3f}) | {held} of {len(dh)} |", flush=True)


if __name__ == "__main__":
    main()
