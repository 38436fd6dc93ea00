"""Online segmentation (Fig. 2, bottom): a stream's frames through the label
generator or a trained network, as fast as possible or paced at the recorded
rate, dropping frames rather than queueing them, with fps and latency.

The ONNX engine needs only onnxruntime, numpy and OpenCV (never PyTorch): it
prepares each frame from the model's own ``drivable.*`` metadata, as the
README's ten lines do.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .dataset import DatasetError
from .geometry import CameraModel, FrameGeometry

__all__ = ["RunStats", "sslg_engine", "OnnxEngine", "run_frames"]

Engine = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, dict]]
"""``(rgb, depth_mm) -> (label at the processing size, record)``."""


@dataclass
class RunStats:
    processed: int = 0
    dropped: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    seconds: float = 0.0
    failed: list[str] = field(default_factory=list)
    """``NAME: problem`` of every frame the engine could not segment (the run goes on)."""

    def line(self) -> str:
        """``12.3 fps, latency median 40.1 ms, p95 52.0 ms, 3 dropped``."""
        lat = np.asarray(self.latencies_ms) if self.latencies_ms else np.zeros(1)
        fps = self.processed / self.seconds if self.seconds > 0 else 0.0
        return (f"{fps:.1f} fps, latency median {np.median(lat):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms, "
                f"{self.dropped} dropped")


def sslg_engine(camera: CameraModel, geometry: FrameGeometry, mode: str = "default", ground_tracking: float | None = None,
                depth_smoothing: float | None = None) -> Engine:
    """The label generator as an engine; the record is the frame's summary.
    ``ground_tracking``, ``depth_smoothing``: the frames are one stream, the ground
    tracked over them with this weight and their depth smoothed with this alpha
    (:func:`~drivable.sslg.tracking.stream_tracker`)."""
    from .parallel import keep_freed_memory
    from .sslg import generate_label_in_stream, params_for_mode
    from .kernels import warm_up
    from .sslg.tracking import stream_tracker

    keep_freed_memory()
    warm_up()  # (compiled before the first frame, which would otherwise be late by it)
    params = params_for_mode(mode)
    tracker = stream_tracker(camera, geometry, ground_tracking, depth_smoothing)

    def engine(rgb: np.ndarray, depth_mm: np.ndarray) -> tuple[np.ndarray, dict]:
        result = generate_label_in_stream(rgb, camera.depth_to_mm(depth_mm), params, camera, geometry, tracker)
        return result.label, result.summary()

    return engine


class OnnxEngine:
    """An exported model run with onnxruntime alone, prepared from its metadata
    (``metric`` and ``disparity`` depth inputs; labels at the processing size)."""

    def __init__(self, path: str | Path, camera: CameraModel | None = None, geometry: FrameGeometry | None = None) -> None:
        import onnxruntime as ort

        path = Path(path)
        try:
            self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise DatasetError(f"{path}: not a readable ONNX model ({exc.__class__.__name__})") from None
        meta = self.session.get_modelmeta().custom_metadata_map
        if "drivable.geometry" not in meta:
            raise DatasetError(f"{path}: not a model exported by drivable (no drivable.* metadata)")
        self.geometry = geometry or FrameGeometry(**json.loads(meta["drivable.geometry"]))
        self.camera = camera or CameraModel.from_dict(json.loads(meta["drivable.camera"]))
        self.size = tuple(json.loads(meta["drivable.input_size"]))
        self.depth_input = meta["drivable.depth_input"]
        if self.depth_input == "normalised":
            raise DatasetError(f"{path}: a 'normalised' depth input needs each frame's largest depth; export a metric model")
        self.gain = float(meta["drivable.depth_gain"])
        self.mean = np.asarray(json.loads(meta["drivable.rgb_mean"]), np.float32)
        self.std = np.asarray(json.loads(meta["drivable.rgb_std"]), np.float32)
        self.inputs = [i.name for i in self.session.get_inputs()]
        self.name = meta.get("drivable.model", path.name)

    def _depth(self, depth_mm: np.ndarray) -> np.ndarray:
        if self.depth_input == "metric":
            valid = self.camera.valid_depth(depth_mm)
            return np.where(valid, depth_mm.astype(np.float32), 0).astype(np.float32) * np.float32(self.gain)
        from .geometry import disparity_camera

        return disparity_camera(self.camera, self.geometry).disparity_from_depth(depth_mm) * np.float32(self.gain)

    def __call__(self, rgb: np.ndarray, depth_mm: np.ndarray) -> tuple[np.ndarray, dict]:
        h, w = self.size
        g = self.geometry
        depth_mm = self.camera.depth_to_mm(depth_mm)
        if self.camera.mounted_roll:  # (seen upright, as drivable's networks see every camera; the label turned back)
            from .sslg.mounting import upright_frame

            rgb, depth_mm, _, g = upright_frame(rgb, depth_mm, self.camera, g)
        x = cv2.resize(g.crop(rgb), (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / np.float32(255.0)
        x = ((x - self.mean) / self.std).transpose(2, 0, 1)[None]
        d = cv2.resize(self._depth(g.crop(depth_mm)), (w, h), interpolation=cv2.INTER_NEAREST)[None, None]
        feeds = {"rgb": np.ascontiguousarray(x, np.float32), "depth": np.ascontiguousarray(d, np.float32)}
        logits = self.session.run(None, {n: feeds[n] for n in self.inputs})[0][0]
        up = cv2.resize(logits.transpose(1, 2, 0), (g.proc_width, g.proc_height), interpolation=cv2.INTER_LINEAR)
        label = up.argmax(axis=2).astype(np.uint8)
        if self.camera.mounted_roll:
            from .sslg.mounting import turned

            label = turned(label, -self.camera.mounted_roll)
        return label, {"model": self.name}


def run_frames(
    frames: Iterable,
    engine: Engine,
    *,
    realtime: bool = False,
    on_result: Callable[[object, np.ndarray, dict, float], None] | None = None,
    on_status: Callable[[RunStats], None] | None = None,
    status_every_s: float = 1.0,
) -> RunStats:
    """Segment a stream's frames (``RGBDFrame``s) with ``engine``.  ``realtime``
    paces them at their stamps and drops a frame that is already late (more
    than one frame period behind) rather than queueing it; ``on_result(frame,
    label, record, latency_ms)`` receives every result, ``on_status`` the
    running statistics about every ``status_every_s``."""
    stats = RunStats()
    t_start = last_status = time.perf_counter()
    stamp0 = period = None
    previous = None
    for frame in frames:
        if realtime:
            stamp0 = frame.stamp_ns if stamp0 is None else stamp0
            if previous is not None:
                period = (frame.stamp_ns - previous) / 1e9 if period is None else 0.9 * period + 0.1 * (frame.stamp_ns - previous) / 1e9
            previous = frame.stamp_ns
            due = t_start + (frame.stamp_ns - stamp0) / 1e9
            now = time.perf_counter()
            if period is not None and now > due + period:
                stats.dropped += 1
                continue
            if now < due:
                time.sleep(due - now)
        t0 = time.perf_counter()
        try:
            label, record = engine(frame.rgb, frame.depth_mm)
        except (DatasetError, ValueError) as exc:  # a frame that does not fit the camera, no valid depth...
            stats.failed.append(f"{frame.name}: {exc}")
            continue
        latency = 1000.0 * (time.perf_counter() - t0)
        stats.processed += 1
        stats.latencies_ms.append(latency)
        if on_result is not None:
            on_result(frame, label, record, latency)
        now = time.perf_counter()
        stats.seconds = now - t_start
        if on_status is not None and now - last_status >= status_every_s:
            on_status(stats)
            last_status = now
    stats.seconds = time.perf_counter() - t_start
    return stats
