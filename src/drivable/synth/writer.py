"""Writing synthetic datasets in the GMRPD layout, in worker processes."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from ..cameras import write_camera_json
from ..dataset import write_bytes, write_json, write_png
from ..outputs import open_output_dir
from ..parallel import run_in_workers
from .render import SynthConfig, render_frame
from .scene import sample_scene
from .sequence import Motion, scene_at, sequence_start

__all__ = ["generate_dataset"]


def _write_frame(args: tuple[int, int, Path, SynthConfig, tuple[int, Motion] | None]) -> str:
    index, seed, out, config, sequence = args
    scene = sample_scene(seed, config.ranges, config.camera, config.frame_geometry)
    if sequence is not None:  # frame `index` of a sequence of n frames from one scene
        n, motion = sequence
        scene = scene_at(sequence_start(scene, n, motion), index, motion)
    frame = render_frame(scene, config)
    name = f"synth{index:05d}.png"
    write_png(out / "rgb" / name, frame["rgb"], rgb=True)
    write_png(out / "depth_u16" / name, frame["depth_mm"])
    write_png(out / "depth_u8" / name, frame["depth_u8"])
    write_png(out / "label" / name, frame["label"])
    write_json(_record_path(out, index), {"name": name, **frame["record"]})  # last: it marks the frame as finished
    return name


def _record_path(out: Path, index: int) -> Path:
    return out / "scene" / f"synth{index:05d}.json"


def generate_dataset(
    out_dir: str | Path,
    n: int,
    seed: int = 0,
    workers: int = 1,
    config: SynthConfig = SynthConfig(),
    progress: bool = True,
    splits: tuple[float, float, float] = (0.7, 0.15, 0.15),
    overwrite: bool = False,
    sequence: Motion | None = None,
) -> list[str]:
    """Render ``n`` frames into ``out_dir`` in the GMRPD layout with split lists.

    Frame ``i`` uses the scene of seed ``seed * 1_000_003 + i``, so a dataset is
    identical for the same seed whatever the number of workers.  With
    ``sequence``, the frames are one drive through the scene of seed ``seed *
    1_000_003`` at the motion's speed and frame rate (:mod:`.sequence`), with a
    ``timestamps.csv`` as ``drivable extract`` writes.  The folder is
    opened with :func:`~drivable.outputs.open_output_dir`: a folder of other
    files (a real dataset) is refused; a re-run with the same settings renders
    only the frames an interrupted run did not finish (``overwrite``: all).
    """
    out = Path(out_dir)
    settings = {"n": n, "seed": seed, "splits": splits, "config": asdict(config)}
    if sequence is not None:
        settings["sequence"] = asdict(sequence)
    opened = open_output_dir(out, "synth", settings, overwrite=overwrite)
    write_camera_json(out, config.camera, config.frame_geometry)
    tasks = [(i, seed * 1_000_003 + (0 if sequence else i), out, config, (n, sequence) if sequence else None)
             for i in range(n) if not (opened.resumed and _record_path(out, i).is_file())]
    run_in_workers(_write_frame, tasks, workers, "synthesising", progress)
    names = [f"synth{i:05d}.png" for i in range(n)]
    if sequence is not None:  # a recording: the frames' stamps, as `extract` writes them
        rows = "".join(f"{name},{round(1e9 * i / sequence.fps)},{round(1e9 * i / sequence.fps)}\n" for i, name in enumerate(names))
        write_bytes(out / "timestamps.csv", ("name,stamp_ns,depth_stamp_ns\n" + rows).encode())
    n_train = int(round(splits[0] * n))
    n_val = int(round(splits[1] * n))
    for split, part in (("train", names[:n_train]), ("val", names[n_train : n_train + n_val]), ("test", names[n_train + n_val :])):
        write_bytes(out / f"{split}.txt", "".join(Path(p).stem + "\n" for p in part).encode())
    return names
