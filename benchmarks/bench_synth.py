"""Speed of the synthetic frame generator at full size (1280x720).

    python benchmarks/bench_synth.py [--n 40] [--workers 1 2]

Prints ms per frame for rendering alone (every pixel ray cast, and every 2x2
block, the default) and frames per second end to end (render + PNG encoding +
writing) with N worker processes.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from drivable.synth import SynthConfig, generate_dataset, render_frame, sample_scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    cv2.setNumThreads(1)
    scenes = [sample_scene(s) for s in range(args.n)]
    print(f"{args.n} scenes, 1280x720, {os.cpu_count()} cores\n")
    print("| measure | value |")
    print("|---|---|")
    for scale in (1, 2):
        cfg = SynthConfig(render_scale=scale)
        render_frame(scenes[0], cfg)
        times = []
        for sc in scenes:
            t = time.perf_counter()
            render_frame(sc, cfg)
            times.append((time.perf_counter() - t) * 1000)
        print(f"| render only, render_scale {scale}: median ms/frame (90th pct) | {np.median(times):.1f} ({np.percentile(times, 90):.1f}) |")
    for w in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            generate_dataset(Path(tmp), args.n, seed=0, workers=w, progress=False)
            dt = time.perf_counter() - t
        print(f"| end to end (render + encode + write), {w} worker(s): frames/s | {args.n / dt:.1f} ({args.n / dt / w:.1f} per worker) |")


if __name__ == "__main__":
    main()
