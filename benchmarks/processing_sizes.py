"""What processing a frame smaller buys and costs: the label generator (default
mode) at its processing size and at smaller ones, scored at the resolution of the
frame, and its time per frame.

    python benchmarks/processing_sizes.py [--data DIR] [--n 12] [--seed 3] [--scales 1 0.75 0.5] [--repeats 3]
                                          [--cameras d415 d435 ...] [--mounts wheelchair robot cart]

The processing size (``--proc-size H W`` on every command that reads frames) is
640x480 for GMRPD's crop and the longer side 640 for any other frame; each scale
multiplies both sides.  The labels are brought back to the frame (the crop, each
processing pixel its block: ``FrameGeometry.label_to_full``) and scored there,
inside the processed crop, against the hand labels of the five real GMRPD frames
and the exact labels of ``--n`` synthetic frames of each camera preset and
mounting (``drivable synth``'s scenes, seed ``--seed``).  The time is the
generator's alone, single-threaded, per frame: the median over the frames of
each frame's fastest of ``--repeats`` runs (no PNG decoding or writing).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from drivable import generate_label, params_for_mode  # noqa: E402
from drivable.cameras import CAMERAS, read_camera_json  # noqa: E402
from drivable.dataset import example_data_dir, list_frames, read_depth, read_label, read_rgb  # noqa: E402
from drivable.geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameGeometry, default_geometry  # noqa: E402
from drivable.metrics import ConfusionAccumulator  # noqa: E402
from drivable.parallel import init_worker  # noqa: E402
from drivable.synth import SynthConfig, generate_dataset  # noqa: E402
from drivable.synth.scene import ranges_for  # noqa: E402


def scaled(geometry: FrameGeometry, scale: float) -> FrameGeometry:
    """``geometry`` with its processing size times ``scale`` (each side rounded)."""
    if scale == 1:
        return geometry
    return replace(geometry, proc_height=max(int(round(geometry.proc_height * scale)), 8),
                   proc_width=max(int(round(geometry.proc_width * scale)), 8))


def score(frames: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], camera: CameraModel, geometry: FrameGeometry,
          scales: list[float], repeats: int) -> dict[float, tuple]:
    """Per scale: pooled scores at the frame's resolution (inside the crop) and the
    generator's median ms per frame (each frame's fastest of ``repeats`` runs)."""
    params = params_for_mode("default")
    out = {}
    for scale in scales:
        g = scaled(geometry, scale)
        acc, fastest = ConfusionAccumulator(), []
        for name, rgb, depth, truth in frames:
            times = []
            for _ in range(repeats):
                t = time.perf_counter()
                result = generate_label(rgb, depth, params, camera, g)
                times.append(time.perf_counter() - t)
            fastest.append(min(times))
            acc.add(g.crop(g.label_to_full(result.label)), g.crop(truth), name=name)
        out[scale] = (acc.scores(), 1000 * float(np.median(fastest)), g.proc_shape)
    return out


def synthetic(camera_name: str, mount: str, n: int, seed: int, root: Path):
    camera = CAMERAS[camera_name]
    data = root / f"{camera_name}-{mount}"
    generate_dataset(data, n, seed, 1, SynthConfig(camera=camera, ranges=ranges_for(camera, mount)), progress=False)
    camera, geometry = read_camera_json(data)
    frames = [(r.name, read_rgb(r.rgb), camera.depth_to_mm(read_depth(r.depth)), read_label(r.label)) for r in list_frames(data)]
    return frames, camera, geometry or default_geometry(camera)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="a GMRPD-layout folder with hand labels (default: the example frames)")
    ap.add_argument("--n", type=int, default=12, help="synthetic frames per camera and mounting (0: the real frames only)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.75, 0.5])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cameras", nargs="+", default=["d415", "d435", "d455", "azure-kinect-nfov", "zed2", "kinect"], choices=list(CAMERAS))
    ap.add_argument("--mounts", nargs="+", default=["wheelchair", "robot", "cart"], choices=["gmrpd", "wheelchair", "robot", "cart"])
    args = ap.parse_args()
    if any(not 0 < s <= 1 for s in args.scales):
        ap.error("--scales are shares of the processing size, in (0, 1]")
    init_worker()  # (as drivable label runs: one OpenCV thread)
    refs = list_frames(args.data or example_data_dir())
    if any(r.label is None or r.depth is None for r in refs):
        ap.error(f"{args.data}: every frame needs its depth and a hand label in label/")
    real = [(r.name, read_rgb(r.rgb), read_depth(r.depth), read_label(r.label)) for r in refs]
    rows = [("GMRPD's five real frames (hand labels)", score(real, D415, GMRPD_GEOMETRY, args.scales, args.repeats))]
    with tempfile.TemporaryDirectory() as tmp:
        for camera_name in args.cameras if args.n > 0 else []:
            for mount in args.mounts:
                frames, camera, geometry = synthetic(camera_name, mount, args.n, args.seed, Path(tmp))
                rows.append((f"{camera_name}, {mount} ({args.n} synthetic)", score(frames, camera, geometry, args.scales, args.repeats)))
                print(f"  ({rows[-1][0]} done)", flush=True)
    head = " | ".join(f"x{s:g}: mIoU / anomaly IoU / ms" for s in args.scales)
    print(f"\n| frames | {head} |")
    print("|---|" + "---|" * len(args.scales))
    for title, by_scale in rows:
        cells = [f"{100 * sc.miou:.1f} / {100 * sc.classes['anomaly'].iou:.1f} / {ms:.1f} ({shape[1]}x{shape[0]})"
                 for sc, ms, shape in by_scale.values()]
        print(f"| {title} | " + " | ".join(cells) + " |")
    base = args.scales[0]
    for s in args.scales[1:]:
        ratios = [by_scale[s][1] / by_scale[base][1] for _, by_scale in rows]
        drops = [100 * (by_scale[base][0].miou - by_scale[s][0].miou) for _, by_scale in rows]
        print(f"x{s:g} against x{base:g}: time {np.median(ratios):.2f} (median over the rows), mIoU "
              f"{-np.median(drops):+.1f} (median), {-max(drops):+.1f} (worst row)")


if __name__ == "__main__":
    main()
