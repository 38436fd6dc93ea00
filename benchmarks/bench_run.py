"""Speed of online segmentation (``drivable run``'s loop) on this machine.

    python benchmarks/bench_run.py [--n 30] [--threads 1 2]

Frames are rendered once (GMRPD's D415 at 1280x720, processed at 640x480, and a
Kinect-style camera at 640x480) and held decoded in memory, as a bag's messages
are after decoding, so no PNG decoding is in the way.  For the label generator
(default mode) and for the small network exported to ONNX (``fastrgbd``, width
0.5, 240x320 input, run by onnxruntime alone), with one and two threads, it
prints frames per second and the median and 95th-percentile latency of
``drivable.runtime.run_frames``.  The network is trained for one epoch only: its
speed, not its accuracy, is measured here.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from drivable.cameras import CAMERAS
from drivable.dataset import list_frames, read_depth, read_rgb
from drivable.geometry import default_geometry
from drivable.runtime import OnnxEngine, run_frames, sslg_engine
from drivable.streams import RGBDFrame
from drivable.synth import SynthConfig, generate_dataset


def _frames(root: Path, camera_name: str, n: int) -> tuple[list[RGBDFrame], object]:
    camera = CAMERAS[camera_name]
    generate_dataset(root / camera_name, n, 5, 2, SynthConfig(camera=camera), progress=False)
    refs = list_frames(root / camera_name)
    frames = [RGBDFrame(k, read_rgb(r.rgb), read_depth(r.depth), int(k * 1e9 / 30), int(k * 1e9 / 30)) for k, r in enumerate(refs)]
    return frames, camera


def _onnx_model(root: Path) -> Path:
    from drivable.nets.config import DataConfig, TrainConfig
    from drivable.nets.predict import export_onnx
    from drivable.nets.train import train

    data = root / "train"
    generate_dataset(data, 6, 1, 2, progress=False)
    cfg = TrainConfig(model="fastrgbd", width=0.5, data=DataConfig(size=(240, 320)), epochs=1)
    ck = train(data, "manual", root / "run", cfg, progress=False).last_checkpoint
    export_onnx(ck, root / "fastrgbd.onnx")
    return root / "fastrgbd.onnx"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-run-"))
    sources = {"d415 1280x720": _frames(root, "d415", args.n), "kinect 640x480": _frames(root, "kinect", args.n)}
    model = _onnx_model(root)
    print(f"{args.n} frames in memory per source; fps and latency of run_frames (ms)\n")
    print("| engine | input | threads | fps | latency median | latency p95 |")
    print("|---|---|---|---|---|---|")
    for threads in args.threads:
        cv2.setNumThreads(threads)
        os.environ["OMP_NUM_THREADS"] = str(threads)
        for source, (frames, camera) in sources.items():
            geometry = default_geometry(camera)
            engines = {"sslg (default mode)": sslg_engine(camera, geometry),
                       "sslg, --ground-tracking 0.5 --depth-smoothing 0.4": sslg_engine(camera, geometry, ground_tracking=0.5,
                                                                                         depth_smoothing=0.4)}
            import onnxruntime as ort

            onnx = OnnxEngine(model, camera, geometry)
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            onnx.session = ort.InferenceSession(str(model), opts, providers=["CPUExecutionProvider"])
            engines["fastrgbd 0.5, 240x320, ONNX"] = onnx
            for name, engine in engines.items():
                engine(*(frames[0].rgb, frames[0].depth_mm))  # warm-up
                st = run_frames(frames, engine)
                lat = np.asarray(st.latencies_ms)
                print(f"| {name} | {source} | {threads} | {st.processed / st.seconds:.1f} | {np.median(lat):.1f} | {np.percentile(lat, 95):.1f} |")


if __name__ == "__main__":
    main()
