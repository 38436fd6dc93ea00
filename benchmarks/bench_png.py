"""PNG decode and encode: drivable's codec (:mod:`drivable.png`) against libpng
(imagecodecs) and OpenCV, on the real GMRPD frames' colour, depth and label
images, single-threaded.

    python benchmarks/bench_png.py [--data DIR] [--repeats 7]

Prints two Markdown tables: ms per image (the median of ``--repeats`` rounds, the
codecs in turn within each round, so that the machine's load falls on all
alike) per kind of image, and for the encoders the size of the files they write
(MB per image).  Every decoder's pixels and every encoder's file, read back, are
checked against libpng's.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import imagecodecs
import numpy as np

from drivable import png as pngfile
from drivable.dataset import example_data_dir, list_frames
from drivable.parallel import init_worker

KINDS = ("rgb", "depth", "label")


def _images(data: Path) -> dict[str, list[bytes]]:
    refs = list_frames(data)
    files = {"rgb": [r.rgb for r in refs], "depth": [r.depth for r in refs], "label": [r.label for r in refs if r.label]}
    return {kind: [Path(p).read_bytes() for p in paths] for kind, paths in files.items() if paths}


def _bgr(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image


def _median_ms(funcs: dict, inputs: list, repeats: int) -> dict[str, float]:
    times: dict[str, list[float]] = {name: [] for name in funcs}
    for _ in range(repeats):
        for name, f in funcs.items():
            t = time.perf_counter()
            for x in inputs:
                f(x)
            times[name].append((time.perf_counter() - t) * 1000 / len(inputs))
    return {name: float(np.median(v)) for name, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=example_data_dir())
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    init_worker()  # (one OpenCV thread, freed memory kept: as drivable's commands run)
    files = _images(args.data)
    decoders = {"libpng (imagecodecs)": imagecodecs.png_decode,
                "OpenCV": lambda b: cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_UNCHANGED)}
    if pngfile.decode_png(files["rgb"][0]) is None:
        print("drivable.png does not decode here (numba missing or DRIVABLE_NUMBA=0): libpng serves", file=sys.stderr)
    else:
        decoders = {"drivable.png": pngfile.decode_png, **decoders}
    encoders = {"drivable.png": pngfile.encode_png, "OpenCV (default level)": lambda im: cv2.imencode(".png", _bgr(im))[1].tobytes(),
                "libpng (imagecodecs, level 1)": lambda im: imagecodecs.png_encode(im, level=1)}
    print(f"{args.data}: {', '.join(f'{len(v)} {k}' for k, v in files.items())} images; ms per image, median of {args.repeats} rounds\n")
    decoded = {kind: [imagecodecs.png_decode(b) for b in blobs] for kind, blobs in files.items()}
    for kind, images in decoded.items():
        for name, f in decoders.items():
            out = f(files[kind][0])
            assert np.array_equal(out if name != "OpenCV" else _bgr(out), images[0]), f"{name} differs from libpng on {kind}"
        for name, f in encoders.items():
            assert np.array_equal(imagecodecs.png_decode(f(images[0])), images[0]), f"{name}'s {kind} file reads back wrong"
    print("| decode | " + " | ".join(KINDS) + " |\n|---|" + "---|" * len(KINDS))
    dec = {kind: _median_ms(decoders, blobs, args.repeats) for kind, blobs in files.items()}
    for name in decoders:
        print(f"| {name} | " + " | ".join(f"{dec[k][name]:.2f}" for k in KINDS if k in dec) + " |")
    print("\n| encode (ms / MB) | " + " | ".join(KINDS) + " |\n|---|" + "---|" * len(KINDS))
    enc = {kind: _median_ms(encoders, images, args.repeats) for kind, images in decoded.items()}
    size = {kind: {name: np.mean([len(f(im)) for im in images]) / 1e6 for name, f in encoders.items()} for kind, images in decoded.items()}
    for name in encoders:
        print(f"| {name} | " + " | ".join(f"{enc[k][name]:.2f} / {size[k][name]:.3f}" for k in KINDS if k in enc) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
