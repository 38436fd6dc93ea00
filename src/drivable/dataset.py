"""Reading RGB-D folders and writing outputs atomically.

A dataset folder holds ``rgb/``, ``depth_u16/`` (uint16 millimetres),
optionally ``depth_u8/`` and ``label/`` (uint8: 0 unknown, 1 drivable,
2 anomaly), with matching file names, and optionally split lists
``train.txt`` / ``val.txt`` / ``test.txt`` (one frame name per line, with or
without extension): GMRPD's layout.  Other recorders' folders are read as they
are: colour in ``color/`` or ``colour/`` as well, PNG or JPEG; depth in
``depth/`` (TUM RGB-D, Open3D's and librealsense's recorders) where there is no
``depth_u16/``; and where colour and depth are named by their times
(TUM RGB-D's ``1305031102.175304.png``, or nanoseconds) rather than by a shared
name, they are paired by time (:func:`pair_by_time`).  Depth may also be a TIFF or
a NumPy ``.npy`` array: 16-bit integers in the camera's units as in a PNG, or
floating point in metres or millimetres (simulators', the ZED SDK's and depth
networks' outputs; :func:`float_depth_mm`).
"""

from __future__ import annotations

import errno
import glob
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .png import PNG_SIGNATURE, decode_image_bytes, encode_png

__all__ = [
    "DatasetError",
    "OutputDiskError",
    "FrameRef",
    "list_frames",
    "read_split",
    "read_rgb",
    "read_depth",
    "read_label",
    "write_png",
    "write_json",
    "write_bytes",
    "example_data_dir",
    "image_size",
    "IMAGE_SUFFIXES",
    "COLOUR_FOLDERS",
    "DEPTH_FOLDERS",
    "MAX_TIME_DIFFERENCE_S",
    "pair_by_time",
    "require_depth",
    "read_frame",
    "TEMPORARY_GLOB",
    "frame_stem",
    "jsonable",
    "DEPTH_SUFFIXES",
    "float_depth_mm",
    "depth_encoding",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
"""Colour images' extensions (labels are PNG only, and depth never JPEG: it would blur them)."""
DEPTH_SUFFIXES = (".png", ".tif", ".tiff", ".npy")
"""Depth images' extensions: PNG (16-bit), TIFF (16-bit or 32-bit float), NumPy arrays
(read without unpickling: data, never code); where a frame has more than one, the
first in this order is read."""
FLOAT_METRES_UP_TO = 50.0
"""Floating-point depth whose median measured value is at most this is in metres, above
it in millimetres: no depth camera measures a scene at a median of 50 m, and 50 mm is
inside every one's minimum range (a ROS ``32FC1`` image, a simulator's or a depth
network's output are metres; the ZED SDK's default unit is the millimetre)."""
COLOUR_FOLDERS = ("rgb", "color", "colour")
"""Where a folder's colour images are looked for, in this order (GMRPD and TUM RGB-D: ``rgb/``;
Open3D's and librealsense's recorders: ``color/``)."""
DEPTH_FOLDERS = ("depth_u16", "depth")
"""Where its depth images are looked for, in this order (GMRPD: ``depth_u16/``, never
its normalised ``depth_u8/``; TUM RGB-D, Open3D: ``depth/``)."""
MAX_TIME_DIFFERENCE_S = 0.02
"""Largest colour-depth time difference of a pair in a folder named by times (TUM
RGB-D's ``associate.py`` pairs within 0.02 s; a bag's ``--tolerance-ms`` is 20 too)."""


class DatasetError(ValueError):
    """A problem with a dataset folder or one of its files; the message names it."""


class OutputDiskError(Exception):
    """A write that no later frame could make either: the output's disk is full, its
    quota used up, or it is read-only.  Not a :class:`DatasetError` (a frame's own
    problem, which fails that frame while the batch goes on): a batch stops at it,
    rather than label every remaining frame to fail writing each.  The frames
    finished before it are whole (every output is written atomically, the record
    last), so the same command, run again, does the rest."""


STOPPING_ERRNOS = frozenset(getattr(errno, name) for name in ("ENOSPC", "EDQUOT", "EROFS") if hasattr(errno, name))
"""The write errors of :class:`OutputDiskError`: no space left, quota exceeded, read-only file system."""


def _disk_error(path: Path, exc: OSError) -> OutputDiskError:
    return OutputDiskError(f"{path}: cannot be written ({exc.strerror or exc}): stopped here, and everything written before "
                           "it is whole: make room on that disk (or choose another output folder) and run the same command "
                           "again to go on")


@dataclass(frozen=True)
class FrameRef:
    """Paths of one frame; ``depth`` or ``label`` is None when the file is missing
    (``unpaired`` then says why)."""

    name: str
    """The frame's name in every output folder: its colour image's, as a PNG."""
    rgb: Path
    depth: Path | None
    label: Path | None = None
    stamp_ns: int | None = None
    """The time the frame's name gives, in nanoseconds (folders named by times), else None."""
    unpaired: str = ""

    @property
    def stem(self) -> str:
        return frame_stem(self.name)


def read_frame(ref: FrameRef) -> tuple[np.ndarray, np.ndarray]:
    """A frame's colour and depth (in its camera's units), the depth on the colour
    image's pixel grid where it is registered at another resolution of the same
    aspect (:func:`~drivable.registration.on_colour_grid`); :class:`DatasetError`
    naming the file and what is wrong with it."""
    from .registration import on_colour_grid

    rgb = read_rgb(ref.rgb)
    return rgb, on_colour_grid(read_depth(require_depth(ref)), rgb.shape)


def require_depth(ref: FrameRef) -> Path:
    """The frame's depth image, or :class:`DatasetError` saying why it has none."""
    if ref.depth is None:
        raise DatasetError(f"{ref.rgb}: {ref.unpaired or 'no matching depth image'}")
    return ref.depth


def frame_stem(name: str) -> str:
    """A frame's name without its image extension (only those of
    :data:`IMAGE_SUFFIXES` and :data:`DEPTH_SUFFIXES` are extensions: ``cam.v2``
    stays ``cam.v2``).

    Examples
    --------
    >>> frame_stem("cam.v2.png"), frame_stem("cam.v2"), frame_stem("0001.PNG"), frame_stem("1305031102.175304.jpg")
    ('cam.v2', 'cam.v2', '0001', '1305031102.175304')
    >>> frame_stem("0001.npy"), frame_stem("0001.tiff")
    ('0001', '0001')
    """
    for suffix in IMAGE_SUFFIXES + DEPTH_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def _images(folder: Path | None, suffixes: tuple[str, ...] = (".png",), preferred: bool = False) -> dict[str, Path]:
    """A folder's images by stem (none where there is no folder).  Two of one frame
    are refused, or with ``preferred`` the one whose extension comes first in
    ``suffixes`` is taken (a depth PNG beside the same depth as a ``.npy``)."""
    if folder is None:
        return {}
    found: dict[str, Path] = {}
    rank = {s: k for k, s in enumerate(suffixes)}
    for p in sorted(folder.iterdir()):
        if p.is_file() and p.suffix.lower() in suffixes:
            stem = frame_stem(p.name)
            if stem in found:
                if not preferred:
                    raise DatasetError(f"{folder}: two images of frame {stem}: {found[stem].name} and {p.name}")
                if rank[found[stem].suffix.lower()] <= rank[p.suffix.lower()]:
                    continue
            found[stem] = p
    return found


def _first_folder(root: Path, names: tuple[str, ...]) -> Path | None:
    return next((root / n for n in names if (root / n).is_dir()), None)


def read_split(data_dir: Path, split: str) -> list[str]:
    """Frame stems listed in ``data_dir/<split>.txt``: one exact frame name per
    line, with or without ``.png``; blank lines and ``#`` comments are skipped,
    a byte-order mark is dropped, and a name holding a path separator is refused."""
    path = Path(data_dir) / f"{split}.txt"
    if not path.is_file():
        raise DatasetError(f"{path}: split list not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    stems = []
    for number, line in enumerate(text.splitlines(), 1):
        name = line.strip()
        if not name or name.startswith("#"):
            continue
        if "/" in name or "\\" in name or name in (".", ".."):
            raise DatasetError(f"{path}, line {number}: {name!r} is not a frame name (a name, not a path: frames are looked up in rgb/)")
        stems.append(frame_stem(name))
    return stems


def list_frames(data_dir: str | Path, split: str | None = None) -> list[FrameRef]:
    """The frames of an RGB-D folder (see the module's docstring), sorted by name.

    Colour and depth of one frame share a name (``rgb/0001.png`` and
    ``depth_u16/0001.png``; ``color/000001.jpg`` and ``depth/000001.png``); where
    not one colour image has a depth image of its name and both are named by
    times, each colour image is paired with the depth image nearest in time
    within :data:`MAX_TIME_DIFFERENCE_S`.  Raises :class:`DatasetError` when the
    folder or its colour folder is missing or holds no image.  A frame whose depth
    is missing is still listed (``depth=None``, ``unpaired`` saying why) so that a
    batch can report it and go on.
    """
    root = Path(data_dir)
    if not root.exists():
        raise DatasetError(f"{root}: no such folder")
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    colour_dir = _first_folder(root, COLOUR_FOLDERS)
    if colour_dir is None:
        raise DatasetError(f"{root}: no rgb/ folder (expected the GMRPD layout rgb/, depth_u16/, label/; "
                           f"or color/ and depth/ as TUM RGB-D and Open3D record them)")
    colours = _images(colour_dir, IMAGE_SUFFIXES)
    if not colours:
        raise DatasetError(f"{colour_dir}: no PNG images (nor JPEG)")
    depth_dir = _first_folder(root, DEPTH_FOLDERS)
    depths = _images(depth_dir, DEPTH_SUFFIXES, preferred=True)
    labels = _images(root / "label") if (root / "label").is_dir() else {}
    stems = list(colours)
    if split is not None:
        stems = read_split(root, split)
        missing = [s for s in stems if s not in colours]
        if missing:
            raise DatasetError(f"{root / (split + '.txt')}: {len(missing)} listed frames have no {colour_dir.name}/ image, e.g. {missing[0]}")
    times = _times(stems, depths) if depths and not any(s in depths for s in stems) else None
    if times is None:
        def why(stem: str) -> str:
            if depth_dir is None:
                normalised = " (depth_u8/ holds GMRPD's depth scaled frame by frame to 0-255, not distances: the label generator needs "\
                    "the metric depth_u16/)" if (root / "depth_u8").is_dir() else ""
                return f"no matching depth image (no {' or '.join(f + '/' for f in DEPTH_FOLDERS)} folder beside {colour_dir.name}/){normalised}"
            other = sorted(q.name for q in depth_dir.glob(f"{glob.escape(stem)}.*") if q.suffix.lower() not in DEPTH_SUFFIXES)
            not_read = (f" ({depth_dir.name}/{other[0]} is not read: depth is read from 16-bit PNGs, TIFFs and .npy arrays)"
                        if other else "")
            return f"no matching depth image {depth_dir.name}/{stem}.png{not_read}"

        return [FrameRef(f"{s}.png", colours[s], depths.get(s), labels.get(s), unpaired="" if s in depths else why(s)) for s in stems]
    colour_ns, depth_stems, depth_ns = times
    origin = min(colour_ns.min(), depth_ns.min())  # (seconds since the first: float64 keeps them to the nanosecond)
    colour_times, depth_times = (colour_ns - origin) / 1e9, (depth_ns - origin) / 1e9
    partner = pair_by_time(colour_times, depth_times, MAX_TIME_DIFFERENCE_S)
    sorted_depth = np.sort(depth_times)
    at = np.clip(np.searchsorted(sorted_depth, colour_times), 1, len(sorted_depth)) - 1
    nearest = np.minimum(np.abs(colour_times - sorted_depth[at]), np.abs(colour_times - sorted_depth[np.minimum(at + 1, len(sorted_depth) - 1)]))
    refs = []
    for k, s in enumerate(stems):
        depth = depths[depth_stems[partner[k]]] if partner[k] >= 0 else None
        why = "" if depth else (f"no depth image within {1000 * MAX_TIME_DIFFERENCE_S:.0f} ms of it in {depth_dir.name}/ "
                                f"(the nearest: {1000 * nearest[k]:.0f} ms{', paired with another colour image' if nearest[k] <= MAX_TIME_DIFFERENCE_S else ''})")
        refs.append(FrameRef(f"{s}.png", colours[s], depth, labels.get(s), int(colour_ns[k]), why))
    return refs


def _stem_time(stem: str) -> int | None:
    """The time a file's name gives, in nanoseconds: decimal seconds (TUM RGB-D's
    ``1305031102.175304``) or 19-digit nanoseconds since 1970 (a ROS stamp); else None.

    Examples
    --------
    >>> _stem_time("1305031102.175304"), _stem_time("1700000000123456789"), _stem_time("000001")
    (1305031102175304000, 1700000000123456789, None)
    """
    whole, dot, fraction = stem.partition(".")
    if dot and whole.isdigit() and fraction.isdigit() and len(fraction) <= 9:
        return int(whole) * 1_000_000_000 + int(fraction.ljust(9, "0"))
    if len(stem) == 19 and stem.isdigit():
        return int(stem)
    return None


def _times(stems: list[str], depths: dict[str, Path]) -> tuple[np.ndarray, list[str], np.ndarray] | None:
    """The times (ns) of colour and depth images where all their names are times, else None."""
    colour = [_stem_time(s) for s in stems]
    depth_stems = list(depths)
    depth = [_stem_time(s) for s in depth_stems]
    if None in colour or None in depth:
        return None
    return np.array(colour, np.int64), depth_stems, np.array(depth, np.int64)


def pair_by_time(a: np.ndarray, b: np.ndarray, max_difference: float) -> np.ndarray:
    """For each time of ``a``, the index of its partner in ``b`` (-1: none): pairs
    one to one within ``max_difference``, the nearest first, as TUM RGB-D's
    ``associate.py`` does.

    Examples
    --------
    >>> pair_by_time(np.array([0.0, 0.033, 0.066, 0.2]), np.array([0.030, 0.001, 0.070]), 0.02).tolist()
    [1, 0, 2, -1]
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    partner = np.full(len(a), -1, np.int64)
    order = np.argsort(b, kind="stable")
    lo = np.searchsorted(b[order], a - max_difference, "left")
    hi = np.searchsorted(b[order], a + max_difference, "right")
    count = np.maximum(hi - lo, 0)
    ia = np.repeat(np.arange(len(a)), count)  # every pair within the difference
    ib = order[np.repeat(lo - np.cumsum(count) + count, count) + np.arange(count.sum())]
    gap = np.abs(a[ia] - b[ib])
    keep = np.argsort(gap, kind="stable")
    taken = np.zeros(len(b), bool)
    for i, j in zip(ia[keep].tolist(), ib[keep].tolist()):
        if partner[i] < 0 and not taken[j]:
            partner[i], taken[j] = j, True
    return partner


def _imread(path: Path) -> np.ndarray:
    """The image of a file, colour channels in RGB(A) order (:func:`~drivable.png.decode_image_bytes`)."""
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    data = np.fromfile(str(path), dtype=np.uint8)
    if data.size == 0:
        raise DatasetError(f"{path}: empty file")
    image = decode_image_bytes(data)
    if image is None:
        raise DatasetError(f"{path}: unreadable or truncated image")
    return image


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of an image, from a PNG's header without decoding it.

    Examples
    --------
    >>> import tempfile, os
    >>> f = os.path.join(tempfile.mkdtemp(), "x.png"); write_png(f, np.zeros((3, 5), np.uint8))
    >>> image_size(f)
    (5, 3)
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    with path.open("rb") as fh:
        head = fh.read(24)
    if head[:8] == PNG_SIGNATURE and len(head) == 24:
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    image = _depth_array(path, mmap_mode="r")
    return image.shape[1], image.shape[0]


def read_rgb(path: str | Path) -> np.ndarray:
    """A colour image as HxWx3 uint8 RGB: an alpha channel is dropped, a grey image
    (an infrared camera's, registered with its depth as a stereo camera's left
    imager is) has its grey in all three, and 16-bit values keep their high byte
    (as a ROS bag's ``mono8`` and 16-bit colour are read)."""
    path = Path(path)
    image = _imread(path)
    try:
        return as_colour(image)
    except ValueError as exc:
        raise DatasetError(f"{path}: {exc}") from None


def as_colour(image: np.ndarray) -> np.ndarray:
    """An image (HxW grey, HxWx1-4; 8 or 16 bits) as HxWx3 uint8 RGB, or
    ``ValueError`` naming what it is.

    >>> as_colour(np.full((2, 2), 65535, np.uint16)).shape, int(as_colour(np.full((2, 2), 65535, np.uint16)).max())
    ((2, 2, 3), 255)
    """
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    if image.dtype != np.uint8:
        raise ValueError(f"colour image must be 8-bit or 16-bit, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] in (1, 2):  # (grey, grey and alpha)
        image = image[..., 0]
    if image.ndim == 2:
        return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_GRAY2RGB)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"expected a colour (or grey) image, got shape {image.shape}")
    return image if image.shape[2] == 3 else np.ascontiguousarray(image[..., :3])


def read_depth(path: str | Path) -> np.ndarray:
    """A depth image as HxW uint16, in the camera's units (millimetres unless its
    ``depth_scale_mm`` says otherwise; 0 = no measurement): a 16-bit PNG or TIFF,
    or a ``.npy`` array of integers; floating-point depth (a
    32-bit TIFF, a float ``.npy``) is converted to millimetres
    (:func:`float_depth_mm`), and is then in the units of a camera whose
    ``depth_scale_mm`` is 1."""
    path = Path(path)
    image = _depth_array(path)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim != 2:
        raise DatasetError(f"{path}: depth must be single-channel, got shape {image.shape}")
    if image.dtype == np.uint8:
        raise DatasetError(
            f"{path}: depth is 8-bit; expected 16-bit millimetres (depth_u16/, not the normalised depth_u8/)"
        )
    if image.dtype.kind == "f":
        return float_depth_mm(image)
    if image.dtype.kind in "iu" and image.dtype != np.uint16 and image.size:  # (an array of 32- or 64-bit integers)
        lo, hi = int(image.min()), int(image.max())
        if lo < 0 or hi > np.iinfo(np.uint16).max:
            raise DatasetError(f"{path}: {image.dtype} depth from {lo} to {hi} does not fit 16 bits (0-65535 in the camera's units)")
        return image.astype(np.uint16)
    if image.dtype != np.uint16:
        raise DatasetError(f"{path}: depth must be uint16 (millimetres, or the camera's units) or floating-point metres or "
                           f"millimetres, got {image.dtype}")
    return np.ascontiguousarray(image)


def depth_encoding(path: str | Path) -> str:
    """How a depth file stores its depth, in words (``16-bit``, ``float, metres``,
    ``float, millimetres``), as :func:`read_depth` reads it."""
    image = _depth_array(Path(path), mmap_mode="r")
    if image.dtype.kind != "f":
        return f"{8 * image.dtype.itemsize}-bit"
    measured = np.isfinite(image) & (image > 0)
    if not measured.any():
        return "float, nothing measured"
    return "float, " + ("metres" if _float_in_metres(image, measured) else "millimetres")


def _depth_array(path: Path, mmap_mode: str | None = None) -> np.ndarray:
    """A depth file's array as stored: a ``.npy`` (:func:`_load_npy`), else an image."""
    return _load_npy(path, mmap_mode) if path.suffix.lower() == ".npy" else _imread(path)


def _float_in_metres(depth: np.ndarray, measured: np.ndarray) -> bool:
    """Whether floating-point depth is in metres (its median measured value at most
    :data:`FLOAT_METRES_UP_TO`), else millimetres."""
    return float(np.median(depth[measured])) <= FLOAT_METRES_UP_TO


def _load_npy(path: Path, mmap_mode: str | None = None) -> np.ndarray:
    """A ``.npy`` file's array, read as data (``allow_pickle=False``: an array of
    Python objects is refused, never unpickled)."""
    if not path.is_file():
        raise DatasetError(f"{path}: file not found")
    try:
        return np.load(path, mmap_mode=mmap_mode, allow_pickle=False)
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise DatasetError(f"{path}: not a NumPy array of numbers (it holds Python objects, which are not read)") from None
        raise DatasetError(f"{path}: unreadable .npy file ({exc})") from None
    except (OSError, EOFError) as exc:
        raise DatasetError(f"{path}: unreadable or truncated .npy file ({exc})") from None


def float_depth_mm(depth: np.ndarray) -> np.ndarray:
    """Floating-point depth as uint16 millimetres: in metres where its median measured
    value is at most :data:`FLOAT_METRES_UP_TO`, else in millimetres; NaN, infinite,
    zero, negative and beyond 65535 mm are no measurement (0).

    >>> float_depth_mm(np.array([[0.5, np.nan, 2.25, -1.0]], np.float32)).tolist()
    [[500, 0, 2250, 0]]
    >>> float_depth_mm(np.array([[500.4, 0.0, 70000.0]], np.float32)).tolist()
    [[500, 0, 0]]
    """
    measured = np.isfinite(depth) & (depth > 0)
    if not measured.any():  # (a frame without depth: the label generator names it, as it does a PNG of zeros)
        return np.zeros(depth.shape, np.uint16)
    scale = 1000.0 if _float_in_metres(depth, measured) else 1.0
    mm = np.rint(np.where(measured, depth, 0) * np.float32(scale))
    mm[mm > np.iinfo(np.uint16).max] = 0
    return mm.astype(np.uint16)


def read_label(path: str | Path, ignore_index: int | None = None) -> np.ndarray:
    """A label map as HxW uint8 with values 0 (unknown), 1 (drivable), 2 (anomaly)
    (and ``ignore_index``, when given, for pixels to leave out)."""
    path = Path(path)
    image = _imread(path)
    if image.ndim == 3:
        if not (np.all(image[..., :1] == image[..., 1:3])):
            raise DatasetError(f"{path}: label must be single-channel (0/1/2), got a colour image")
        image = image[..., 0]
    if image.dtype != np.uint8:
        raise DatasetError(f"{path}: label must be uint8, got {image.dtype}")
    allowed = [0, 1, 2] + ([] if ignore_index is None else [ignore_index])
    bad = np.setdiff1d(np.unique(image), allowed)
    if bad.size:
        hint = "" if ignore_index is not None else " (--ignore-index VALUE leaves a value out of the scores)"
        raise DatasetError(f"{path}: label holds values {bad.tolist()} outside 0 (unknown), 1 (drivable), 2 (anomaly){hint}")
    return image


TEMPORARY_GLOB = ".*.tmp"
"""Names of :func:`write_bytes`' temporary files (what a kill can leave behind)."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` atomically: a temporary file in the same folder, then a
    rename (a killed process leaves the old file or the new one, never part of
    one); the file gets the mode the user's umask gives a new file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        if exc.errno in STOPPING_ERRNOS:
            raise _disk_error(path, exc) from None
        raise DatasetError(f"{path}: cannot be written ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            if hasattr(os, "fchmod"):  # (POSIX; elsewhere the file system decides)
                os.fchmod(fh.fileno(), _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno in STOPPING_ERRNOS:
            raise _disk_error(path, exc) from None
        raise


def write_png(path: str | Path, image: np.ndarray, rgb: bool = False, params: list[int] | None = None) -> None:
    """Write a PNG atomically (a temporary file, then a rename); ``rgb`` images are
    RGB order, other colour images OpenCV's BGR.  Encoded by
    :func:`~drivable.png.encode_png` (half of OpenCV's time, smaller files), by
    OpenCV where ``params`` (OpenCV's encoder flags) are given or libdeflate is missing."""
    data = None
    if params is None:
        bgr = not rgb and image.ndim == 3 and image.shape[2] in (3, 4)
        try:
            data = encode_png(cv2.cvtColor(image, cv2.COLOR_BGRA2RGBA if image.shape[2] == 4 else cv2.COLOR_BGR2RGB) if bgr else image)
        except (ValueError, cv2.error):  # (a type or shape encode_png does not write: OpenCV's verdict below)
            data = None
    if data is None:
        ok, buf = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if rgb else image, params or [])
        if not ok:
            raise DatasetError(f"{path}: could not encode PNG")
        data = buf.tobytes()
    write_bytes(Path(path), data)


def write_json(path: str | Path, record: dict) -> None:
    """Write JSON atomically (numpy values and paths as plain JSON, NaN as null)."""
    write_bytes(Path(path), (json.dumps(jsonable(record), indent=2, allow_nan=False) + "\n").encode())


def jsonable(record: object) -> object:
    """``record`` as plain JSON values: numpy scalars and arrays, paths and
    tuples converted, NaN and infinities as None (JSON has no NaN).

    Examples
    --------
    >>> jsonable({"a": (1, np.float32(0.5)), "b": float("nan")})
    {'a': [1, 0.5], 'b': None}
    """
    if isinstance(record, dict):
        return {str(k): jsonable(v) for k, v in record.items()}
    if isinstance(record, (list, tuple)):
        return [jsonable(v) for v in record]
    if isinstance(record, (np.generic, np.ndarray)):
        return jsonable(record.tolist())
    if isinstance(record, Path):
        return str(record)
    if isinstance(record, float) and not np.isfinite(record):
        return None
    if record is None or isinstance(record, (str, int, float, bool)):
        return record
    raise TypeError(f"not JSON serialisable: {type(record)}")



EXAMPLES = "gmrpd-examples"


def example_data_dir(required: tuple[str, ...] = ("rgb", "label")) -> Path | None:
    """The five real GMRPD example frames: ``$DRIVABLE_DATA/gmrpd-examples`` when
    that variable is set, else ``../shared/data/gmrpd-examples`` next to the
    working directory or next to the project; None when none holds the
    ``required`` sub-folders."""
    candidates = []
    if os.environ.get("DRIVABLE_DATA"):
        candidates.append(Path(os.environ["DRIVABLE_DATA"]) / EXAMPLES)
    else:
        candidates.append(Path.cwd().parent / "shared" / "data" / EXAMPLES)
        candidates.append(Path(__file__).resolve().parents[3] / "shared" / "data" / EXAMPLES)
    for c in candidates:
        if all((c / r).is_dir() for r in required):
            return c
    return None
