"""The ``drivable`` command.

    drivable demo [--out DIR]                        the built-in demo (no dataset needed)
    drivable info DATA_DIR|BAG                       how a source is read, its camera, its first frame's ground
    drivable extract BAG --out DATA_DIR              a ROS 1/2 bag's colour and depth as a GMRPD folder
    drivable label DATA_DIR --out OUT_DIR            self-supervised labels (SSLG)
    drivable evaluate PRED_DIR GT_DIR [--json FILE]  Table I scores against hand labels
    drivable baseline evd|nlpr DATA_DIR --out DIR    the paper's baselines (Tables II, III) as labels
    drivable synth --n N --out DIR                   synthetic frames with exact labels
    drivable train DATA_DIR --labels L --out RUN     train a segmentation network
    drivable predict DATA_DIR --checkpoint CK --out OUT_DIR
    drivable export CHECKPOINT MODEL.onnx            ONNX, checked against PyTorch
    drivable run BAG|realsense|ros2:/NS [--engine sslg|CK.pt|M.onnx]   online segmentation (fps, latency)
    drivable experiment DATA_DIR --out DIR           the paper's Table I

``drivable COMMAND --help`` lists every option with its default.  Exit status:
0 when every frame was processed, 1 when any frame failed (the others are
still written), 2 for unusable arguments, folders or files (one line naming
the file and the problem) and for a batch stopped by its output's disk (full,
over its quota or read-only: finished outputs are kept, the same command
continues), 3 for an internal error (a bug: its traceback is
printed), 130 / 143 when stopped by Ctrl-C / SIGTERM (finished outputs are
kept; the same command continues).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
from itertools import islice
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import get_args

from . import __version__
from .dataset import DatasetError, FrameRef, OutputDiskError, write_json, write_png
from .cameras import CAMERAS
from .parallel import Interrupted, interruption_of, stop_on_sigterm
from .nets.config import EXPORT_TOLERANCE, ClassWeighting, DataConfig, DepthInput, LRSchedule, TrainConfig
from .sslg import MODES

__all__ = ["main", "build_parser"]


class UsageError(Exception):
    """Arguments that cannot be used (exit status 2)."""


def _command(sub, name: str, help: str) -> argparse.ArgumentParser:
    """A subcommand whose ``--help`` shows every option's default."""
    return sub.add_parser(name, help=help, description=help, formatter_class=argparse.ArgumentDefaultsHelpFormatter)


OVERWRITE_HELP = "redo the outputs of an earlier run in --out with these settings (never allowed over files drivable did not write)"


def _add_camera_flags(p: argparse.ArgumentParser, default: str = "the data folder's camera.json / camera.yaml, else GMRPD's Intel RealSense D415") -> None:
    g = p.add_argument_group(f"camera (default: {default})")
    g.add_argument("--camera", default=None, metavar="FILE|PRESET",
                   help=f"a ROS camera_info YAML, a camera.json, or a preset: {', '.join(CAMERAS)}")
    g.add_argument("--fx", type=float, default=None, help="focal length in pixels, x (full resolution)")
    g.add_argument("--fy", type=float, default=None, help="focal length in pixels, y (default: fx)")
    g.add_argument("--focal", type=float, default=None, help="focal length for both axes (fx = fy)")
    g.add_argument("--cx", type=float, default=None, help="principal point column (default: image centre)")
    g.add_argument("--cy", type=float, default=None, help="principal point row (default: image centre)")
    g.add_argument("--baseline", type=float, default=None, help="stereo baseline in mm (only for a stereo noise model)")
    g.add_argument("--depth-scale", type=float, default=None, metavar="MM_PER_UNIT",
                   help="millimetres per unit of integer depth: 1 (mm), 3.90625 (metres*256), 0.2 (TUM, 5000 per metre); "
                        "float depth is read as metres or millimetres by its values, and no unit applies to it")
    g.add_argument("--min-depth-mm", type=float, default=None, help="depth nearer than this is invalid")
    g.add_argument("--max-depth-mm", type=float, default=None,
                   help="depth beyond this is invalid (label, for a camera known by its intrinsics alone: the farthest depth "
                        "five of its frames hold, where nearer than its ground is trusted)")
    g.add_argument("--depth-noise", default=None, metavar="SPEC",
                   help="the sensor's depth error: stereo:PX (needs --baseline), quadratic:MM_AT_1M, tof:MM[,SHARE], lidar:MM, none "
                        "(label, for a camera known by its intrinsics alone: measured on the ground of five of its frames)")
    g.add_argument("--upside-down", dest="mounted_roll", action="store_const", const=180, default=None,
                   help="the camera is mounted upside down (rolled 180 deg): frames are labelled turned upright, "
                        "the outputs lie on the frames as recorded (label finds it on five frames where no flag "
                        "nor the camera file says how the camera is mounted)")
    g.add_argument("--upright", dest="mounted_roll", action="store_const", const=0,
                   help="the camera is mounted upright: label does not judge how it is mounted")
    g.add_argument("--mounted-roll", dest="mounted_roll", type=_mounted_roll, default=None, metavar="DEG",
                   help="the camera's roll as mounted, clockwise seen from behind it: 0 upright, 90 on its right side "
                        "(the ground at the right of its frames), 180 upside down, 270 (or -90) on its left side")
    g.add_argument("--crop", type=int, nargs=4, default=None, metavar=("ROW0", "ROW1", "COL0", "COL1"),
                   help="process this part of the frame (end exclusive; default: GMRPD's crop for GMRPD frames, else all)")
    g.add_argument("--proc-size", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help="processing size (default: the longer side 640, the aspect kept)")


CAMERA_FLAGS = ("camera", "fx", "fy", "focal", "cx", "cy", "baseline", "depth_scale", "min_depth_mm", "max_depth_mm",
                "depth_noise", "mounted_roll", "crop", "proc_size")
ORIENTATION_FLAGS = "--upright, --upside-down or --mounted-roll"


def _mounted_roll(text: str) -> int:
    """``--mounted-roll``: a quarter turn in degrees (-90 is 270)."""
    from .geometry import MOUNTED_ROLLS

    try:
        roll = int(text) % 360
    except ValueError:
        roll = None
    if roll not in MOUNTED_ROLLS:
        raise argparse.ArgumentTypeError(f"{text!r}: give 0, 90, 180 or 270 (-90): the camera's roll as mounted, in quarter turns")
    return roll


def _camera_flags_given(args: argparse.Namespace) -> bool:
    return any(getattr(args, f) is not None for f in CAMERA_FLAGS)


def _camera_given(args: argparse.Namespace, data_dir: Path) -> bool:
    """Whether the flags or the data folder say which camera took the frames."""
    from .cameras import folder_camera

    return _camera_flags_given(args) or folder_camera(data_dir) is not None


def _camera_choice(args: argparse.Namespace, data_dir: Path | None, first: FrameRef | None, base=None):
    """The camera and geometry the flags, the data folder and its frames (``first``,
    the folder's first frame) say."""
    from .cameras import float_depth_in_mm, parse_depth_noise, resolve_camera
    from .dataset import image_size

    focal = args.focal
    overrides = {
        "fx": args.fx if args.fx is not None else focal,
        "fy": args.fy if args.fy is not None else focal,
        "cx": args.cx,
        "cy": args.cy,
        "baseline_mm": args.baseline,
        "depth_scale_mm": args.depth_scale,
        "min_depth_mm": args.min_depth_mm,
        "max_depth_mm": args.max_depth_mm,
        "noise": parse_depth_noise(args.depth_noise) if args.depth_noise else None,
        "mounted_roll": args.mounted_roll,
    }
    size = image_size(first.rgb) if first is not None else None
    choice = resolve_camera(data_dir, camera_arg=args.camera, overrides=overrides,
                            crop=tuple(args.crop) if args.crop else None,
                            proc_size=tuple(args.proc_size) if args.proc_size else None, frame_size=size, base=base)
    if choice.warning:
        print(f"warning: {choice.warning}", file=sys.stderr)
    if first is None or first.depth is None:
        return choice
    chosen = float_depth_in_mm(choice, first.depth)
    if chosen is not choice:
        print(f"note: {first.depth.parent.name}/ holds floating-point depth, which is read in millimetres: the depth unit of "
              f"{choice.camera.depth_scale_mm:g} mm ({choice.source}) does not apply to it")
    return chosen


TRAINING_OPTIONS = {  # TrainConfig field: (help, choices)
    "width": ("channel width multiplier (1.0 = the published network)", None),
    "epochs": ("training epochs (the paper: 400)", None),
    "batch_size": ("frames per SGD step", None),
    "lr": ("base learning rate (the paper: 0.001)", None),
    "lr_schedule": ("constant, or poly decay to 0 over the epochs", get_args(LRSchedule)),
    "class_weighting": ("class weights of the loss against the rare anomaly class", get_args(ClassWeighting)),
    "seed": ("seed of initialisation, frame order and augmentation", None),
    "proxy_epochs": ("mam only: epochs of its colourisation pre-training and of its mix-and-match tuning, each (0: a quarter of --epochs)", None),
}


def _add_training_options(p: argparse.ArgumentParser) -> None:
    """The options of ``TrainConfig`` and ``DataConfig``, with their defaults (shared by ``train`` and ``experiment``)."""
    g = p.add_argument_group("training (defaults: the paper's settings)")
    cfg, data = TrainConfig(), DataConfig()
    for name, (text, choices) in TRAINING_OPTIONS.items():
        default = getattr(cfg, name)
        g.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default, choices=choices, help=f"{text} (%(default)s)")
    g.add_argument("--size", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help=f"network input height and width (default {data.size[0]} {data.size[1]}; {data.size[1]} {data.size[0]} "
                        "where the frames, turned upright, are taller than wide: a camera on its side)")
    g.add_argument("--depth-input", default=data.depth_input, choices=get_args(DepthInput), help="the depth channel the network sees (%(default)s)")
    g.add_argument("--no-augment", dest="augment", action="store_false", default=data.augment, help="no flips, crops or colour jitter")
    g.add_argument("--bf16", action="store_true", default=cfg.bf16, help="bfloat16 autocast (GPUs, CPUs with AMX-BF16 or AVX512-BF16; emulated and slower than fp32 elsewhere)")
    g.add_argument("--channels-last", action="store_true", default=cfg.channels_last, help="channels-last memory format (faster with --bf16 on CPUs)")


def _input_size(args: argparse.Namespace, labels: Path | None) -> tuple[int, int]:
    """``--size``, else :class:`~drivable.nets.config.DataConfig`'s, turned to the
    shape of the training camera's frames once upright (taller than wide for a
    camera on its side: the network then sees them without squeezing them across)."""
    from .cameras import labels_camera
    from .dataset import DatasetError

    if args.size is not None:
        return tuple(args.size)
    h, w = DataConfig.size
    try:
        choice = labels_camera(args.data_dir, labels)
    except (DatasetError, OSError, ValueError):
        return h, w
    up_h, up_w = choice.geometry.turned(choice.camera.mounted_roll).proc_shape
    return (w, h) if up_h > up_w else (h, w)


def _train_config(args: argparse.Namespace, model: str = TrainConfig.model, labels: Path | None = None) -> TrainConfig:
    return TrainConfig(
        model=model,
        width=args.width,
        data=DataConfig(size=_input_size(args, labels), depth_input=args.depth_input, augment=args.augment),
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        lr_schedule=args.lr_schedule,
        class_weighting=args.class_weighting,
        seed=args.seed,
        bf16=args.bf16,
        channels_last=args.channels_last,
        proxy_epochs=args.proxy_epochs,
    )


def _parser_label(sub) -> None:
    p = _command(sub, "label", help="label a GMRPD-layout folder or a ROS bag with the self-supervised label generator")
    p.add_argument("data_dir", type=Path, help="folder with rgb/ and depth_u16/ (GMRPD layout; or color/, depth/ as TUM RGB-D and Open3D record; depth as PNG, TIFF or .npy), or a ROS 1 / ROS 2 bag")
    p.add_argument("--out", type=Path, required=True, help="output folder (label/, and vis/ + stages/ with --vis)")
    p.add_argument("--mode", choices=sorted(MODES), default="default", help="label generator preset (%(default)s)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (%(default)s)")
    _add_tracking_flag(p)
    p.add_argument("--vis", action="store_true", help="also write overlays (vis/) and a figure of the stages (stages/)")
    p.add_argument("--full-size", action="store_true", help="also write labels mapped back to the full frame (label_full/)")
    p.add_argument("--split", choices=["train", "val", "test"], default=None, help="label only the frames of this split list")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_camera_flags(p)
    _add_bag_flags(p)


def _parser_baseline(sub) -> None:
    p = _command(sub, "baseline", help="label frames with one of the paper's baselines: EVD (drivable area from an enhanced "
                                        "v-disparity map, Table II) or NLPR (RGB-D salient objects as road anomalies, Table III)")
    p.add_argument("method", choices=["evd", "nlpr"], help="evd: drivable (1) or unknown (0); nlpr: anomaly (2) or unknown (0)")
    p.add_argument("data_dir", type=Path, help="folder with rgb/ and depth_u16/ (GMRPD layout; or color/, depth/ as TUM RGB-D and Open3D record; depth as PNG, TIFF or .npy), or a ROS 1 / ROS 2 bag")
    p.add_argument("--out", type=Path, required=True, help="output folder (label/ as 'drivable label' writes it; vis/ with --vis)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (%(default)s)")
    p.add_argument("--vis", action="store_true", help="also write overlays (vis/)")
    p.add_argument("--full-size", action="store_true", help="also write labels mapped back to the full frame (label_full/)")
    p.add_argument("--split", choices=["train", "val", "test"], default=None, help="label only the frames of this split list")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(mode="default", ground_tracking=None, depth_smoothing=None)
    _add_camera_flags(p)
    _add_bag_flags(p)


def _add_bag_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("recordings (ROS 1 .bag, ROS 2 bag folders)")
    g.add_argument("--every", type=int, default=1, help="keep every N-th colour-depth pair")
    g.add_argument("--start", type=float, default=None, metavar="S", help="seconds into the bag to start at")
    g.add_argument("--end", type=float, default=None, metavar="S", help="seconds into the bag to stop at")
    g.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    g.add_argument("--rgb-topic", default=None, help="colour topic (default: realsense-ros' and other drivers' names)")
    g.add_argument("--depth-topic", default=None, help="depth topic (default: as --rgb-topic); one in the depth camera's own frame is "
                   "registered to colour from its camera_info and the bag's /tf_static")
    g.add_argument("--info-topic", default=None, help="the colour camera's camera_info (default: next to the colour topic)")
    g.add_argument("--depth-as-recorded", action="store_true",
                   help="take the depth topic as registered to colour even where its frame_id is another (a driver that registers "
                        "but keeps the depth camera's frame name); lens distortion is still undone")
    g.add_argument("--tolerance-ms", type=float, default=20.0, help="largest colour-depth stamp difference of a pair")


def _add_tracking_flag(p) -> None:
    p.add_argument("--ground-tracking", type=float, nargs="?", const=0.0, default=None, metavar="WEIGHT",
                   help="the frames are one stream (in order): a frame whose ground is missing or moved more than a camera "
                        "moves in one frame keeps the previous frames' ground, and WEIGHT (0-0.9) blends the previous "
                        "ground into each frame's (default mode; alone: 0, no blending; default: off, every frame on its own)")
    p.add_argument("--depth-smoothing", type=float, nargs="?", const=0.4, default=None, metavar="ALPHA",
                   help="the frames are one stream (in order): each pixel's disparity is blended with the previous frames' "
                        "where it changed by less than 1.5 times the camera's depth error, ALPHA (0-1] being the new frame's "
                        "share (the RealSense SDK's temporal filter; alone: 0.4; default: off)")


def _camera_source(path, stream) -> str:
    """Where a bag's camera came from: its camera_info topic, or a RealSense recording's stream info."""
    return f"{path}:{stream.info_topic}" if stream.info_topic else f"{path} (the recording's stream info)"


def _bag_camera_choice(args: argparse.Namespace, stream):
    """A bag's camera (its camera_info, or the flags where it has none) and geometry."""
    bag_camera = stream.camera()
    if bag_camera is None and args.camera is None and args.fx is None and args.focal is None:
        raise UsageError(f"{args.data_dir}: no camera_info topic next to {stream.rgb_topic}; give --info-topic, --camera FILE|PRESET or --fx")
    base = (bag_camera, _camera_source(args.data_dir, stream)) if bag_camera is not None else None
    return _camera_choice(args, None, None, base=base)


def _open_bag(args: argparse.Namespace):
    from .streams import open_bag

    return open_bag(args.data_dir, rgb_topic=args.rgb_topic, depth_topic=args.depth_topic, info_topic=args.info_topic,
                    tolerance_ms=args.tolerance_ms, register_depth=not args.depth_as_recorded)


def _parser_extract(sub) -> None:
    p = _command(sub, "extract", help="write a ROS 1 / ROS 2 bag's colour and registered depth as a GMRPD-layout folder")
    p.add_argument("data_dir", metavar="source", type=Path,
                   help="a ROS 1 .bag, a ROS 2 bag folder (sqlite3 or mcap), or a RealSense SDK / Viewer recording (.bag, .db3: depth aligned here)")
    p.add_argument("--out", type=Path, required=True, help="output folder: rgb/, depth_u16/, camera.json, timestamps.csv")
    _add_bag_flags(p)
    p.add_argument("--camera", default=None, metavar="FILE|PRESET", help="the camera, where the bag has no camera_info")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _parser_info(sub) -> None:
    p = _command(sub, "info", help="what drivable sees in a folder or a bag before labelling it: layout, pairing, topics, "
                                   "camera, and the first frame's depth and ground")
    p.add_argument("data_dir", metavar="source", type=Path, help="a data folder (GMRPD, TUM RGB-D, Open3D layouts) or a ROS 1 / ROS 2 bag")
    _add_camera_flags(p)
    _add_bag_flags(p)


def _parser_run(sub) -> None:
    p = _command(sub, "run", help="online segmentation of a recording: the label generator or a network, with fps and latency")
    p.add_argument("data_dir", metavar="source", type=Path,
                   help="a ROS 1 / ROS 2 bag (RealSense SDK recordings too), a GMRPD-layout folder, or a live camera: "
                        "realsense[:SERIAL][@WIDTHxHEIGHT][@FPS] (pyrealsense2), or ros2[:/NAMESPACE], a running ROS 2 "
                        "driver's topics (rclpy; results published on /drivable/label, /drivable/overlay, /drivable/anomalies)")
    p.add_argument("--engine", default="sslg", help="'sslg' (the label generator), a checkpoint .pt, or an exported .onnx (onnxruntime only)")
    p.add_argument("--mode", choices=sorted(MODES), default="default", help="label generator preset of --engine sslg")
    _add_tracking_flag(p)
    p.add_argument("--out", type=Path, default=None, help="write each result (label/NAME.png and its record) here")
    p.add_argument("--out-bag", type=Path, default=None, metavar="BAG",
                   help="also write a ROS 2 bag of /drivable/label, /drivable/overlay and /drivable/anomalies, stamped like the frames")
    p.add_argument("--realtime", action="store_true", help="pace frames at their recorded stamps; drop late frames instead of queueing")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no status line")
    _add_camera_flags(p, "a bag's camera_info or the folder's camera.json; for a network, else its own")
    _add_bag_flags(p)


def _parser_synth_demo(sub) -> None:
    from .demo import DemoSettings
    from .synth import SynthConfig
    from .synth.sequence import Motion
    from .synth.scene import MOUNTS

    p = _command(sub, "synth", help="render synthetic RGB-D frames with exact labels (GMRPD layout)")
    p.add_argument("--n", type=int, required=True, help="number of frames")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="dataset seed; the same seed gives identical files (%(default)s)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (%(default)s)")
    p.add_argument("--render-scale", type=int, default=SynthConfig.render_scale, choices=[1, 2],
                   help="ray cast every pixel (1) or every 2x2 block (2: faster) (default: 2 for frames 1000 pixels wide or more)")
    g = p.add_argument_group("camera and mounting (default: GMRPD's D415 as on its wheelchair)")
    g.add_argument("--camera", "--preset", dest="camera", default=None, metavar="FILE|PRESET",
                   help=f"a ROS camera_info YAML, a camera.json, or a preset: {', '.join(CAMERAS)}")
    g.add_argument("--mount", default="gmrpd", choices=list(MOUNTS), help="camera height and pitch ranges (%(default)s)")
    g.add_argument("--height", type=float, nargs=2, default=None, metavar=("LO", "HI"), help="camera height range in metres")
    g.add_argument("--pitch", type=float, nargs=2, default=None, metavar=("LO", "HI"), help="downward pitch range in degrees")
    g.add_argument("--roll", type=float, nargs=2, default=None, metavar=("LO", "HI"), help="roll range in degrees")
    g.add_argument("--upside-down", action="store_true",
                   help="the camera mounted upside down (its roll range turned by 180 deg; recorded in camera.json)")
    g.add_argument("--mounted-roll", type=_mounted_roll, default=None, metavar="DEG",
                   help="the camera mounted rolled by a quarter turn, clockwise seen from behind it: 90 on its right "
                        "side, 180 upside down, 270 (-90) on its left side (recorded in camera.json)")
    g.add_argument("--boundaries", action="store_true",
                   help="add hedges, bushes, skirting boards, door frames and glossy floors (what bounds a walkway)")
    g.add_argument("--markings", action="store_true",
                   help="add paint on the walkway: lane lines, tactile paving strips, crossing bands (drivable, no anomaly)")
    g = p.add_argument_group("sequences (a camera driving through one scene, with exact labels and poses)")
    g.add_argument("--sequence", action="store_true", help="render --n frames of one drive instead of --n scenes")
    motion = Motion()
    g.add_argument("--speed", type=float, default=motion.speed_m_s, help="driving speed in m/s (%(default)s)")
    g.add_argument("--fps", type=float, default=motion.fps, help="frame rate (%(default)s)")
    g.add_argument("--wobble", type=float, nargs=3, default=(motion.pitch_deg, motion.roll_deg, 1000 * motion.height_m),
                   metavar=("PITCH", "ROLL", "HEIGHT"),
                   help="amplitude of the camera's rocking: pitch and roll in degrees, height in mm (%(default)s)")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar")

    p = _command(sub, "demo", help="the built-in demo: synthesise, label, evaluate, report (no dataset needed)")
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="output folder (%(default)s)")
    demo = DemoSettings()
    p.add_argument("--n", type=int, default=demo.n, help="synthetic frames (%(default)s)")
    p.add_argument("--seed", type=int, default=demo.seed, help="seed of the synthetic frames (%(default)s)")
    p.add_argument("--workers", type=int, default=demo.workers, help="worker processes (%(default)s)")
    p.add_argument("--real", type=Path, default=None, help="also label and score a GMRPD folder with hand labels (default: the example frames in ../shared/data when present)")
    p.add_argument("--no-real", action="store_true", help="do not look for the real example frames")
    p.add_argument("--train-epochs", type=int, default=demo.train_epochs, help="epochs of the small network (0: no network; %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _parser_nets(sub) -> None:
    p = _command(sub, "train", help="train a segmentation network on self-supervised or manual labels")
    p.add_argument("data_dir", type=Path, help="GMRPD-layout folder (train.txt / val.txt pick the splits when present)")
    p.add_argument("--labels", default="manual", help="'manual' (DATA_DIR/label) or a 'drivable label' output folder (default: %(default)s)")
    p.add_argument("--val-labels", default=None, help="labels to choose the best epoch with (default: the same as --labels)")
    p.add_argument("--out", type=Path, required=True, help="run folder: last.pt, best.pt, log.csv")
    p.add_argument("--model", default=TrainConfig.model, help="fusenet, rtfnet50, rtfnet152, dacnn, segnet, fastrgbd, mam (%(default)s)")
    p.add_argument("--init-weights", type=Path, default=None, help="start from the matching tensors of a local weights file (nothing is downloaded)")
    _add_training_options(p)
    p.add_argument("--resume", action="store_true", help="continue the run in OUT from its last.pt (same settings; --epochs may grow)")
    p.add_argument("--overwrite", action="store_true", help="start the run in OUT over")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = _command(sub, "predict", help="label frames with a trained network (same format as 'drivable label')")
    p.add_argument("data_dir", type=Path, help="a GMRPD-layout folder, or a ROS 1 / ROS 2 bag")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--vis", action="store_true", help="also write overlays (vis/)")
    p.add_argument("--split", choices=["train", "val", "test"], default=None, help="predict only the frames of this split list")
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_camera_flags(p, "the data folder's camera.json / camera.yaml (a bag's camera_info), else the checkpoint's camera")
    _add_bag_flags(p)

    p = _command(sub, "experiment", help="the paper's Tables I-III and Figs. 5-7: networks trained on SSLG and on manual labels, "
                                          "the label generator and the baselines, scored against the hand labels")
    p.add_argument("data_dir", type=Path, help="GMRPD-layout folder with hand labels (train/val/test lists, or split 60/20/20)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--models", default="fusenet,rtfnet50,dacnn,segnet",
                   help="comma-separated NAME or NAME:WIDTH (a width of its own, else --width) (%(default)s)")
    p.add_argument("--labels", default="sslg,manual",
                   help="comma-separated label sources: manual, sslg (the --sslg-mode labels), sslg-MODE (%(default)s)")
    p.add_argument("--sslg-mode", default="default", choices=sorted(MODES), help="label generator preset of 'sslg' (%(default)s)")
    p.add_argument("--baselines", default="", help="comma-separated baselines to add as rows: evd, nlpr (Tables II-III), mam (Table I, trained on the SSLG labels) (none)")
    p.add_argument("--resume", action="store_true", help="continue the experiment in OUT: interrupted trainings go on, finished ones are kept")
    p.add_argument("--overwrite", action="store_true", help="redo the experiment in OUT from the start")
    _add_training_options(p)
    p.add_argument("--workers", type=int, default=1, help="processes for the label generator")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = _command(sub, "export", help="export a checkpoint to ONNX and check it against PyTorch")
    p.add_argument("checkpoint", type=Path, help="a checkpoint of 'drivable train' (best.pt, last.pt)")
    p.add_argument("onnx", type=Path, help="the ONNX file to write")
    p.add_argument("--tolerance", type=float, default=EXPORT_TOLERANCE,
                   help="largest accepted onnxruntime-PyTorch difference of the logits, relative to the largest logit")
    p.add_argument("--overwrite", action="store_true", help="replace an ONNX file drivable exported earlier")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drivable",
        description="Self-supervised drivable-area and road-anomaly labels from RGB-D frames.",
        epilog=__doc__.split("\n\n", 1)[1].split("``drivable COMMAND")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"drivable {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _parser_label(sub)
    _parser_baseline(sub)
    _parser_extract(sub)
    _parser_run(sub)
    _parser_info(sub)
    _parser_synth_demo(sub)
    _parser_nets(sub)
    p = _command(sub, "evaluate", help="score predicted labels against hand labels (Table I)")
    p.add_argument("pred_dir", type=Path, help="folder of predicted label PNGs (or an output folder holding label/)")
    p.add_argument("gt_dir", type=Path, help="folder of ground-truth label PNGs (or a dataset folder holding label/)")
    p.add_argument("--json", type=Path, default=None, help="also write the scores as JSON")
    p.add_argument("--name", default=None, help="row name in the table (default: the prediction folder's name)")
    p.add_argument("--split", choices=["train", "val", "test"], default=None,
                   help="score only the frames of this split list of the ground truth's dataset folder")
    p.add_argument("--ignore-index", type=int, default=None, metavar="VALUE",
                   help="ground-truth pixels of this value are left out (e.g. 255)")
    p.add_argument("--inside-drivable-gt", action="store_true",
                   help="the paper's protocol for road-blind anomaly detectors (Table III): predicted anomalies where "
                        "the hand label is unknown are removed before scoring")
    return parser


def _pair(values: list[float] | None) -> tuple[float, float] | None:
    if values is None:
        return None
    lo, hi = float(values[0]), float(values[1])
    if lo > hi:
        raise UsageError(f"a range is LO HI with LO <= HI, got {lo} {hi}")
    return lo, hi


def _at_least_one(**values: float) -> None:
    for name, v in values.items():
        if v < 1:
            raise UsageError(f"--{name} must be at least 1")


def _note_invalid_bands(ref, choice) -> None:
    """``drivable info``'s note on the first frame's invalid depth bands and a crop
    without them (nothing where the frame cannot be read: the batch reports it)."""
    from .dataset import DatasetError, read_frame
    from .info import band_note

    try:
        rgb, depth = read_frame(ref)
    except (DatasetError, OSError):
        return
    depth = choice.camera.depth_to_mm(depth)
    if depth.shape == rgb.shape[:2] == choice.geometry.full_shape:
        for line in band_note(choice.camera.valid_depth(depth), choice.camera, choice.geometry):
            print(line.strip())


NOISE_SAMPLE_EVERY = 10
"""Where only a bag's first frames are labelled (``--max-frames``), its depth is
measured on every 10th of them (a third of a second apart at 30 fps), not on five
nearly equal ones; else on frames spread over the whole recording."""


def _measures(args: argparse.Namespace, choice) -> bool:
    """Whether :func:`_calibrated` measures ``choice``'s camera: default mode's label
    generator, a camera known by its intrinsics alone, and its error law or its
    range not given by a flag."""
    from .noise import noise_unknown

    return getattr(args, "method", "sslg") == "sslg" and getattr(args, "mode", None) == "default" and noise_unknown(choice.camera) \
        and (args.depth_noise is None or args.max_depth_mm is None)


def _calibrated(args: argparse.Namespace, choice, sample):
    """The camera with the depth error and range its frames show where only its
    intrinsics are known and default mode labels them (:mod:`drivable.noise`), each
    unless its flag gives it; ``sample()``: the ``(rgb, depth_mm)`` frames to measure
    on (:func:`_label_sample`, or a live camera's first frames), read only where it is
    measured (a camera with an error law of its own, a preset or a camera file, keeps
    it: :func:`_warn_implausible`)."""
    from .noise import calibrated_camera

    if not _measures(args, choice):
        return choice
    error_law, depth_range = args.depth_noise is None, args.max_depth_mm is None
    camera, found = calibrated_camera(choice.camera, sample(), choice.geometry, error_law=error_law, depth_range=depth_range)
    if found.range_mm is not None:
        print(f"depth range measured: the frames looked at hold no depth beyond {found.range_mm / 1000:.2f} m, nearer than a "
              f"camera known by its intrinsics alone is trusted out to, and {found.unmeasured_beyond:.0%} of the ground in view "
              f"beyond has none: taken as its range, --max-depth-mm {found.range_mm:g} (--max-depth-mm gives another)")
    elif found.unmeasured_beyond is not None:
        print(f"depth range: the frames looked at hold no depth beyond {found.farthest_mm / 1000:.2f} m, but what stands on the "
              f"ground beyond was measured ({1 - found.unmeasured_beyond:.0%} of it: the scene ends there, not the camera's "
              "range); the range is kept (--max-depth-mm gives the camera's)")
    measured = found.noise
    if error_law and measured is None:
        print("depth noise: too little drivable ground in the frames looked at to measure it; the generic error law of a "
              "camera known by its intrinsics alone is kept (--depth-noise gives the camera's)")
    elif error_law:
        said = (f"depth noise measured on the ground of {measured.frames} frame{'s' if measured.frames > 1 else ''}: "
                f"{measured.measured_mm:.1f} mm at 1 m, {measured.ratio:.1f}x the generic law of a camera known by its intrinsics "
                f"alone ({measured.law_mm:.1f} mm)")
        if found.law_mm is None:
            print(said + "; that law is kept (--depth-noise gives the camera's)")
        else:
            print(said + f"; measured again with the law it gave: {found.law_mm:g} mm. Labelling with --depth-noise "
                         f"quadratic:{found.law_mm:g} (--depth-noise or the camera's preset, --camera, choose another)")
    if camera is choice.camera:
        return choice
    return replace(choice, camera=camera, source=choice.source + ", its depth measured on its frames")


def _warn_implausible(args: argparse.Namespace, choice, sample) -> None:
    """Label ``sample()`` once with the camera taken and warn where what its frames
    show contradicts it (nothing is changed):

    - most depth outside the camera's range, or the camera found over
      :data:`~drivable.info.HIGHEST_MOUNT_M` above the ground or under the anomaly
      height: wrong depth units show so (a camera several times too high or too low);
    - where default mode labels with the camera's own error law (a preset, a camera
      file; not one ``--depth-noise`` gives): a depth noise on the ground
      :data:`~drivable.noise.NOISIER_THAN_LAW` times that law or more (the camera may
      not be the one taken; its far ground's noise would become anomalies)."""
    import numpy as np

    from .info import HIGHEST_MOUNT_M
    from .labels import ANOMALY_HEIGHT_MM
    from .noise import labelled_frames, noise_of, noise_unknown

    if getattr(args, "method", "sslg") != "sslg":
        return
    frames = list(sample())
    valid = [float(choice.camera.valid_depth(depth).mean()) for _, depth in frames]
    if valid and float(np.median(valid)) < 0.2:
        print(f"warning: most depth of the {len(valid)} frames looked at lies outside the camera's range "
              f"({choice.camera.min_depth_mm / 1000:g}-{choice.camera.max_depth_mm / 1000:g} m; {float(np.median(valid)):.0%} in it, "
              f"median): are the depth units right (--depth-scale MM_PER_UNIT; now {choice.camera.depth_scale_mm:g} mm a unit)?")
    results = labelled_frames(frames, choice.camera, choice.geometry)
    heights = [r.camera_pose["height_m"] for r in results if np.isfinite(r.camera_pose.get("height_m", np.nan))]
    height = float(np.median(heights)) if heights else None
    if height is not None and not ANOMALY_HEIGHT_MM / 1000 <= height <= HIGHEST_MOUNT_M:
        print(f"warning: on the {len(heights)} frames looked at the camera is found {height:.2f} m above the ground (median), "
              f"{'over' if height > HIGHEST_MOUNT_M else 'under'} {HIGHEST_MOUNT_M if height > HIGHEST_MOUNT_M else ANOMALY_HEIGHT_MM / 1000:g} m: "
              f"are the depth units right (--depth-scale MM_PER_UNIT; now {choice.camera.depth_scale_mm:g} mm a unit)?")
        return
    if getattr(args, "mode", None) != "default" or args.depth_noise is not None or noise_unknown(choice.camera):
        return
    measured = noise_of(results, choice.camera, choice.geometry)
    if measured is not None and measured.noisier:
        print(f"warning: the depth noise measured on the ground of {measured.frames} frame{'s' if measured.frames > 1 else ''}, "
              f"{measured.measured_mm:.1f} mm at 1 m, is {measured.ratio:.1f}x the error law of camera {choice.camera.name} "
              f"({measured.law_mm:.1f} mm): if the camera is another, or its depth noisier, give --camera or --depth-noise "
              f"quadratic:{measured.measured_mm:.1f} (far ground's noise would be taken for anomalies)")


def _once(sample):
    """``sample`` (a callable giving frames), read at its first call and kept for the next."""
    kept: list = []

    def frames():
        if not kept:
            kept.append(list(sample()))
        return kept[0]

    return frames


def _orientation_given(args: argparse.Namespace) -> bool:
    """Whether ``--upside-down``, ``--upright``, ``--mounted-roll`` or the camera file says how the camera is mounted."""
    from .cameras import orientation_recorded

    return args.mounted_roll is not None or orientation_recorded(args.data_dir, args.camera)


def _oriented(args: argparse.Namespace, choice, sample):
    """``choice`` with its camera turned where its frames (``sample()``) show their
    ground turned, by 180 deg or a quarter (:func:`~drivable.orientation.judge_orientation`),
    unless a flag or its camera file says how it is mounted."""
    from .orientation import judge_orientation

    if _orientation_given(args):
        return choice
    return _judged(judge_orientation(sample(), choice.camera, choice.geometry), choice)


def _judged(vote, choice):
    """``choice`` turned where ``vote`` (an :class:`~drivable.orientation.OrientationVote`)
    says so; said either way."""
    from .orientation import orientation_flag, turn_words, turned_camera

    def seen(turn: int) -> str:
        n = vote.only.get(turn, 0)
        text = f"{n} of the {vote.frames} frames looked at show{'s' if n == 1 else ''} their ground turned by {turn} deg"
        if vote.shown < vote.frames:
            none = vote.frames - vote.shown
            text += f" ({none} show{'s' if none == 1 else ''} none any way)"
        return text

    taken = choice.camera.mounted_roll
    if vote.other_way_up:
        roll = (taken + vote.turn) % 360
        print(f"orientation: {seen(vote.turn)}: the camera is taken as mounted {turn_words(roll)} "
              f"({ORIENTATION_FLAGS} says how it is mounted)")
        return replace(choice, camera=turned_camera(choice.camera, vote.turn),
                       source=f"{choice.source}, mounted {turn_words(roll)} as its frames show")
    if vote.turned:
        turn = vote.leading_turn
        roll = (taken + turn) % 360
        print(f"warning: {seen(turn)}, {vote.as_taken} as taken: if the camera is mounted {turn_words(roll)}, label with "
              f"{orientation_flag(roll)}")
    return choice


def _label_sample(args: argparse.Namespace, camera, refs=None):
    """The frames :func:`_oriented` and :func:`_calibrated` judge a folder's (``refs``)
    or a bag's camera on: spread over the folder or over the recording (its start is
    often the robot's room), or, where only a bag's first frames are labelled (or a
    bag without its index, which would be read whole for each), every 10th of those."""
    from .noise import SAMPLE_FRAMES, folder_sample

    if refs is not None:
        return lambda: folder_sample(refs, camera, SAMPLE_FRAMES)

    def bag_sample():
        stream = _open_bag(args)
        if getattr(args, "max_frames", None) is None and not stream.recovered:  # (a bag without its index is read whole to seek)
            frames = stream.spread(SAMPLE_FRAMES, start_s=args.start, end_s=args.end)
        else:
            frames = stream.selected(every=args.every * NOISE_SAMPLE_EVERY, start_s=args.start, end_s=args.end, max_frames=SAMPLE_FRAMES)
        return ((f.rgb, f.depth_mm) for f in frames)

    return bag_sample


def _measured_live(args: argparse.Namespace, choice, engine, make_engine, on_camera):
    """``run``'s engine for a live camera where nothing says how it is mounted, or
    known by its intrinsics alone: it is judged and its depth measured on its first
    frames while they are labelled (no frame waits for it).

    - Which way up (:func:`_judged_live`): its first
      :data:`~drivable.orientation.LIVE_JUDGED_FRAMES` are labelled as taken and turned
      and each given the label of the way that shows its ground; the vote on them
      (the rule of :func:`_oriented`) decides the engine of the frames after.
    - Its depth: every 10th of its first frames is kept; once five are, its depth is
      measured on them (:func:`_calibrated`), and from that frame on ``engine``
      gives way to ``make_engine(camera)`` with the camera found.

    ``on_camera(camera)`` is told of every camera found."""
    from .noise import SAMPLE_FRAMES

    state: dict = {"engine": engine, "choice": choice, "kept": [] if _measures(args, choice) else None, "seen": 0}

    def found(new_choice, new_engine):
        state["choice"], state["engine"] = new_choice, new_engine
        on_camera(new_choice.camera)

    state["judge"] = None if _orientation_given(args) else _judged_live(choice, engine, make_engine, found)

    def measuring(rgb, depth):
        kept, state["seen"] = state["kept"], state["seen"] + 1
        if kept is not None and (state["seen"] - 1) % NOISE_SAMPLE_EVERY == 0:
            kept.append((rgb, choice.camera.depth_to_mm(depth)))
        full = kept is not None and len(kept) == SAMPLE_FRAMES
        if state["judge"] is not None:  # (judged by the time the depth is measured: at the latest on this frame)
            out, done = state["judge"](rgb, depth, last=full)
            state["judge"] = None if done else state["judge"]
        else:
            out = state["engine"](rgb, depth)
        if full:
            state["kept"] = None
            measured = _calibrated(args, state["choice"], lambda: kept)
            if measured is not state["choice"]:
                found(measured, make_engine(measured.camera))
        return out

    return measuring


def _judged_live(choice, engine, make_engine, found):
    """A live camera's judge of how it is mounted: a function of each of its first
    frames that labels it as taken and turned (:func:`~drivable.orientation.judge_frame`
    on the engines' summaries) and returns the label of the way that shows its
    ground, and whether the judging is done.  At the
    :data:`~drivable.orientation.LIVE_JUDGED_FRAMES`-th frame (or the one called
    ``last``: the depth is measured next, with the camera judged) the vote on them
    (the rule of :func:`_oriented`) is taken; where it says the camera is turned,
    ``found(choice, engine)`` is told, with the turned engine, which goes on with
    the ground it tracked over those frames."""
    from .orientation import LIVE_JUDGED_FRAMES, OrientationVote, judge_frame, turned_camera

    engines, votes = {0: engine}, [OrientationVote()]

    def engine_at(turn: int):
        if turn not in engines:
            engines[turn] = make_engine(turned_camera(choice.camera, turn))
        return engines[turn]

    def judging(rgb, depth, last: bool = False):
        judgement = judge_frame(lambda t: engine_at(t)(rgb, depth), choice.camera, summary=lambda out: out[1])
        votes[0] = vote = votes[0].counted(judgement)
        done = last or vote.frames >= LIVE_JUDGED_FRAMES
        if done:
            decided = _judged(vote, choice)
            if decided is not choice:
                found(decided, engine_at(vote.turn))
        return judgement.results[judgement.best], done

    return judging


def _cmd_label(args: argparse.Namespace) -> int:
    from .dataset import list_frames
    from .labelling import LabelJob, label_dataset, label_stream
    from .outputs import check_output_dir
    from .streams import is_bag

    _at_least_one(workers=args.workers)
    check_output_dir(args.out, [args.data_dir])  # (before the frames are sampled: a mistyped --out is named at once)
    stream = _open_bag(args) if is_bag(args.data_dir) else None
    if stream is not None:
        choice = _bag_camera_choice(args, stream)
    else:
        refs = list_frames(args.data_dir, args.split)
        choice = _camera_choice(args, args.data_dir, refs[0])
    g = choice.geometry
    print(f"camera: {choice.camera.name} ({choice.source}); processing {g.crop_shape[1]}x{g.crop_shape[0]} "
          f"of {g.full_width}x{g.full_height} at {g.proc_width}x{g.proc_height}")
    sample = _once(_label_sample(args, choice.camera, None if stream is not None else refs))
    choice = _calibrated(args, _oriented(args, choice, sample), sample)
    if stream is None:  # (once it is known how the camera is mounted: its bands lie at the ground's side)
        _note_invalid_bands(refs[0], choice)
    _warn_implausible(args, choice, sample)
    job = LabelJob(args.out, args.mode, camera=choice.camera, geometry=g, vis=args.vis, full_size=args.full_size,
                   ground_tracking=args.ground_tracking, depth_smoothing=args.depth_smoothing, method=getattr(args, "method", "sslg"))
    if stream is not None:
        t0 = time.perf_counter()
        outcomes = label_stream(stream, job, every=args.every, start_s=args.start, end_s=args.end, max_frames=args.max_frames,
                                progress=not args.quiet, overwrite=args.overwrite, workers=args.workers)
        return _label_summary(args, outcomes, time.perf_counter() - t0)
    t0 = time.perf_counter()
    outcomes = label_dataset(args.data_dir, job, args.workers, args.split, progress=not args.quiet, overwrite=args.overwrite)
    return _label_summary(args, outcomes, time.perf_counter() - t0)


def _label_summary(args: argparse.Namespace, outcomes: list, elapsed: float) -> int:
    """What ``label`` did, frame problems on stderr; the exit status."""
    failed = [o for o in outcomes if o.failed]
    no_ground = [o for o in outcomes if o.status == "no_ground_line"]
    done = [o for o in outcomes if o.status == "done"]
    for o in no_ground:
        print(f"warning: {o.name}: {o.message}", file=sys.stderr)
    for o in failed:
        print(f"FAILED {o.name}: {o.message}", file=sys.stderr)
    n_new = len(outcomes) - len(done)
    if not n_new:
        print(f"nothing to do: all {len(done)} frames were finished by an earlier run with these settings (--overwrite redoes them)")
        print(f"labels in {args.out / 'label'}")
        return 0
    print(
        f"{n_new} frames in {elapsed:.1f} s ({n_new / max(elapsed, 1e-9):.1f} frames/s, "
        f"{args.workers} worker{'s' if args.workers > 1 else ''}): {n_new - len(failed)} labelled "
        f"({len(no_ground)} without a ground line, labelled all unknown), {len(failed)} failed"
        + (f"; {len(done)} finished by an earlier run were kept (--overwrite redoes them)" if done else "")
    )
    figures = f"{args.out / 'vis'} and {args.out / 'stages'}" if getattr(args, "method", "sslg") == "sslg" else f"{args.out / 'vis'}"
    print(f"labels in {args.out / 'label'}" + (f", figures in {figures}" if args.vis else ""))
    return 1 if failed else 0


def _check_scores_file(path: Path, gt_dir: Path) -> None:
    """``evaluate --json``: a file, not inside the hand labels, and not over a file of someone else's."""
    import json

    from .outputs import refuse_inputs

    if path.is_dir():
        raise UsageError(f"{path}: --json is a folder; give the name of the JSON file to write")
    refuse_inputs(path, [gt_dir])
    if path.exists():
        try:
            ours = set(json.loads(path.read_text(encoding="utf-8"))) >= {"classes", "mean", "frames"}
        except (OSError, ValueError, TypeError):
            ours = False
        if not ours:
            raise UsageError(f"{path}: exists and is not a scores file of 'drivable evaluate'; it is left as it is, choose another name")


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from .metrics import evaluate_folders, format_table, scores_to_json

    if args.json is not None:
        _check_scores_file(args.json, args.gt_dir)
    ev = evaluate_folders(args.pred_dir, args.gt_dir, split=args.split, ignore_index=args.ignore_index,
                          inside_drivable_gt=args.inside_drivable_gt)
    name = args.name or (args.pred_dir.parent.name if args.pred_dir.name == "label" else args.pred_dir.name) or "prediction"
    print(f"{len(ev.frames)} frames, pooled confusion matrix (as Table I), values in %:")
    print(format_table({name: ev.pooled}))
    print()
    print("per frame mIoU: " + ", ".join(f"{k} {100 * v.miou:.1f}" for k, v in ev.frames.items()))
    for p in ev.problems:
        print(f"FAILED {p}", file=sys.stderr)
    if args.json is not None:
        write_json(args.json, scores_to_json(ev.pooled, ev.frames))
        print(f"scores written to {args.json}")
    return 1 if ev.problems else 0


def _cmd_extract(args: argparse.Namespace) -> int:
    from .cameras import resolve_camera
    from .streams import extract_bag

    camera = resolve_camera(None, camera_arg=args.camera).camera if args.camera else None
    t0 = time.perf_counter()
    report = extract_bag(args.data_dir, args.out, every=args.every, start_s=args.start, end_s=args.end, max_frames=args.max_frames,
                         rgb_topic=args.rgb_topic, depth_topic=args.depth_topic, info_topic=args.info_topic,
                         tolerance_ms=args.tolerance_ms, camera=camera, overwrite=args.overwrite, progress=not args.quiet,
                         register_depth=not args.depth_as_recorded)
    st = report.stats
    for problem in st.undecodable:
        print(f"FAILED {problem}", file=sys.stderr)
    print(f"{report.written} frames written in {time.perf_counter() - t0:.1f} s"
          + (f", {report.kept} kept from an earlier run" if report.kept else "")
          + f"; {st.paired} colour-depth pairs, {st.unpaired_rgb} colour and {st.unpaired_depth} depth images without a partner "
          f"within {args.tolerance_ms:g} ms; camera {report.camera.name} {report.camera.width}x{report.camera.height}, fx {report.camera.fx:.1f}")
    print(f"frames in {args.out} (drivable label {args.out} --out LABELS)")
    return 1 if st.undecodable else 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from .cameras import resolve_camera
    from .synth import SynthConfig, generate_dataset
    from .synth.sequence import Motion
    from .synth.scene import ranges_for

    _at_least_one(n=args.n, workers=args.workers)
    choice = resolve_camera(None, camera_arg=args.camera, overrides={"mounted_roll": 180 if args.upside_down else args.mounted_roll})
    ranges = ranges_for(choice.camera, args.mount, height_m=_pair(args.height), pitch_deg=_pair(args.pitch), roll_deg=_pair(args.roll))
    if args.boundaries or args.markings:
        ranges = replace(ranges, boundary_features=args.boundaries, ground_markings=args.markings)
    config = SynthConfig(camera=choice.camera, geometry=choice.geometry, ranges=ranges, render_scale=args.render_scale)
    print(f"camera: {choice.camera.name} ({choice.source}), {choice.camera.width}x{choice.camera.height}; "
          f"height {ranges.height_m[0]}-{ranges.height_m[1]} m, pitch {ranges.pitch_deg[0]}-{ranges.pitch_deg[1]} deg, "
          f"roll {ranges.roll_deg[0]}-{ranges.roll_deg[1]} deg; drivable out to {ranges.label_range_m:.2f} m")
    t0 = time.perf_counter()
    sequence = None
    if args.sequence:
        pitch, roll, height_mm = args.wobble
        sequence = Motion(speed_m_s=args.speed, fps=args.fps, pitch_deg=pitch, roll_deg=roll, height_m=height_mm / 1000.0)
        print(f"one drive of {args.n} frames at {args.speed} m/s, {args.fps:g} fps ({(args.n - 1) * args.speed / args.fps:.2f} m)")
    generate_dataset(args.out, args.n, args.seed, args.workers, config, progress=not args.quiet, overwrite=args.overwrite,
                     sequence=sequence)
    dt = time.perf_counter() - t0
    print(f"{args.n} frames in {dt:.1f} s ({args.n / dt:.1f} frames/s with {args.workers} worker(s)) in {args.out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .dataset import example_data_dir
    from .demo import DemoSettings, run_demo

    _at_least_one(n=args.n, workers=args.workers)
    if args.train_epochs < 0:
        raise UsageError("--train-epochs must be 0 (no network) or more")
    real = None if args.no_real else (args.real or example_data_dir())
    settings = DemoSettings(n=args.n, seed=args.seed, workers=args.workers, train_epochs=args.train_epochs)
    report = run_demo(args.out, settings, real_dir=real, progress=not args.quiet)
    for p in report.problems:
        print(f"FAILED {p}", file=sys.stderr)
    print(f"report: {report.path}")
    return 1 if report.problems else 0


def _cmd_train(args: argparse.Namespace) -> int:
    from .nets.train import train

    cfg = _train_config(args, model=args.model, labels=args.labels)
    result = train(args.data_dir, args.labels, args.out, cfg, val_labels=args.val_labels, resume=args.resume,
                   progress=not args.quiet, init_weights=args.init_weights, overwrite=args.overwrite)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"best validation mIoU {result.best_miou:.4f} at epoch {result.best_epoch}; checkpoints in {args.out}")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from .dataset import list_frames
    from .nets.predict import predict_folder, predict_stream
    from .streams import is_bag

    camera = geometry = stream = None
    if is_bag(args.data_dir):
        stream = _open_bag(args)
        bag_camera = stream.camera()
        if bag_camera is not None or _camera_flags_given(args):
            base = (bag_camera, _camera_source(args.data_dir, stream)) if bag_camera is not None else None
            choice = _camera_choice(args, None, None, base=base)
            camera, geometry = choice.camera, choice.geometry
            print(f"camera: {camera.name} ({choice.source})")
        failed = predict_stream(args.checkpoint, stream, args.out, vis=args.vis, progress=not args.quiet, camera=camera,
                                geometry=geometry, every=args.every, start_s=args.start, end_s=args.end,
                                max_frames=args.max_frames, overwrite=args.overwrite)
    else:
        if _camera_given(args, args.data_dir):
            choice = _camera_choice(args, args.data_dir, list_frames(args.data_dir, args.split)[0])
            camera, geometry = choice.camera, choice.geometry
            print(f"camera: {camera.name} ({choice.source})")
        failed = predict_folder(args.checkpoint, args.data_dir, args.out, args.vis, progress=not args.quiet,
                                camera=camera, geometry=geometry, split=args.split, overwrite=args.overwrite)
    for name, msg in failed:
        print(f"FAILED {name}: {msg}", file=sys.stderr)
    print(f"labels in {args.out / 'label'}; {len(failed)} failed")
    return 1 if failed else 0


def _cmd_experiment(args: argparse.Namespace) -> int:
    from .metrics import format_table
    from .nets.experiment import run_experiment

    rows = run_experiment(args.data_dir, args.out, args.models.split(","), args.labels.split(","), _train_config(args),
                          args.sslg_mode, args.workers, progress=not args.quiet, resume=args.resume, overwrite=args.overwrite,
                          baselines=[b.strip() for b in args.baselines.split(",") if b.strip()])
    print(format_table(rows))
    print(f"Table I (table.txt, results.json), Tables II-III (table2.md, table3.md), Figs. 5-7 and report.md / report.html in {args.out}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .nets.predict import export_onnx

    report = export_onnx(args.checkpoint, args.onnx, overwrite=args.overwrite, tolerance=args.tolerance)
    print(
        f"{args.onnx}: onnxruntime vs PyTorch max |diff| {report['max_abs_diff']:.2e}, "
        f"labels agree on {100 * report['label_agreement']:.2f} % of pixels"
    )
    return 0


def _run_source(args: argparse.Namespace):
    """The frames of ``run``'s source, the camera choice they carry (None: the engine's own), the
    source's own statistics (a bag's, a live camera's; None for a folder), and where results are
    published back (a live ROS 2 source's ``publish``; None)."""
    from .dataset import list_frames, read_frame
    from .streams import RGBDFrame, is_bag

    if _is_live(args.data_dir) and str(args.data_dir).startswith("realsense"):  # a live camera
        from .realsense import open_live_camera

        live = open_live_camera(str(args.data_dir))
        choice = _camera_choice(args, None, None, base=(live.camera(), f"{args.data_dir} (live)"))
        return islice((f for f in live.frames() if f.index % args.every == 0), args.max_frames), choice, live.stats, None
    if _is_live(args.data_dir):  # a running ROS 2 driver's topics
        from .ros2live import RESULT_TOPICS, open_ros2

        live = open_ros2(str(args.data_dir), args.rgb_topic, args.depth_topic, args.info_topic, args.tolerance_ms)
        choice = _camera_choice(args, None, None, base=(live.camera(), f"ros2:{live.info_topic}"))
        registered = f" (the depth camera's own: registered to colour here, by {live.depth_info_topic} and /tf_static)" if live.registers else ""
        print(f"ros2: {live.rgb_topic} and {live.depth_topic}{registered}; camera {choice.camera.name} ({choice.source}); "
              f"results on {', '.join(RESULT_TOPICS)}")
        return islice((f for f in live.frames() if f.index % args.every == 0), args.max_frames), choice, live.stats, live.publish
    if is_bag(args.data_dir):
        stream = _open_bag(args)
        cam = stream.camera()
        choice = _camera_choice(args, None, None, base=(cam, f"{args.data_dir}:{stream.info_topic or stream.rgb_topic}")) if cam or _camera_flags_given(args) else None
        return stream.selected(args.every, args.start, args.end, args.max_frames), choice, stream.stats, None
    refs = list_frames(args.data_dir)
    # (the label generator takes the camera as label does; a network, where none is given, its checkpoint's)
    choice = _camera_choice(args, args.data_dir, refs[0]) if args.engine == "sslg" or _camera_given(args, args.data_dir) else None
    def stamp(k: int, ref) -> int:  # (a folder named by times gives them; else 30 fps)
        return ref.stamp_ns if ref.stamp_ns is not None else int(k * 1e9 / 30)

    frames = (RGBDFrame(k, *read_frame(r), stamp(k, r), stamp(k, r))
              for k, r in enumerate(refs) if r.depth is not None and k % args.every == 0)
    return islice(frames, args.max_frames), choice, None, None


def _is_live(source: Path) -> bool:
    """Whether ``run``'s source is a live camera (``realsense[:SERIAL]``) or a running
    ROS 2 driver's topics (``ros2[:NAMESPACE]``), not a folder or a bag."""
    return str(source).startswith(("realsense", "ros2")) and not source.exists()


def _run_engine(args: argparse.Namespace, choice):
    """The engine ``--engine`` names, and the camera and geometry of its outputs."""
    from .geometry import D415, GMRPD_GEOMETRY
    from .runtime import OnnxEngine, sslg_engine

    camera, geometry = (choice.camera, choice.geometry) if choice is not None else (None, None)
    if args.engine != "sslg" and (args.ground_tracking is not None or args.depth_smoothing is not None):
        raise UsageError("--ground-tracking and --depth-smoothing are the label generator's (--engine sslg); a network labels every frame on its own")
    if args.engine == "sslg":
        camera, geometry = camera or D415, geometry or GMRPD_GEOMETRY
        return sslg_engine(camera, geometry, args.mode, args.ground_tracking, args.depth_smoothing), camera, geometry
    if args.engine.endswith(".onnx"):
        engine = OnnxEngine(args.engine, camera, geometry)
        return engine, engine.camera, engine.geometry
    from .nets.checkpoint import camera_of, geometry_of, load_checkpoint
    from .nets.predict import predict_label

    model, meta = load_checkpoint(args.engine)
    camera, geometry = camera or camera_of(meta), geometry or geometry_of(meta)
    return (lambda rgb, depth: (predict_label(model, meta, rgb, camera.depth_to_mm(depth), camera, geometry), {"model": meta["model"]}),
            camera, geometry)


def _run_bag_output(args: argparse.Namespace, geometry, on_result):
    """``--out-bag``: a results bag, and ``on_result`` extended to write into it."""
    if args.out_bag is None:
        return on_result, None
    from .outputs import refuse_inputs
    from .streams import ResultBag
    from .visualize import overlay

    refuse_inputs(args.out_bag, [args.data_dir])
    bag = ResultBag(args.out_bag)

    def both(frame, label, record, latency):
        if on_result is not None:
            on_result(frame, label, record, latency)
        bag.write(frame.stamp_ns, label, overlay(geometry.area_to_proc(frame.rgb), label), record.get("anomalies", []))

    return both, bag


def _cmd_info(args: argparse.Namespace) -> int:
    from .dataset import list_frames, read_frame
    from .info import bag_lines, camera_lines, first_frame_lines, folder_lines
    from .streams import is_bag

    if is_bag(args.data_dir):
        stream = _open_bag(args)
        lines = bag_lines(args.data_dir, stream)
        choice = _bag_camera_choice(args, stream)
        first = next(iter(stream.selected(max_frames=1)), None)
        name, rgb, depth = (first.name, first.rgb, first.depth_mm) if first is not None else (None, None, None)
    else:
        refs = list_frames(args.data_dir)
        lines = folder_lines(args.data_dir, refs)
        choice = _camera_choice(args, args.data_dir, refs[0])
        ref = next((r for r in refs if r.depth is not None), None)
        name, (rgb, depth) = (ref.name, read_frame(ref)) if ref is not None else (None, (None, None))
        depth = choice.camera.depth_to_mm(depth) if depth is not None else None
    lines += camera_lines(choice)
    ok = rgb is not None
    if ok:
        more, ok = first_frame_lines(name, rgb, depth, choice)
        lines += more
    else:
        lines.append("no frame with colour and depth to look at")
    print("\n".join(lines))
    if ok:  # (what label finds on its five frames: how the camera is mounted, its depth)
        print("label, on five frames spread over the source (as `label` in default mode looks at them first):")
        as_label = argparse.Namespace(**{**vars(args), "mode": "default"})
        sample = _once(_label_sample(as_label, choice.camera, None if is_bag(args.data_dir) else refs))
        said = io.StringIO()
        with contextlib.redirect_stdout(said):
            _warn_implausible(as_label, _calibrated(as_label, _oriented(as_label, choice, sample), sample), sample)
        print("\n".join(f"  {line}" for line in said.getvalue().splitlines()) or "  the camera as taken above, nothing to add")
    return 0 if ok else 1


def _run_published(publish, geometry, on_result):
    """``on_result`` extended to publish each result back on a live ROS 2 source's topics (``publish``: its publisher)."""
    if publish is None:
        return on_result
    from .visualize import overlay

    def both(frame, label, record, latency):
        if on_result is not None:
            on_result(frame, label, record, latency)
        publish(frame.stamp_ns, label, overlay(geometry.area_to_proc(frame.rgb), label), record.get("anomalies", []))

    return both


def _checked_run_inputs(args: argparse.Namespace) -> list:
    """``run``'s inputs (the source, and a checkpoint or model as its engine), with
    ``--out`` checked against them before the source is opened."""
    from .outputs import check_output_dir

    inputs = [args.data_dir] + ([] if args.engine == "sslg" else [args.engine])
    if args.out is not None:
        check_output_dir(args.out, inputs)
    return inputs


def _cmd_run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from .cameras import write_camera_json
    from .dataset import list_frames
    from .outputs import open_output_dir
    from .runtime import run_frames
    from .streams import is_bag

    run_inputs = _checked_run_inputs(args)
    frames, choice, bag_stats, publish = _run_source(args)
    sslg, live = args.engine == "sslg" and choice is not None, _is_live(args.data_dir)
    if sslg and not live:  # (how the camera is mounted, and the depth of one known by its intrinsics alone, as label finds them)
        sample = _once(_label_sample(args, choice.camera, None if is_bag(args.data_dir) else list_frames(args.data_dir)))
        choice = _calibrated(args, _oriented(args, choice, sample), sample)
        _warn_implausible(args, choice, sample)
    engine, camera, geometry = _run_engine(args, choice)
    on_result = None
    if args.out is not None:
        settings = {"source": str(args.data_dir.resolve()), "engine": args.engine, "mode": args.mode, "camera": camera.as_dict(),
                    "geometry": asdict(geometry), "realtime": args.realtime, "every": args.every}
        out = open_output_dir(args.out, "run", settings, inputs=run_inputs, overwrite=args.overwrite).path
        write_camera_json(out, camera, geometry)

        def write_result(frame, label, record, latency):
            write_png(out / "label" / frame.name, label)
            write_json(out / "label" / f"{Path(frame.name).stem}.json",
                       {"name": frame.name, "stamp_ns": frame.stamp_ns, "latency_ms": round(latency, 2), **record})

        on_result = write_result

    if sslg and live and (_measures(args, choice) or not _orientation_given(args)):  # (found on its first frames as they are labelled)
        from .runtime import sslg_engine

        def measured(camera):
            if args.out is not None:
                write_camera_json(out, camera, geometry)

        engine = _measured_live(args, choice, engine, lambda cam: sslg_engine(cam, geometry, args.mode, args.ground_tracking, args.depth_smoothing),
                                measured)
    on_result, bag = _run_bag_output(args, geometry, on_result)
    on_result = _run_published(publish, geometry, on_result)
    status = None if args.quiet else (lambda st: print(f"\r{st.line()}   ", end="", file=sys.stderr, flush=True))
    try:
        stats = run_frames(frames, engine, realtime=args.realtime, on_result=on_result, on_status=status)
    finally:
        if bag is not None:
            bag.close()  # what was done is kept, under its name
    if bag is not None:
        print(f"results bag: {args.out_bag}")
    if status is not None:
        print(file=sys.stderr)
    stats.dropped += getattr(bag_stats, "dropped", 0)  # (a live camera's frames the SDK dropped while we worked)
    problems = (bag_stats.undecodable if bag_stats else []) + stats.failed
    for problem in problems:
        print(f"FAILED {problem}", file=sys.stderr)
    print(f"{stats.processed} frames ({args.engine}{', paced at the recorded rate' if args.realtime else ''}): {stats.line()}"
          + (f"; {len(problems)} failed" if problems else ""))
    return 1 if problems else 0


HANDLERS = {
    "label": _cmd_label,
    "baseline": _cmd_label,
    "extract": _cmd_extract,
    "evaluate": _cmd_evaluate,
    "synth": _cmd_synth,
    "demo": _cmd_demo,
    "train": _cmd_train,
    "predict": _cmd_predict,
    "export": _cmd_export,
    "run": _cmd_run,
    "info": _cmd_info,
    "experiment": _cmd_experiment,
}


def _os_error(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else "a file"
    return f"{where}: {exc.strerror or exc}"


def _quiet_opencv() -> None:
    """No OpenCV log lines (its decoder's complaints about a broken file): drivable
    names every file it cannot read itself.  Worker processes inherit it by the
    environment; a level the user set is kept."""
    if "OPENCV_LOG_LEVEL" in os.environ:
        return
    os.environ["OPENCV_LOG_LEVEL"] = "OFF"
    try:
        import cv2.utils.logging as cv_logging

        cv_logging.setLogLevel(cv_logging.LOG_LEVEL_SILENT)
    except (ImportError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status (see the module's docstring)."""
    args = build_parser().parse_args(argv)
    _quiet_opencv()
    try:
        stop_on_sigterm()
        return HANDLERS[args.command](args)
    except Interrupted as exc:
        print(f"\nstopped: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:
        return _stopped(exc)
    except BrokenPipeError:  # the reader of our output went away (e.g. | head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except ModuleNotFoundError as exc:
        if exc.name not in ("torch", "onnx", "onnxruntime"):
            return _bug(args.command)
        print(f"error: '{args.command}' needs {exc.name}: pip install -e '.[nets]'", file=sys.stderr)
    except (DatasetError, UsageError, ValueError, OutputDiskError) as exc:
        print(f"error: {exc}", file=sys.stderr)
    except OSError as exc:  # permissions, a full disk, a path that is a file...
        print(f"error: {_os_error(exc)}", file=sys.stderr)
    except Exception as exc:
        signal_exc = interruption_of(exc)  # (a signal inside an import, outside any batch)
        return _bug(args.command) if signal_exc is None else _stopped(signal_exc)
    return 2


def _stopped(exc: KeyboardInterrupt) -> int:
    print("\nstopped: nothing is half-written (every output is written whole or not at all); "
          "the same command continues", file=sys.stderr)
    return 128 + int(getattr(exc, "signum", 2))


def _bug(command: str) -> int:
    traceback.print_exc()
    print(f"drivable {__version__}: internal error in '{command}' (a bug in drivable, not a problem of your input); "
          "please report it with the traceback above", file=sys.stderr)
    return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
