"""The label generator (default mode) on synthetic frames of every camera preset
and mounting, against the exact labels.

    python benchmarks/cameras.py [--n 20] [--seed 3] [--workers 2] [--cameras d415 d435 ...] [--mounts ...]
                                 [--boundaries] [--markings] [--flat] [--upside-down | --mounted-roll DEG] [--set FIELD=VALUE ...]
                                 [--intrinsics-only generic|measured]

For every camera preset and mounting range (wheelchair 0.3-0.5 m at 0-15 deg,
robot 0.2-0.3 m at 0-15 deg, cart 0.8-1.5 m at 15-40 deg, and the wheelchair
rolled +-8 deg) it renders ``--n`` frames, labels them, and prints a Markdown
table: pooled mIoU and anomaly IoU, the share of frames whose ground was found
(and by which method), and the mean and worst camera height and pitch errors,
the pitch both against the scene's nominal pose and against the plane that best
fits the exact ground in view (the synthetic ground undulates by up to 12 mm,
which tilts the ground a camera sees by up to half a degree).
The first row (GMRPD's D415 on its wheelchair) is the reference the targets
compare with.  ``--upside-down`` mounts every camera rolled by 180 deg, ``--mounted-roll 90``
(or 270) on its side (and labels with ``CameraModel.mounted_roll``).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from drivable.cameras import CAMERAS, resolve_camera  # noqa: E402
from drivable.dataset import list_frames  # noqa: E402
from drivable.geometry import default_geometry  # noqa: E402
from drivable.labelling import LabelJob, label_dataset  # noqa: E402
from drivable.metrics import evaluate_folders  # noqa: E402
from drivable.noise import calibrated_camera, folder_sample  # noqa: E402
from drivable.sslg import params_for_mode  # noqa: E402
from drivable.synth import SynthConfig, generate_dataset  # noqa: E402
from drivable.synth.scene import ranges_for  # noqa: E402

MOUNTINGS = {
    "gmrpd": ("gmrpd", None),
    "wheelchair": ("wheelchair", None),
    "robot": ("robot", None),
    "cart": ("cart", None),
    "wheelchair, roll +-8": ("wheelchair", (-8.0, 8.0)),
}


def run(camera_name: str, mounting: str, n: int, seed: int, workers: int, root: Path, boundaries: bool = False,
        flat: bool = False, markings: bool = False, params: dict | None = None, mounted_roll: int = 0,
        intrinsics_only: str | None = None) -> dict:
    camera = replace(CAMERAS[camera_name], mounted_roll=mounted_roll)
    mount, roll = MOUNTINGS[mounting]
    ranges = replace(ranges_for(camera, mount, roll_deg=roll), boundary_features=boundaries, ground_markings=markings)
    if flat:  # a plane: no undulation, no change of slope
        ranges = replace(ranges, undulation_m=(0.0, 0.0), slope_deg=(0.0, 0.0))
    data, labels = root / f"{camera_name}-{mounting}", root / f"{camera_name}-{mounting}-labels"
    generate_dataset(data, n, seed, workers, SynthConfig(camera=camera, ranges=ranges), progress=False)
    t0 = time.perf_counter()
    labelled_by, law = camera, None
    if intrinsics_only:  # (as `drivable label DATA --fx FX` takes it: the frame size and focal length, nothing else)
        labelled_by = resolve_camera(None, overrides={"fx": camera.fx, "mounted_roll": mounted_roll or None},
                                     frame_size=(camera.width, camera.height)).camera
        if intrinsics_only == "measured":
            labelled_by, _ = calibrated_camera(labelled_by, folder_sample(list_frames(data), labelled_by), default_geometry(labelled_by))
        law = f"{labelled_by.noise.sigma_mm(1000.0, labelled_by):.1f}, {labelled_by.max_depth_mm / 1000:.2f} m"
    job = LabelJob(labels, "default", params=params_for_mode("default", **(params or {})), camera=labelled_by,
                   geometry=default_geometry(labelled_by))
    outcomes = label_dataset(data, job, workers, progress=False)
    seconds = time.perf_counter() - t0
    scores = evaluate_folders(labels, data).pooled
    dh, dp, dp_view, methods = [], [], [], {}
    for o in outcomes:
        rec = json.loads((labels / "label" / f"{Path(o.name).stem}.json").read_text())
        scene = json.loads((data / "scene" / f"{Path(o.name).stem}.json").read_text())
        truth, in_view = scene["camera"], scene.get("visible_ground")
        methods[rec.get("ground_method")] = methods.get(rec.get("ground_method"), 0) + 1
        if rec["camera"]:
            dh.append(abs(rec["camera"]["height_m"] - truth["height_m"]) * 100)
            dp.append(abs(rec["camera"]["pitch_deg"] - truth["pitch_deg"]))
            if in_view:
                dp_view.append(abs(rec["camera"]["pitch_deg"] - in_view["pitch_deg"]))
    return {"scores": scores, "dh": dh, "dp": dp, "dp_view": dp_view, "methods": methods, "n": n, "ms": 1000 * seconds / n * workers,
            "law": law, "own_law": f"{camera.noise.sigma_mm(1000.0, camera):.1f}, {camera.max_depth_mm / 1000:.2f} m"}


def _value(text: str) -> object:
    """A ``--set`` value: true/false, a number, or the text itself."""
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        return float(text) if any(c in text for c in ".e") else int(text)
    except ValueError:
        return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cameras", nargs="+", default=list(CAMERAS))
    ap.add_argument("--mounts", nargs="+", default=list(MOUNTINGS), choices=list(MOUNTINGS))
    ap.add_argument("--keep", type=Path, default=None, help="keep the frames and labels here")
    ap.add_argument("--boundaries", action="store_true", help="scenes with hedges, bushes, skirting boards, door frames, glossy floors")
    ap.add_argument("--flat", action="store_true", help="a flat ground (no undulation, no change of slope): the pose is exact")
    ap.add_argument("--markings", action="store_true", help="scenes with lane lines, tactile paving strips, crossing bands painted on the walkway")
    ap.add_argument("--upside-down", dest="mounted_roll", action="store_const", const=180, default=0,
                    help="every camera mounted upside down (rolled 180 deg)")
    ap.add_argument("--mounted-roll", type=int, choices=[0, 90, 180, 270], default=0,
                    help="every camera mounted rolled by this quarter turn (90: on its right side)")
    ap.add_argument("--intrinsics-only", choices=["generic", "measured"], default=None,
                    help="label as a camera known by its focal length alone (the frames' size, --fx): with the generic error law "
                         "and range, or with those `drivable label` measures on the frames (drivable.noise)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="default mode with these parameters changed (e.g. ground_markings=false), to measure a choice")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    params = {k: _value(v) for k, v in (item.split("=", 1) for item in args.set)}
    extra = (", with boundary features" if args.boundaries else "") + (", flat ground" if args.flat else "")
    extra += (", with markings" if args.markings else "") + (f", cameras mounted rolled {args.mounted_roll} deg" if args.mounted_roll else "") + "".join(f", {k}={v}" for k, v in params.items())
    extra += f", known by the focal length alone, {args.intrinsics_only} error law" if args.intrinsics_only else ""
    print(f"{args.n} synthetic frames per row (seed {args.seed}{extra}); default mode against the exact labels\n")
    print("| camera | mounting | mIoU | anomaly IoU | ground found | by 3-D fit | height error cm (mean / max) | pitch error deg (mean / max) "
          "| pitch error to the ground in view (mean / max) | ms/frame |" + (" error law mm at 1 m, range (the preset's) |" if args.intrinsics_only else ""))
    print("|---|---|---|---|---|---|---|---|---|---|" + ("---|" if args.intrinsics_only else ""))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        for cam in args.cameras:
            for mounting in args.mounts:
                if mounting == "gmrpd" and cam != "d415":
                    continue
                r = run(cam, mounting, args.n, args.seed, args.workers, root, args.boundaries, args.flat, args.markings, params,
                         args.mounted_roll, args.intrinsics_only)
                s = r["scores"]
                found = len(r["dh"]) / r["n"]
                fit3d = r["methods"].get("plane-fit-3d", 0) / r["n"]
                dh = f"{np.mean(r['dh']):.2f} / {np.max(r['dh']):.2f}" if r["dh"] else "-"
                dp = f"{np.mean(r['dp']):.2f} / {np.max(r['dp']):.2f}" if r["dp"] else "-"
                dpv = f"{np.mean(r['dp_view']):.2f} / {np.max(r['dp_view']):.2f}" if r["dp_view"] else "-"
                print(f"| {cam} | {mounting} | {100 * s.miou:.1f} | {100 * s.classes['anomaly'].iou:.1f} | {100 * found:.0f} % "
                      f"| {100 * fit3d:.0f} % | {dh} | {dp} | {dpv} | {r['ms']:.0f} |"
                      + (f" {r['law']} ({r['own_law']}) |" if args.intrinsics_only else ""), flush=True)


if __name__ == "__main__":
    main()
