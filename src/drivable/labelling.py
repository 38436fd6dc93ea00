"""Labelling a whole GMRPD-layout folder: worker processes, a progress bar, atomic
outputs, and a per-frame outcome so that one bad frame never stops the batch.

Outputs under ``out_dir``:
``label/NAME.png``   the label (uint8 0/1/2) at the processing size,
``label/NAME.json``  the frame's record (camera pose, anomalies, status),
``label_full/NAME.png``  the label mapped back to the full frame (``full_size``),
``vis/NAME.png``     the label overlaid on the RGB image (``vis``),
``stages/NAME.png``  a figure of every stage, like Fig. 3 (``vis``),
``camera.json`` and ``drivable-run.json`` (the settings: see :mod:`drivable.outputs`).

The JSON record is written last, so it marks a finished frame: a re-run with
the same settings skips the frames that have one.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

from .cameras import write_camera_json
from .dataset import DatasetError, FrameRef, frame_stem, list_frames, read_frame, write_json, write_png
from .outputs import open_output_dir
from .geometry import D415, GMRPD_GEOMETRY, CameraModel, FrameError, FrameGeometry
from .parallel import run_in_workers
from .baselines import BASELINE_PARAMS, BASELINES, label_baseline
from .sslg import SSLGParams, generate_label_in_stream, params_for_mode
from .sslg.tracking import GroundTracker, stream_tracker

__all__ = ["LabelJob", "FrameOutcome", "label_frame", "label_arrays", "label_frames", "label_dataset", "label_stream", "record_path",
           "job_settings"]


@dataclass(frozen=True)
class LabelJob:
    out_dir: Path
    mode: str = "default"
    params: SSLGParams | None = None
    camera: CameraModel = D415
    geometry: FrameGeometry = GMRPD_GEOMETRY
    vis: bool = False
    full_size: bool = False
    ground_tracking: float | None = None
    """Frames in order as one stream: the ground tracker's weight
    (:class:`~drivable.sslg.tracking.GroundTracker`); None labels every frame on its own."""
    depth_smoothing: float | None = None
    """Frames in order as one stream, their depth smoothed over time with this
    ``alpha`` (:class:`~drivable.sslg.depth_smoothing.DepthSmoother`); None: not."""
    method: str = "sslg"
    """``sslg`` (the label generator in ``mode``), or a baseline of
    :data:`~drivable.baselines.BASELINES` (``evd``, ``nlpr``)."""

    def __post_init__(self) -> None:
        if self.method != "sslg" and self.method not in BASELINES:
            raise ValueError(f"unknown method {self.method!r}: sslg, {', '.join(sorted(BASELINES))}")
        if self.method != "sslg" and self.streamed:
            raise ValueError("ground tracking and depth smoothing are the label generator's; the baselines label every frame on its own")
        self.tracker()  # (a weight or alpha out of range is an error before anything is written)

    @property
    def streamed(self) -> bool:
        """Whether the frames are one stream, labelled in order (ground tracking or depth smoothing)."""
        return self.ground_tracking is not None or self.depth_smoothing is not None

    @property
    def title(self) -> str:
        """How progress bars and figures name the job: the mode, or the baseline."""
        return self.mode if self.method == "sslg" else self.method

    def tracker(self) -> GroundTracker | None:
        return stream_tracker(self.camera, self.geometry, self.ground_tracking, self.depth_smoothing)

    @property
    def resolved_params(self) -> SSLGParams:
        return self.params if self.params is not None else params_for_mode(self.mode)


@dataclass(frozen=True)
class FrameOutcome:
    name: str
    status: str
    """``ok``, ``no_ground_line`` (labelled all unknown), ``failed`` (nothing
    written) or ``done`` (complete from an earlier run, skipped)."""
    message: str = ""
    seconds: float = 0.0

    @property
    def failed(self) -> bool:
        return self.status == "failed"


def label_frame(ref: FrameRef, job: LabelJob) -> FrameOutcome:
    """Label one frame and write its outputs; never raises for a bad frame."""
    t0 = time.perf_counter()
    try:
        rgb, depth = read_frame(ref)
        return label_arrays(ref.name, rgb, depth, job, {"rgb": str(ref.rgb), "depth": str(ref.depth)}, t0)
    except (DatasetError, OSError) as exc:
        return FrameOutcome(ref.name, "failed", str(exc), time.perf_counter() - t0)


def label_arrays(name: str, rgb, depth, job: LabelJob, source: dict, t0: float | None = None,
                 tracker: GroundTracker | None = None) -> FrameOutcome:
    """Label one frame given as arrays (depth in the camera's units) and write its
    outputs, the JSON record (with ``source``: where the frame came from) last;
    ``tracker``: the stream's state (its ground and depth filters), updated here."""
    t0 = time.perf_counter() if t0 is None else t0
    depth = job.camera.depth_to_mm(depth)
    try:
        if job.method == "sslg":
            result = generate_label_in_stream(rgb, depth, job.resolved_params, job.camera, job.geometry, tracker)
        else:
            result = label_baseline(job.method, rgb, depth, job.camera, job.geometry)
    except FrameError as exc:
        raise DatasetError(f"{source.get('rgb', name)}: {exc}") from None
    out = Path(job.out_dir)
    write_png(out / "label" / name, result.label)
    if job.full_size:
        write_png(out / "label_full" / name, job.geometry.label_to_full(result.label))
    if job.vis:
        from .visualize import overlay, stage_figure

        write_png(out / "vis" / name, overlay(result.frame.rgb, result.label), rgb=True)
        if job.method == "sslg":
            stage_figure(result, out / "stages" / name, title=f"{name} ({job.mode} mode)")
    method = {"mode": job.mode} if job.method == "sslg" else {}  # (a baseline's record names its method)
    record = {"name": name, **method, **source, **result.summary()}
    write_json(out / "label" / f"{frame_stem(name)}.json", record)  # last: it marks the frame as finished
    return FrameOutcome(name, result.status, result.message, time.perf_counter() - t0)


def record_path(out_dir: Path, ref: FrameRef) -> Path:
    """The frame's JSON record, written last by :func:`label_frame`."""
    return Path(out_dir) / "label" / f"{ref.stem}.json"


def _label_stream_frame(args: tuple, tracker: GroundTracker | None = None) -> FrameOutcome:
    name, rgb, depth, job, source = args
    try:
        return label_arrays(name, rgb, depth, job, source, tracker=tracker)
    except (DatasetError, OSError) as exc:
        return FrameOutcome(name, "failed", str(exc))


def label_stream(stream, job: LabelJob, *, every: int = 1, start_s: float | None = None, end_s: float | None = None,
                 max_frames: int | None = None, progress: bool = True, overwrite: bool = False, workers: int = 1) -> list[FrameOutcome]:
    """Label a recorded stream (a :class:`~drivable.streams.BagStream`) frame by
    frame, without extracting it first: the labels are those of ``drivable
    extract`` then ``drivable label`` (frame names and the camera alike); each
    record names the bag and the frame's stamp.  Resumes as :func:`label_dataset`.
    With ``workers > 1`` this process reads and decodes the bag and the workers
    label (a few frames in flight; not with ground tracking, which follows the
    frames in order)."""
    from tqdm import tqdm

    from .parallel import RESUME_HINT, imap_stream_in_workers, stopped_as

    if workers > 1 and job.streamed:
        raise DatasetError("ground tracking and depth smoothing follow the frames in order, in one process: use one worker")
    settings = {**job_settings(job, stream.path), "rgb_topic": stream.rgb_topic, "depth_topic": stream.depth_topic,
                "every": every, "start_s": start_s, "end_s": end_s, "max_frames": max_frames, "tolerance_ns": stream.tolerance_ns}
    out = open_output_dir(job.out_dir, "label", settings, inputs=[stream.path], overwrite=overwrite)
    write_camera_json(job.out_dir, job.camera, job.geometry)
    done: list[str] = []

    def tasks():
        for frame in stream.selected(every, start_s, end_s, max_frames):
            if out.resumed and (Path(job.out_dir) / "label" / f"{frame_stem(frame.name)}.json").is_file():
                done.append(frame.name)  # (finished earlier)
                continue
            source = {"source": str(stream.path), "stamp_ns": frame.stamp_ns, "depth_stamp_ns": frame.depth_stamp_ns}
            yield frame.name, frame.rgb, frame.depth_mm, job, source

    tracker = job.tracker()
    label = _label_stream_frame if workers > 1 else (lambda task: _label_stream_frame(task, tracker))
    outcomes: list[FrameOutcome] = []
    with stopped_as(lambda: f"labelling {stream.path}: stopped after {len(outcomes)} frames; {RESUME_HINT}"):
        outcomes.extend(tqdm(imap_stream_in_workers(label, tasks(), workers), desc=f"labelling ({job.title})",
                             unit="frame", disable=not progress, total=max_frames))
    return [FrameOutcome(name, "done") for name in done] + outcomes + [FrameOutcome(p, "failed", p) for p in stream.stats.undecodable]


def job_settings(job: LabelJob, data_dir: str | Path) -> dict:
    """What makes two runs' labels the same: recorded in the output's manifest."""
    method = ({"mode": job.mode, "params": asdict(job.resolved_params), "ground_tracking": job.ground_tracking,
               "depth_smoothing": job.depth_smoothing} if job.method == "sslg"
              else {"method": job.method, "params": asdict(BASELINE_PARAMS[job.method])})
    return {"data": str(Path(data_dir).resolve()), **method, "camera": job.camera.as_dict(), "geometry": asdict(job.geometry),
            "vis": job.vis, "full_size": job.full_size}


def _run(args: tuple[FrameRef, LabelJob]) -> FrameOutcome:
    return label_frame(*args)


def label_frames(refs: list[FrameRef], job: LabelJob, workers: int = 1, progress: bool = True) -> list[FrameOutcome]:
    """Label ``refs`` with ``workers`` processes; outcomes in input order.  One
    worker decodes the next frames in ``READ_THREADS`` threads while it labels
    (the PNG decoders and the compiled kernels release the GIL), so its time
    approaches the larger of decoding and labelling, or their sum shared by the
    cores, rather than their sum."""
    if workers > 1 and len(refs) > 1:
        if job.streamed:
            raise DatasetError("ground tracking and depth smoothing follow the frames in order, in one process: use one worker")
        return run_in_workers(_run, [(r, job) for r in refs], workers, f"labelling ({job.title})", progress)
    return _label_prefetched(refs, job, progress)


READ_THREADS = 2
"""Threads a single worker decodes the next frames in: the PNG decoders release
the GIL, and decoding a frame takes longer than labelling it, so two decode while
the worker labels (on two cores: some 15 ms of decoding and 10 of labelling a
GMRPD frame in default mode share them)."""
READ_AHEAD = 2 * READ_THREADS
"""Frames a single worker has in decoding ahead of the one it labels."""


def _read_frame(ref: FrameRef) -> tuple:
    return read_frame(ref)


def _label_prefetched(refs: list[FrameRef], job: LabelJob, progress: bool) -> list[FrameOutcome]:
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    from tqdm import tqdm

    from .parallel import RESUME_HINT, init_worker, stopped_as

    init_worker()
    outcomes: list[FrameOutcome] = []
    tracker = job.tracker()
    stop = stopped_as(lambda: f"labelling ({job.title}): stopped after {len(outcomes)} of {len(refs)} frames; {RESUME_HINT}")
    with stop, ThreadPoolExecutor(READ_THREADS) as pool, tqdm(total=len(refs), desc=f"labelling ({job.title})", unit="frame", disable=not progress) as bar:
        ahead = deque((r, pool.submit(_read_frame, r)) for r in refs[:READ_AHEAD])
        try:
            for k in range(len(refs)):
                ref, future = ahead.popleft()
                if k + READ_AHEAD < len(refs):
                    ahead.append((refs[k + READ_AHEAD], pool.submit(_read_frame, refs[k + READ_AHEAD])))
                t0 = time.perf_counter()
                try:
                    rgb, depth = future.result()
                    outcomes.append(label_arrays(ref.name, rgb, depth, job, {"rgb": str(ref.rgb), "depth": str(ref.depth)}, t0, tracker))
                except (DatasetError, OSError) as exc:
                    outcomes.append(FrameOutcome(ref.name, "failed", str(exc), time.perf_counter() - t0))
                bar.update()
        finally:  # (a stopped run reads no more frames)
            for _, f in ahead:
                f.cancel()
    return outcomes


def label_dataset(
    data_dir: str | Path, job: LabelJob, workers: int = 1, split: str | None = None, progress: bool = True,
    overwrite: bool = False,
) -> list[FrameOutcome]:
    """Label every frame of a GMRPD-layout folder into ``job.out_dir``.

    The output folder is opened with :func:`~drivable.outputs.open_output_dir`:
    never the data folder or inside it, never a folder of someone else's files;
    a re-run with the same settings skips finished frames (outcome ``done``),
    ``overwrite`` relabels every frame.  Raises :class:`DatasetError` for a
    missing or empty data folder or an unusable output folder; per-frame
    problems are outcomes."""
    refs = list_frames(data_dir, split)
    out = open_output_dir(job.out_dir, "label", job_settings(job, data_dir), inputs=[data_dir], overwrite=overwrite)
    write_camera_json(job.out_dir, job.camera, job.geometry)
    finished = {r.name for r in refs if out.resumed and record_path(job.out_dir, r).is_file()}
    todo = [r for r in refs if r.name not in finished]
    done = {name: FrameOutcome(name, "done") for name in finished}
    fresh = {o.name: o for o in label_frames(todo, job, workers, progress)}
    return [done.get(r.name) or fresh[r.name] for r in refs]
