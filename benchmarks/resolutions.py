"""The label generator (default mode) on the five real GMRPD frames recorded at
other resolutions, against their hand labels.

    python benchmarks/resolutions.py [--data DIR]

A RealSense D415 streams 1280x720, 848x480, 640x360 or 424x240.  Each frame (colour
area-averaged, depth and hand labels nearest) is brought to those sizes, its camera
scaled alike (focal length and principal point; the disparity error stays 0.25 px of
the smaller image, as the camera's own lower-resolution depth has it, so its trusted
range shrinks), and labelled in GMRPD's crop scaled alike (the processing size stays
640x480) and whole.  Prints the pooled mIoU, anomaly and drivable IoU and each frame's
mIoU.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from drivable import generate_label, params_for_mode
from drivable.dataset import example_data_dir, list_frames, read_depth, read_rgb
from drivable.geometry import D415, GMRPD_GEOMETRY, FrameGeometry, whole_frame_geometry
from drivable.metrics import ConfusionAccumulator

SIZES = ((1280, 720), (848, 480), (640, 360), (424, 240))


def scaled_camera(width: int, height: int):
    """GMRPD's D415 at another of its resolutions (pixel centres kept)."""
    if width == D415.width:
        return D415
    s = D415.width / width
    cx, cy = D415.principal_point
    return replace(D415, fx=D415.fx / s, width=width, height=height, cx=(cx + 0.5) / s - 0.5, cy=(cy + 0.5) / s - 0.5,
                   name=f"d415-{width}x{height}")


def scaled_crop(width: int, height: int) -> FrameGeometry:
    """GMRPD's crop (rows 0..689, columns 180..1099) on a frame of this size, at 640x480."""
    if width == D415.width:
        return GMRPD_GEOMETRY
    s = D415.width / width
    g = GMRPD_GEOMETRY
    return FrameGeometry(height, width, int(round(g.row_start / s)), int(round(g.row_stop / s)), int(round(g.col_start / s)),
                         int(round(g.col_stop / s)), g.proc_height, g.proc_width)


def resized(frame: tuple[np.ndarray, np.ndarray, np.ndarray], width: int, height: int):
    rgb, depth, label = frame
    if width == rgb.shape[1]:
        return frame
    return (cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA),
            cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST),
            cv2.resize(label, (width, height), interpolation=cv2.INTER_NEAREST))


def score(frames: dict, width: int, height: int, whole: bool):
    """Pooled scores and per-frame mIoU of default mode at this size, in the scaled crop or whole."""
    camera = scaled_camera(width, height)
    geometry = whole_frame_geometry(width, height) if whole else scaled_crop(width, height)
    acc = ConfusionAccumulator()
    for name, frame in frames.items():
        rgb, depth, label = resized(frame, width, height)
        acc.add(generate_label(rgb, depth, params_for_mode("default"), camera, geometry).label, geometry.nearest_to_proc(label), name=name)
    return acc.scores(), {k: v.miou for k, v in acc.frames.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="a GMRPD-layout folder with hand labels (default: the example frames)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    refs = list_frames(args.data or example_data_dir())
    frames = {r.name: (read_rgb(r.rgb), read_depth(r.depth), cv2.imread(str(r.label), cv2.IMREAD_UNCHANGED)) for r in refs}
    print("| size | processed | mIoU | anomaly IoU | drivable IoU | per frame mIoU |")
    print("|---|---|---|---|---|---|")
    for width, height in SIZES:
        for whole in (False, True):
            s, per = score(frames, width, height, whole)
            where = f"whole, at {whole_frame_geometry(width, height).proc_width}x{whole_frame_geometry(width, height).proc_height}" \
                if whole else "GMRPD's crop, at 640x480"
            print(f"| {width}x{height} | {where} | {100 * s.miou:.1f} | {100 * s.classes['anomaly'].iou:.1f} | "
                  f"{100 * s.classes['drivable'].iou:.1f} | {' / '.join(f'{100 * v:.1f}' for v in per.values())} |", flush=True)


if __name__ == "__main__":
    main()
