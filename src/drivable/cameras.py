"""Cameras from presets and files, and the ``camera.json`` every output folder carries.

A camera reaches ``drivable`` in one of these ways, each overriding the one before:

1. the GMRPD D415 (the default; for frames of another size, a camera of its field
   of view, 50 deg across, known by that alone);
2. a data folder's own ``camera.json`` or ``camera.yaml`` (or Open3D's
   ``camera_intrinsic.json``), picked up without flags; a TUM RGB-D folder (its
   ``rgb.txt`` and ``depth.txt``) is known as what it is: its Kinect's 525 px
   and 5000 depth units a metre (:data:`TUM_RGBD`);
3. ``--camera FILE`` (a ROS ``camera_info`` YAML as ``camera_calibration`` and
   realsense-ros write it, a ``camera.json``, or Open3D's ``camera_intrinsic.json``)
   or ``--camera PRESET``;
4. single flags (``--fx``, ``--depth-scale``, ``--depth-noise`` ...).

A preset also takes frames of its camera's other modes (a D435's 640x480 or
424x240): its view, cropped to the frames' shape and scaled to them; a camera given
with ``--fx`` is sized to its frames.  Every preset states where its numbers come
from.  They are nominal values of the manufacturers' specifications (or typical
factory calibrations): a calibrated ``camera_info`` of the user's own camera is
always better.

Examples
--------
>>> cam = CAMERAS["kinect"]
>>> cam.width, cam.height, cam.fx
(640, 480, 525.0)
>>> round(CAMERAS["d435"].fx, 1)
612.3
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from .dataset import DatasetError, depth_encoding, write_json
from .registration import SUPPORTED_DISTORTION, Intrinsics, border_shift_px
from .geometry import (D415, PROCESSING_WIDTH, UNKNOWN_SENSOR_NOISE, CameraModel, DepthNoise, FrameGeometry, default_geometry,
                       processing_shape)

__all__ = [
    "CAMERAS",
    "CAMERA_FILES",
    "camera_from_ros",
    "camera_from_open3d",
    "read_camera_file",
    "folder_camera",
    "write_camera_json",
    "read_camera_json",
    "parse_depth_noise",
    "camera_with",
    "CameraChoice",
    "resolve_camera",
    "same_shape",
    "labels_camera",
    "float_depth_in_mm",
    "TUM_RGBD",
    "tum_rgbd_list",
]

CAMERA_FILES = ("camera.json", "camera.yaml", "camera.yml", "camera_intrinsic.json")
"""What a data folder may carry to describe its camera (the last: Open3D's recorders')."""
CAMERA_FORMAT = "drivable-camera-1"
UINT16_MAX_MM = 65535.0
"""A camera of unknown range: every depth a 16-bit millimetre image can hold is valid."""


def _fx_from_hfov(width: int, hfov_deg: float) -> float:
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


REALSENSE_DISPARITY_PX = 0.25
"""The disparity error of the D400 cameras in the field: 0.25 px, as measured on
GMRPD's D415 frames (the ground's disparity deviates from a plane by 0.2-0.4 px
at every distance).  Intel's own figure, 0.08 px in its RMS error law
``Z^2 * subpixel / (f b)``, is for an ideal flat target."""

CAMERAS: dict[str, CameraModel] = {
    # GMRPD's own camera: the constants its authors published (f, b), 10 m range,
    # 0.25 px measured on its frames.
    "d415": D415,
    # Intel RealSense D435, its depth aligned to its colour camera (what the label generator reads, as
    # realsense-ros' aligned_depth_to_color and the SDK's rs.align give it): the colour camera's view,
    # 69.4 x 42.5 deg (D400 datasheet), at 848x480; the depth imager's error, 0.25 px of its own
    # 848x480 view, baseline 50 mm, in the colour's pixels (its Z error is the depth imager's).
    "d435": CameraModel(
        fx=_fx_from_hfov(848, 69.4), width=848, height=480, baseline_mm=50.0, min_depth_mm=110.0, max_depth_mm=10000.0,
        noise=DepthNoise("stereo", disparity_px=REALSENSE_DISPARITY_PX * _fx_from_hfov(848, 69.4) / _fx_from_hfov(848, 87.0)),
        name="d435",
    ),
    # The D435's depth imager's own view: 848x480, 87 x 58 deg (D400 datasheet), for its depth as
    # recorded with its left infrared image (registered to it by construction; read as grey colour).
    # (It was the `d435` preset up to the 29th stop, whose synthetic D435 tables were measured on it.)
    "d435-depth": CameraModel(
        fx=_fx_from_hfov(848, 87.0), width=848, height=480, baseline_mm=50.0, min_depth_mm=110.0, max_depth_mm=10000.0,
        noise=DepthNoise("stereo", disparity_px=REALSENSE_DISPARITY_PX), name="d435-depth",
    ),
    # Intel RealSense D455, its depth aligned to its colour camera (as the D435's above): the colour camera's
    # view, 90 deg across (D400 datasheet: 90 x 65 deg at its 1280x800; 1280x720 keeps the width), baseline
    # 95 mm, min-Z 0.52 m at 1280x720; the depth imager's 0.25 px of its own view, in the colour's pixels.
    "d455": CameraModel(
        fx=_fx_from_hfov(1280, 90.0), width=1280, height=720, baseline_mm=95.0, min_depth_mm=520.0, max_depth_mm=10000.0,
        noise=DepthNoise("stereo", disparity_px=REALSENSE_DISPARITY_PX * _fx_from_hfov(1280, 90.0) / _fx_from_hfov(1280, 87.0)),
        name="d455",
    ),
    # The D455's depth imager's own view: 1280x720, 87 x 58 deg (D400 datasheet), for its depth as recorded
    # with its left infrared image.  (It was the `d455` preset up to the 32nd stop, whose synthetic D455
    # tables were measured on it.)
    "d455-depth": CameraModel(
        fx=_fx_from_hfov(1280, 87.0), width=1280, height=720, baseline_mm=95.0, min_depth_mm=520.0, max_depth_mm=10000.0,
        noise=DepthNoise("stereo", disparity_px=REALSENSE_DISPARITY_PX), name="d455-depth",
    ),
    # Azure Kinect DK, NFOV unbinned time of flight: 640x576, 0.5-3.86 m (hardware
    # specification, which bounds the random error by 17 mm and the systematic one by
    # 11 mm + 0.1 % of the distance); 2 mm + 0.1 % assumed as the typical random error;
    # fx = fy = 504 px is a typical factory calibration of this mode.  The depth camera's view:
    # colour registered to it (k4a's color_image_to_depth_camera, the ROS driver's rgb_to_depth);
    # depth registered to the colour camera (depth_to_rgb) has the colour's intrinsics, its camera_info.
    "azure-kinect-nfov": CameraModel(
        fx=504.0, width=640, height=576, baseline_mm=None, min_depth_mm=500.0, max_depth_mm=3860.0,
        noise=DepthNoise("tof", offset_mm=2.0, relative=0.001), name="azure-kinect-nfov",
    ),
    # Stereolabs ZED 2 at HD720: 1280x720, horizontal field of view 110 deg, baseline
    # 120 mm, 0.3-20 m (product specification).  Passive stereo: 0.35 px assumed
    # (no published figure; coarser than the RealSense cameras with their projector).
    # (The 110 deg are the raw sensor's; the rectified left image, which the depth is
    # registered to, is narrower, and its camera_info gives its own focal length.)
    "zed2": CameraModel(
        fx=_fx_from_hfov(1280, 110.0), width=1280, height=720, baseline_mm=120.0, min_depth_mm=300.0, max_depth_mm=20000.0,
        noise=DepthNoise("stereo", disparity_px=0.35), name="zed2",
    ),
    # Kinect-style structured light (Kinect v1, Xtion): 640x480, f = 525 px (the value of
    # TUM RGB-D and NYU Depth), baseline 75 mm; sigma_Z = 1.425e-3 Z^2 (metres)
    # (Khoshelham and Elberink 2012), i.e. 0.056 px of disparity at f b = 39375.
    "kinect": CameraModel(
        fx=525.0, width=640, height=480, baseline_mm=75.0, min_depth_mm=400.0, max_depth_mm=8000.0,
        noise=DepthNoise("stereo", disparity_px=0.056), name="kinect",
    ),
}
"""Camera presets by name (``--camera NAME``, ``drivable synth --preset NAME``)."""

TUM_RGBD = replace(CAMERAS["kinect"], depth_scale_mm=1000.0 / 5000.0, name="tum-rgbd")
"""A TUM RGB-D folder's camera: its depth is registered to colour and scaled by 5000
a metre, and every sequence converts to 3-D with 525 px and (319.5, 239.5) (the
dataset's own instructions); a Kinect v1 otherwise."""


def _matrix(d: dict, *keys: str) -> list[float] | None:
    """A ROS matrix, as ``camera_calibration`` writes it (``{rows, cols, data}``) or as
    a ``sensor_msgs/CameraInfo`` dump writes it (a flat list, ``K``/``k``)."""
    for k in keys:
        if k in d and d[k] is not None:
            v = d[k]
            return [float(x) for x in (v["data"] if isinstance(v, dict) else v)]
    return None


def camera_from_ros(d: dict, source: str = "camera_info") -> CameraModel:
    """A camera from a ROS ``camera_info`` (as a dict): intrinsics from ``K``, image
    size, and the stereo baseline from ``P`` when it is a right camera's
    (``Tx = -fx * B``).  Its lens distortion is not part of the camera: frames in
    a folder are taken as rectified, and a bag's are rectified as they are read
    (:attr:`~drivable.streams.BagStream.colour_lens`)."""
    k = _matrix(d, "camera_matrix", "K", "k")
    width = d.get("image_width", d.get("width"))
    height = d.get("image_height", d.get("height"))
    if k is None or len(k) != 9 or width is None or height is None:
        raise DatasetError(f"{source}: not a ROS camera_info (needs camera_matrix/K and the image width and height)")
    p = _matrix(d, "projection_matrix", "P", "p")
    baseline = None
    if p is not None and len(p) == 12 and p[3] != 0 and p[0] != 0:
        baseline = abs(p[3] / p[0]) * 1000.0  # Tx in metres (ROS convention)
    noise = DepthNoise() if baseline is not None else UNKNOWN_SENSOR_NOISE
    return CameraModel(
        fx=k[0], fy=k[4], cx=k[2], cy=k[5], width=int(width), height=int(height), baseline_mm=baseline, noise=noise,
        name=str(d.get("camera_name") or d.get("header", {}).get("frame_id") or Path(source).stem),
    )


def camera_from_open3d(d: dict, source: str = "camera_intrinsic.json") -> CameraModel:
    """A camera from Open3D's ``PinholeCameraIntrinsic`` JSON: ``width``, ``height``
    and ``intrinsic_matrix``, nine numbers column by column as Open3D writes them
    (``[fx, 0, 0, 0, fy, 0, cx, cy, 1]``), or row by row, or as three rows.

    Examples
    --------
    >>> c = camera_from_open3d({"width": 640, "height": 480, "intrinsic_matrix": [600, 0, 0, 0, 601, 0, 320.5, 240.5, 1]})
    >>> c.fx, c.fy, c.cx, c.cy, c.width, c.baseline_mm
    (600.0, 601.0, 320.5, 240.5, 640, None)
    """
    m = d.get("intrinsic_matrix")
    try:
        values = [float(v) for row in m for v in (row if isinstance(row, list) else [row])]
        width, height = int(d["width"]), int(d["height"])
    except (TypeError, ValueError, KeyError):
        values, width, height = [], 0, 0
    nested = isinstance(m, list) and bool(m) and isinstance(m[0], list)
    if len(values) != 9 or width <= 0 or height <= 0:
        raise DatasetError(f"{source}: not an Open3D camera intrinsic (needs width, height and the nine numbers of intrinsic_matrix)")
    by_columns = not nested and values[2] == 0 and values[5] == 0 and (values[6], values[7]) != (0, 0)
    fx, fy = values[0], values[4]
    cx, cy = (values[6], values[7]) if by_columns else (values[2], values[5])
    if fx <= 0 or fy <= 0:
        raise DatasetError(f"{source}: focal lengths must be positive, got fx={fx}, fy={fy}")
    return CameraModel(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height, baseline_mm=None, noise=UNKNOWN_SENSOR_NOISE,
                       max_depth_mm=UINT16_MAX_MM, name=Path(source).parent.name or "open3d")


def _camera_from_json(d: dict, source: str) -> tuple[CameraModel, FrameGeometry | None]:
    """A ``camera.json``: drivable's own (``{"camera": {...}, "geometry": {...}}``) or a flat
    dict of camera fields (at least ``fx`` or ``focal_px``, ``width``, ``height``)."""
    if d.get("format") not in (None, CAMERA_FORMAT):
        raise DatasetError(f"{source}: unknown camera file format {d.get('format')!r}")
    fields = d.get("camera", d)
    fields = {k: v for k, v in fields.items() if k not in ("format", "geometry")}
    if "format" not in d:  # written by hand: a camera of its own, not a variant of the D415
        fields = {"baseline_mm": None, "max_depth_mm": UINT16_MAX_MM, "name": Path(source).parent.name or "custom", **fields}
    if "noise" not in fields and fields.get("baseline_mm") is None:
        fields["noise"] = asdict(UNKNOWN_SENSOR_NOISE)
    try:
        camera = CameraModel.from_dict(fields)
        geometry = FrameGeometry(**d["geometry"]) if isinstance(d.get("geometry"), dict) else None
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{source}: not a usable camera file ({exc})") from None
    return camera, geometry


def read_camera_file(path: str | Path) -> tuple[CameraModel, FrameGeometry | None]:
    """A camera (and the frame geometry, where the file records one) from a ROS
    ``camera_info`` YAML or a ``camera.json``.  Read as data (YAML ``safe_load``)."""
    path = Path(path)
    d = _camera_file_fields(path)
    if _is_camera_info(d):
        return camera_from_ros(d, str(path)), None
    if "intrinsic_matrix" in d:
        return camera_from_open3d(d, str(path)), None
    return _camera_from_json(d, str(path))


def _is_camera_info(d: dict) -> bool:
    return any(k in d for k in ("camera_matrix", "K", "k", "image_width", "projection_matrix", "distortion_model"))


LENS_WARNING_PX = 1.0
"""A camera file's lens distortion that moves a pixel of the image's border by more
than this is named: frames in a folder are taken as rectified."""


def lens_warning(path: str | Path) -> str:
    """What a ROS ``camera_info`` file's lens distortion does to its frames, where it
    moves the image's border by more than :data:`LENS_WARNING_PX` (frames in a
    folder are taken as rectified, as ``image_proc``'s ``image_rect`` are; a bag's
    are rectified as read), else ``""``.

    >>> import tempfile, os, json
    >>> f = os.path.join(tempfile.mkdtemp(), "camera.yaml")
    >>> info = {"image_width": 640, "image_height": 480, "camera_matrix": {"data": [500, 0, 320, 0, 500, 240, 0, 0, 1]},
    ...         "distortion_model": "plumb_bob", "distortion_coefficients": {"data": [-0.3, 0.1, 0, 0, 0]}}
    >>> _ = open(f, "w").write(json.dumps(info)); lens_warning(f).split(", and")[0]
    'camera.yaml: plumb_bob lens distortion moves the image border by up to 100 px'
    """
    path = Path(path)
    try:
        d = _camera_file_fields(path)
    except DatasetError:
        return ""
    coeffs = _matrix(d, "distortion_coefficients", "D", "d") if _is_camera_info(d) else None
    if not coeffs or not any(coeffs):
        return ""
    model = str(d.get("distortion_model") or "plumb_bob")
    rectify = "; rectify them first (ROS image_proc's image_rect; drivable rectifies a bag's frames as it reads them)"
    if model not in SUPPORTED_DISTORTION:
        return f"{path.name}: {model} lens distortion is not undone: frames in a folder are taken as rectified{rectify}"
    c = camera_from_ros(d, str(path))
    moved = border_shift_px(Intrinsics(c.width, c.height, c.fx, c.fy_px, *c.principal_point, model, tuple(coeffs)))
    if not moved > LENS_WARNING_PX:
        return ""
    return (f"{path.name}: {model} lens distortion moves the image border by up to {moved:.0f} px, and frames in a folder are "
            f"taken as rectified: heights and the ground near the edges are off by it{rectify}")


def _camera_file_fields(path: Path) -> dict:
    """The mapping of fields a camera file holds, read as data."""
    if not path.is_file():
        raise DatasetError(f"{path}: camera file not found")
    text = path.read_text(encoding="utf-8-sig")
    try:
        if path.suffix.lower() == ".json":
            d = json.loads(text)
        else:
            import yaml

            d = yaml.safe_load(text)
    except Exception as exc:  # malformed JSON or YAML
        raise DatasetError(f"{path}: unreadable camera file ({exc.__class__.__name__}: {' '.join(str(exc).split())})") from None
    if not isinstance(d, dict):
        raise DatasetError(f"{path}: a camera file holds a mapping of fields, got {type(d).__name__}")
    return d


def folder_camera(folder: str | Path) -> tuple[CameraModel, FrameGeometry | None, Path] | None:
    """The camera a folder carries (``camera.json``, ``camera.yaml``, Open3D's
    ``camera_intrinsic.json``), or a TUM RGB-D folder's (:data:`TUM_RGBD`, with
    its ``depth.txt`` as the path), or None."""
    for name in CAMERA_FILES:
        path = Path(folder) / name
        if path.is_file():
            return (*read_camera_file(path), path)
    tum = tum_rgbd_list(folder)
    return (TUM_RGBD, None, tum) if tum is not None else None


def orientation_recorded(data_dir: str | Path | None, camera_arg: str | None = None) -> bool:
    """Whether the camera file a command reads (``--camera FILE``, else the data
    folder's ``camera.json``) says how the camera is mounted (its
    ``mounted_roll``, as every ``camera.json`` drivable writes does, or the
    ``upside_down`` of earlier ones); a preset, a ROS
    ``camera_info`` and a camera known by its intrinsics do not."""
    if camera_arg:
        path = None if camera_arg in CAMERAS else Path(camera_arg)
    else:
        found = folder_camera(data_dir) if data_dir is not None and Path(data_dir).is_dir() else None
        path = None if found is None else found[2]
    if path is None or path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        d = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, ValueError):
        return False
    fields = d.get("camera", d) if isinstance(d, dict) else {}
    return isinstance(fields, dict) and bool({"mounted_roll", "upside_down"} & set(fields))


def tum_rgbd_list(folder: str | Path) -> Path | None:
    """The ``depth.txt`` of a TUM RGB-D folder (``rgb/``, ``depth/``, ``rgb.txt``
    and a ``depth.txt`` of lines ``TIME depth/NAME.png``), else None."""
    root = Path(folder)
    path = root / "depth.txt"
    if not (path.is_file() and (root / "rgb.txt").is_file() and (root / "depth").is_dir()):
        return None
    with path.open(encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.strip() and not line.lstrip().startswith("#"):
                fields = line.split()
                try:
                    float(fields[0])
                except ValueError:
                    return None
                return path if len(fields) == 2 and fields[1].startswith("depth/") else None
    return None


def write_camera_json(folder: str | Path, camera: CameraModel, geometry: FrameGeometry) -> Path:
    """Record the camera and frame geometry an output folder was made with."""
    path = Path(folder) / "camera.json"
    write_json(path, {"format": CAMERA_FORMAT, "camera": camera.as_dict(), "geometry": asdict(geometry)})
    return path


def read_camera_json(folder: str | Path) -> tuple[CameraModel, FrameGeometry | None] | None:
    """The ``camera.json`` of a folder (as written by :func:`write_camera_json`), or None."""
    found = folder_camera(folder)
    return None if found is None else found[:2]


def parse_depth_noise(spec: str) -> DepthNoise:
    """``stereo:0.25`` (disparity px), ``quadratic:3.3`` (mm at 1 m, growing with Z^2),
    ``tof:17,0.001`` (mm + share of Z), ``lidar:20`` (mm), ``none``.

    Examples
    --------
    >>> parse_depth_noise("tof:17,0.001")
    DepthNoise(kind='tof', disparity_px=0.25, quadratic_mm_per_m2=0.0, offset_mm=17.0, relative=0.001)
    """
    kind, _, args = spec.partition(":")
    try:
        values = [float(v) for v in args.split(",")] if args else []
        if kind == "none":
            return DepthNoise("none")
        if kind == "stereo":
            return DepthNoise("stereo", disparity_px=values[0] if values else DepthNoise().disparity_px)
        if kind == "quadratic":
            return DepthNoise("quadratic", quadratic_mm_per_m2=values[0])
        if kind in ("tof", "lidar"):
            return DepthNoise(kind, offset_mm=values[0], relative=values[1] if len(values) > 1 else 0.0)
    except (IndexError, ValueError) as exc:
        raise ValueError(f"--depth-noise {spec!r}: {exc}") from None
    raise ValueError(f"--depth-noise {spec!r}: choose stereo:PX, quadratic:MM_AT_1M, tof:MM[,SHARE], lidar:MM[,SHARE] or none")


def camera_with(camera: CameraModel, **changes: object) -> CameraModel:
    """``camera`` with some fields changed (None values are left as they are); a
    camera without a baseline gets the generic noise law if it had a stereo one."""
    changes = {k: v for k, v in changes.items() if v is not None}
    baseline = changes.get("baseline_mm", camera.baseline_mm)
    if baseline is None and changes.get("noise", camera.noise).kind == "stereo":
        changes["noise"] = UNKNOWN_SENSOR_NOISE
    try:
        return replace(camera, **changes)
    except ValueError as exc:
        raise DatasetError(f"camera: {exc}") from None


@dataclass(frozen=True)
class CameraChoice:
    camera: CameraModel
    geometry: FrameGeometry
    source: str
    """Where the camera came from, for messages (a file, a preset, the default)."""
    warning: str = ""


def _geometry(camera: CameraModel, recorded: FrameGeometry | None, crop: tuple[int, int, int, int] | None,
              proc_size: tuple[int, int] | None) -> FrameGeometry:
    """``--crop`` / ``--proc-size``, else a geometry the camera file recorded, else the default."""
    if crop is None and proc_size is None:
        if recorded is not None and recorded.full_shape == (camera.height, camera.width):
            return recorded
        return default_geometry(camera)
    r0, r1, c0, c1 = crop if crop is not None else (0, camera.height, 0, camera.width)
    if not (0 <= r0 < r1 <= camera.height and 0 <= c0 < c1 <= camera.width):
        raise DatasetError(f"--crop {r0} {r1} {c0} {c1} does not fit the {camera.width}x{camera.height} frame")
    if proc_size is None:  # (the crop's longer side at most PROCESSING_WIDTH, its aspect kept)
        ch, cw = r1 - r0, c1 - c0
        proc_size = processing_shape(ch, cw, min(PROCESSING_WIDTH, max(ch, cw)))
    return FrameGeometry(camera.height, camera.width, r0, r1, c0, c1, int(proc_size[0]), int(proc_size[1]))


def _sized_to_frames(camera: CameraModel, frame_size: tuple[int, int], *, scaled: bool,
                     centred: bool) -> tuple[CameraModel, str, str]:
    """``camera`` taking frames of ``frame_size`` (width, height): a preset
    recorded at another resolution, or a camera whose focal length is given.

    ``scaled``: the focal lengths follow the frame as a sensor's other modes do,
    taken as the largest centred part of the camera's view with the frames'
    shape, scaled to them (the factor ``max(w'/w, h'/h)``).  That is exact for
    a mode of the same shape (a RealSense at 1280x720, 848x480, 640x360 and
    424x240 sees the same view) and the sensor's own crop for a narrower one
    (a 16:9 colour sensor at 640x480 keeps its height).  ``centred``: the
    principal point moves to the frame's centre.  Everything else (range,
    baseline, depth law) is the sensor's and is kept.  Returns the camera, a note
    for its source, and a warning where the focal length was scaled to frames of
    another shape (the crop is a guess).
    """
    width, height = int(frame_size[0]), int(frame_size[1])
    changes: dict = {"width": width, "height": height}
    if scaled:
        factor = max(width / camera.width, height / camera.height)
        changes["fx"] = camera.fx * factor
        changes["fy"] = None if camera.fy is None else float(camera.fy) * factor
    if centred:
        changes["cx"] = changes["cy"] = None
    sized = replace(camera, **changes)
    note, warning = f", at {width}x{height}", ""
    if scaled:
        note += f" (fx {sized.fx:.1f} px)"
    if scaled and not same_shape((width, height), (camera.width, camera.height)):
        across = math.degrees(2 * math.atan(width / (2 * sized.fx)))
        warning = (f"camera {camera.name} is {camera.width}x{camera.height}, these frames {width}x{height}: taken as its view "
                   f"cropped to their shape (fx {sized.fx:.1f} px, {across:.0f} deg across); give --fx from the camera's own "
                   "calibration where it says otherwise (a RealSense's: rs-enumerate-devices -c; heights depend on it)")
    return sized, note, warning


def same_shape(a: tuple[int, int], b: tuple[int, int], tolerance: float = 0.01) -> bool:
    """Whether two frame sizes (width, height) have the same aspect ratio (within 1 %).

    >>> same_shape((1280, 720), (848, 480)), same_shape((848, 480), (640, 480))
    (True, False)
    """
    return abs((a[0] / a[1]) / (b[0] / b[1]) - 1.0) <= tolerance


def resolve_camera(
    data_dir: str | Path | None = None,
    *,
    camera_arg: str | None = None,
    overrides: dict | None = None,
    crop: tuple[int, int, int, int] | None = None,
    proc_size: tuple[int, int] | None = None,
    frame_size: tuple[int, int] | None = None,
    base: tuple[CameraModel, str] | None = None,
) -> CameraChoice:
    """The camera and frame geometry of a command (see the module's docstring for
    the order).  ``frame_size`` (width, height) of the data's frames sizes a
    camera known only by its intrinsics (flags, or nothing at all).  ``base``
    (a camera and where it comes from, such as a bag's camera_info) takes the
    place of the data folder's camera file."""
    camera, recorded, source = D415, None, "the default camera (GMRPD's D415)"
    if base is not None:
        camera, source = base
    found = folder_camera(data_dir) if data_dir is not None and Path(data_dir).is_dir() else None
    tum = found is not None and found[0] is TUM_RGBD
    if found is not None:
        camera, recorded, path = found
        source = f"{path.parent}: a TUM RGB-D folder, 525 px and 5000 depth units a metre" if tum else str(path)
    if camera_arg:
        if camera_arg in CAMERAS:
            camera, recorded, source = CAMERAS[camera_arg], None, f"preset {camera_arg}"
        elif not Path(camera_arg).is_file():
            raise DatasetError(f"{camera_arg}: neither a camera file nor a preset ({', '.join(CAMERAS)})")
        else:
            camera, recorded = read_camera_file(camera_arg)
            source = str(camera_arg)
        if tum and "depth_scale_mm" not in {k for k, v in (overrides or {}).items() if v is not None}:
            camera = camera_with(camera, depth_scale_mm=TUM_RGBD.depth_scale_mm)  # (the folder's units, whatever the camera)
            source += ", depth in the TUM RGB-D folder's 5000 units a metre"
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    sized = found is not None or bool(camera_arg) or base is not None
    resized = frame_size is not None and frame_size != (camera.width, camera.height)
    warning = ""
    if sized and resized and (camera_arg in CAMERAS or "fx" in overrides):  # (a preset's other mode, or a focal length given)
        camera, note, warning = _sized_to_frames(camera, frame_size, scaled="fx" not in overrides,
                                                 centred=not {"cx", "cy"} & set(overrides))
        source += note
    if not sized and (resized or {"fx", "fy", "cx", "cy"} & set(overrides)):
        # another camera than GMRPD's, known by its intrinsics only: nothing of the D415 but its
        # field of view (when no focal length is given) carries over
        fx = camera.fx * frame_size[0] / camera.width if resized else camera.fx
        camera = CameraModel(fx=fx, baseline_mm=None, noise=UNKNOWN_SENSOR_NOISE, max_depth_mm=UINT16_MAX_MM, name="custom")
    camera = camera_with(camera, **overrides)
    if not sized and frame_size is not None and frame_size != (camera.width, camera.height):
        if "fx" not in overrides:
            across = math.degrees(2 * math.atan(frame_size[0] / (2 * camera.fx)))
            warning = (f"no camera given for {frame_size[0]}x{frame_size[1]} frames: assuming the D415's field of view "
                       f"({across:.0f} deg across: fx {camera.fx:.1f} px); give --camera FILE or --fx (heights and distances depend on it)")
        camera, _, _ = _sized_to_frames(camera, frame_size, scaled=False, centred=not {"cx", "cy"} & set(overrides))
        source += f", sized to the frames ({frame_size[0]}x{frame_size[1]})"
    elif overrides:
        source += " with " + ", ".join(f"{k}={v}" for k, v in overrides.items())
    warning = "; ".join(w for w in (warning, _lens_note(found, camera_arg, base)) if w)
    return CameraChoice(camera, _geometry(camera, recorded, crop, proc_size), source, warning)


def _lens_note(found: tuple | None, camera_arg: str | None, base: tuple | None) -> str:
    """The :func:`lens_warning` of the camera file a folder's frames are read with
    (none for a preset, a TUM RGB-D folder's constants, or a bag: its frames are
    rectified as read)."""
    if base is not None or camera_arg in CAMERAS:
        return ""
    if camera_arg:
        return lens_warning(camera_arg)
    return lens_warning(found[2]) if found is not None and found[0] is not TUM_RGBD else ""


def labels_camera(data_dir: str | Path, labels: str | Path | None = None) -> CameraChoice:
    """The camera of a dataset to learn from: the ``camera.json`` of the labels
    folder (what the label generator used), else the data folder's own camera,
    else the default sized to the frames."""
    from .dataset import image_size, list_frames

    if labels not in (None, "manual"):
        found = folder_camera(labels)
        if found is not None:
            camera, geometry, path = found
            return CameraChoice(camera, geometry or default_geometry(camera), str(path))
    first = list_frames(data_dir)[0]
    choice = resolve_camera(data_dir, frame_size=image_size(first.rgb))
    return float_depth_in_mm(choice, first.depth) if first.depth is not None else choice


def float_depth_in_mm(choice: CameraChoice, depth_path: str | Path) -> CameraChoice:
    """``choice`` with a depth unit of 1 mm where a folder's depth (``depth_path``, its
    first frame's) is floating point: float depth is read into millimetres
    (:func:`~drivable.dataset.float_depth_mm`), and a camera's other unit (TUM
    RGB-D's 0.2 mm, a ``--depth-scale``) would scale it once more.  The source
    says so; ``choice`` itself where nothing changes (or the file is unreadable:
    it is named when its frame is read)."""
    if choice.camera.depth_scale_mm == 1.0:
        return choice
    try:
        if not depth_encoding(depth_path).startswith("float"):
            return choice
    except DatasetError:
        return choice
    return replace(choice, camera=replace(choice.camera, depth_scale_mm=1.0),
                   source=f"{choice.source}; its float depth in millimetres, the depth unit of {choice.camera.depth_scale_mm:g} mm not applied")
