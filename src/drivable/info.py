"""``drivable info SOURCE``: what drivable sees in a folder or a bag before it labels
thousands of its frames.  It reports how the frames are read (layout, pairing, topics,
registration), which camera is taken and from where, and what the first frame says
when it is labelled: the share of valid depth, its median distance and the camera's
height and pitch above the ground found.  Depth units that are wrong show as a
camera metres too high, or as depth outside the camera's range; a wrong focal
length shows as a wrong pitch."""

from __future__ import annotations

import math

from collections import Counter

import numpy as np

from .cameras import CameraChoice
from .dataset import DatasetError, FrameRef, depth_encoding
from .geometry import CameraModel, FrameGeometry
from .noise import NoiseMeasurement, ground_noise, noise_unknown

__all__ = ["folder_lines", "bag_lines", "camera_lines", "first_frame_lines", "invalid_bands", "band_note", "HIGHEST_MOUNT_M"]

HIGHEST_MOUNT_M = 2.5
"""Above this a camera is not a wheelchair's or a ground robot's (the mountings tested
reach 2 m): the depth units or the focal length are more likely wrong."""
BAND_NOTE_MIN_SHARE = 0.01
"""Invalid bands are noted where a crop without them would leave out at least this
share of the processed part (GMRPD's own crop holds 0.2 %: two columns)."""


def folder_lines(root, refs: list[FrameRef]) -> list[str]:
    """How a folder's frames are read: where colour and depth lie, how they pair."""
    colours = Counter(r.rgb.suffix.lower().lstrip(".").upper() for r in refs)
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(colours.items()))
    paired = [r for r in refs if r.depth is not None]
    depth_dir = "none"
    if paired:
        depths = Counter(r.depth.suffix.lower().lstrip(".").upper() for r in paired)
        try:  # (a PNG of depth is 16-bit, or its frame is named when read)
            encoding = depth_encoding(paired[0].depth) if set(depths) != {"PNG"} else ""
        except DatasetError:
            encoding = "unreadable"
        depth_dir = (f"{paired[0].depth.parent.name}/ ({', '.join(f'{n} {k}' for k, n in sorted(depths.items()))}"
                     + (f", the first {encoding}" if encoding else "") + ")")
    by_time = any(r.stamp_ns is not None for r in refs)
    lines = [f"folder {root}: colour in {refs[0].rgb.parent.name}/ ({kinds}), depth in {depth_dir}; "
             + ("paired by time (the names are times), within 20 ms" if by_time else "paired by name")]
    unpaired = [r for r in refs if r.depth is None]
    lines.append(f"frames: {len(refs)}, {len(paired)} with depth"
                 + (f"; without: {len(unpaired)}, the first {unpaired[0].rgb.name}: {unpaired[0].unpaired}" if unpaired else ""))
    labelled = sum(r.label is not None for r in refs)
    splits = [s for s in ("train", "val", "test") if (root / f"{s}.txt").is_file()]
    if labelled or splits:
        lines.append(f"hand labels: {labelled} frames in label/" + (f"; split lists: {', '.join(splits)}" if splits else ""))
    return lines


def bag_lines(path, stream) -> list[str]:
    """How a bag's frames are read: its topics, and how depth comes to colour."""
    if stream.calibration is None:
        how = "registered to colour as recorded"
    elif stream.info_topic is None:  # (a RealSense SDK recording)
        how = "aligned to colour here from the recording's stream calibration, as the SDK aligns"
    else:
        how = "registered to colour here, from both camera_info and the transform between the cameras"
    lines = [f"bag {path}: colour {stream.rgb_topic}, depth {stream.depth_topic} ({how}), camera_info {stream.info_topic or 'none'}"]
    if stream.depth_lens is not None:
        lines.append(f"depth lens: {stream.depth_lens.model} distortion undone before registration")
    if stream.colour_lens is not None:
        lines.append(f"colour lens: {stream.colour_lens.model} distortion; colour and depth rectified to the pinhole of K")
    return lines


def camera_lines(choice: CameraChoice) -> list[str]:
    """The camera taken, where it comes from, and the processing geometry."""
    c, g = choice.camera, choice.geometry
    cx, cy = c.principal_point
    across, down = (math.degrees(2 * math.atan(n / (2 * f))) for n, f in ((c.width, c.fx), (c.height, c.fy_px)))
    lines = [f"camera: {c.name} ({choice.source})",
             f"  {c.width}x{c.height}, fx {c.fx:.1f} fy {c.fy or c.fx:.1f} ({across:.0f} x {down:.0f} deg), principal point "
             f"({cx:.1f}, {cy:.1f}), depth unit {c.depth_scale_mm:g} mm, valid {c.min_depth_mm / 1000:g}-{c.max_depth_mm / 1000:g} m",
             f"processing: {g.crop_shape[1]}x{g.crop_shape[0]} of {g.full_width}x{g.full_height} at {g.proc_width}x{g.proc_height}"]
    if c.mounted_roll:
        from .orientation import turn_words

        lines.append(f"  mounted {turn_words(c.mounted_roll)}: frames are labelled turned upright, their outputs lie on them as recorded")
    if choice.warning:
        lines.append(f"warning: {choice.warning}")
    return lines


def first_frame_lines(name: str, rgb: np.ndarray, depth_mm: np.ndarray, choice: CameraChoice) -> tuple[list[str], bool]:
    """The first frame's depth and the ground the label generator finds in it (default
    mode); and whether it can be labelled.  Depth mostly outside the camera's range
    or a camera implausibly high says which flag to look at."""
    from .geometry import RANGE_ERROR_FACTOR, FrameError, size_mismatch
    from .orientation import turned_camera
    from .sslg import generate_label, params_for_mode
    from .sslg.pipeline import HEIGHT_NOISE_SIGMAS

    camera: CameraModel = choice.camera
    valid = camera.valid_depth(depth_mm) if depth_mm.shape == rgb.shape[:2] else None
    if valid is None:
        return [f"first frame {name}: {size_mismatch(rgb.shape[:2], depth_mm.shape)}"], False
    share = float(valid.mean())
    median = float(np.median(depth_mm[valid])) / 1000 if valid.any() else float("nan")
    lines = [f"first frame {name}: {100 * share:.0f} % of its depth valid, median {median:.2f} m"]
    if share < 0.2:
        lines.append(f"  warning: most depth lies outside the camera's range ({camera.min_depth_mm / 1000:g}-"
                     f"{camera.max_depth_mm / 1000:g} m): are the depth units right (--depth-scale MM_PER_UNIT)?")
    try:
        result = generate_label(rgb, depth_mm, params_for_mode("default"), camera, choice.geometry)
    except FrameError as exc:
        return lines + band_note(valid, camera, choice.geometry) + [f"  cannot be labelled: {exc}"], False
    pose = result.camera_pose
    turned, turn, turned_pose = _turned_hint(rgb, depth_mm, choice, result)
    lines += band_note(valid, turned_camera(camera, turn) if turn else camera, choice.geometry)  # (the ground's side as it looks mounted)
    if result.status != "ok" or "height_m" not in pose:
        return lines + [f"  no ground found{' as taken' if turn else ''}: {result.message or result.status}"] + turned, True
    pitch, roll = (round(pose.get(k, float("nan")), 1) + 0.0 for k in ("pitch_deg", "roll_deg"))  # (no "-0.0")
    n = len(result.anomalies)
    lines.append(f"  ground found{' as taken' if turn else ''} ({result.ground_method}): the camera {pose['height_m']:.2f} m above it, "
                 f"pitched {pitch:.1f} deg, rolled {roll:.1f} deg; {100 * float((result.label == 1).mean()):.0f} % drivable, "
                 f"{n} {'anomaly' if n == 1 else 'anomalies'}" + ("; the frame turned shows the ground better (the warning below)" if turn else ""))
    if turn:  # (the ground the frame shows turned is the one the camera stands above: its height sets the range and the checks)
        pose = turned_pose
    params = params_for_mode("default")
    reach = float("inf") if not params.range_limit else camera.noise.height_range_mm(params.anomaly_height_mm / HEIGHT_NOISE_SIGMAS, 1000 * pose["height_m"], camera)
    reach = min(reach, camera.noise.max_range_mm(RANGE_ERROR_FACTOR * params.anomaly_height_mm, camera), camera.max_depth_mm)
    lines.append(f"  ground trusted out to {reach / 1000:.1f} m: its depth noise there still tells a {params.anomaly_height_mm / 10:g} cm "
                 f"anomaly from the ground, seen from {'the height the frame turned shows' if turn else 'this height'} "
                 f"(the camera's depth reaches {camera.max_depth_mm / 1000:g} m)")
    if not turn:  # (a ground the frame shows better turned is not the one to measure the depth's noise on)
        lines += _noise_lines(result, camera, choice.geometry)
    if pose["height_m"] > HIGHEST_MOUNT_M:
        lines.append(f"  warning: a camera over {HIGHEST_MOUNT_M:g} m above the ground: are the depth units (--depth-scale) "
                     "and the focal length right?")
    return lines + turned, True


def _noise_lines(result, camera: CameraModel, geometry: FrameGeometry) -> list[str]:
    noise = ground_noise(result, camera, geometry)
    if noise is None:
        return []
    measured, law = noise
    lines = [f"  depth noise on the ground: {measured:.1f} mm at 1 m, growing with the distance squared "
             f"(measured on the drivable area; the camera's error law: {law:.1f} mm)"]
    if law > 0 and NoiseMeasurement(measured, law, 1).noisier:  # (the rule label takes a measured law by; none: no law to compare)
        if noise_unknown(camera):  # (label measures it itself on a few frames and takes it)
            advice = ("label measures it on a few frames and takes the law it measures, as --depth-noise "
                      f"quadratic:{measured:.1f} would (the camera's preset, --camera, gives its own)")
        else:
            advice = f"give --depth-noise quadratic:{measured:.1f} (or the camera's preset, --camera)"
        lines.append(f"  warning: the depth is {measured / law:.1f}x noisier on the ground than the camera's error law says, so the "
                     f"ground is trusted too far and its noise becomes anomalies: {advice}")
    return lines


BAND_SHARE = 0.8
"""A column (or a row on the ground's side) with less valid depth than this share of
the frame's median column (row) belongs to an invalid band of the depth camera.
The D415's bands are ragged: GMRPD's frames score 81.2 mIoU processed whole, 82.0 in
the crop that half the median gives for the first frame, 88.4 in the one 0.8 gives."""


MAX_BAND_SHARE = 0.15
"""A band is at most this share of the frame's width (height) at each side: GMRPD's
D415 has 5-9 % at its sides and 4 % at its bottom; a wider run of rows without depth
is the sky or the far view (a camera upside down seen as upright), no band."""


def invalid_bands(valid: np.ndarray, ground_side: str = "bottom") -> tuple[int, int, int, int]:
    """The part of a frame outside its depth camera's invalid bands: ``(row0, row1,
    col0, col1)`` (end exclusive), with the columns at either side and the rows at
    the ``ground_side`` (``bottom``, or ``top`` for a camera mounted upside down;
    the other side is the sky's) that hold less than :data:`BAND_SHARE` of the
    median column's (row's) valid depth cut away.

    >>> v = np.ones((20, 40), bool); v[:, :3] = False; v[18:] = False; v[:, 37:] = (np.arange(20) < 3)[:, None]
    >>> invalid_bands(v)
    (0, 18, 3, 37)
    >>> v[12:] = False  # (8 rows of 20: the sky or the far view, no band)
    >>> invalid_bands(v)
    (0, 20, 3, 37)
    """
    def inside(profile: np.ndarray) -> tuple[int, int]:
        low = profile < BAND_SHARE * np.median(profile)
        if low.all():
            return 0, profile.size
        start, end = int(np.argmin(low)), int(np.argmin(low[::-1]))  # (the low run at either end)
        widest = int(MAX_BAND_SHARE * profile.size)  # (wider: the sky, or what lies beyond the range, not a band)
        return (start if start <= widest else 0), profile.size - (end if end <= widest else 0)

    c0, c1 = inside(valid.mean(axis=0))
    rows = valid[:, c0:c1].mean(axis=1)
    r0, r1 = inside(rows)
    return (0, r1, c0, c1) if ground_side == "bottom" else (r0, valid.shape[0], c0, c1)


def _invalid_bands_as_mounted(valid: np.ndarray, mounted_roll: int) -> tuple[int, int, int, int]:
    """:func:`invalid_bands` of a camera mounted at ``mounted_roll``, its ground's side
    where it lies on its frames (found on the frame turned upright, the crop turned back).

    >>> v = np.ones((40, 20), bool); v[:3] = False; v[:, 18:] = False  # (on its right side: the ground at the right)
    >>> _invalid_bands_as_mounted(v, 90)
    (3, 40, 0, 18)
    """
    if not mounted_roll:
        return invalid_bands(valid, "bottom")
    from .sslg.mounting import turned, turned_box

    upright = turned(valid, mounted_roll)
    r0, r1, c0, c1 = invalid_bands(upright, "bottom")
    x, y, w, h = turned_box([c0, r0, c1 - c0, r1 - r0], upright.shape, -mounted_roll)
    return y, y + h, x, x + w


def band_note(valid: np.ndarray, camera: CameraModel, geometry: FrameGeometry) -> list[str]:
    """A note where the first frame's depth has invalid bands inside the processed
    crop: they are labelled unknown (a hand labeller names their ground by its look),
    and the ``--crop`` that leaves them out."""
    r0, r1, c0, c1 = _invalid_bands_as_mounted(valid, camera.mounted_roll)
    g0, g1, h0, h1 = geometry.row_start, geometry.row_stop, geometry.col_start, geometry.col_stop
    crop = max(r0, g0), min(r1, g1), max(c0, h0), min(c1, h1)
    if crop == (g0, g1, h0, h1) or not (crop[0] < crop[1] and crop[2] < crop[3]):
        return []
    h, w = valid.shape
    cut = 1 - (crop[1] - crop[0]) * (crop[3] - crop[2]) / ((g1 - g0) * (h1 - h0))
    if cut < BAND_NOTE_MIN_SHARE:  # (a band a few pixels wide at an edge of the crop: nothing to leave out)
        return []
    return [f"  note: the depth camera measures little in {100 * cut:.0f} % of the processed part of this {w}x{h} frame "
            f"(its invalid bands): those pixels are labelled unknown. To leave them out, give --crop {' '.join(map(str, crop))}"]


def _turned_hint(rgb: np.ndarray, depth_mm: np.ndarray, choice: CameraChoice, result) -> tuple[list[str], int, dict]:
    """A warning where the first frame turned (by 180 deg or a quarter) shows its
    ground and as taken far less (:func:`~drivable.orientation.judge_frame`): the
    camera may be mounted another way than taken, as ``label`` judges on five
    frames; that turn (0: none); and the camera's pose above the ground the turned
    frame shows (empty for none)."""
    from .orientation import judge_frame, orientation_flag, roll_off_mounting, turn_words, turned_camera
    from .sslg import generate_label, params_for_mode

    params = params_for_mode("default")
    judgement = judge_frame(lambda t: result if t == 0 else generate_label(rgb, depth_mm, params, turned_camera(choice.camera, t),
                                                                          choice.geometry), choice.camera)
    turn = judgement.only
    if not turn:
        return [], 0, {}
    other, roll = judgement.results[turn], (choice.camera.mounted_roll + turn) % 360
    pose = other.camera_pose
    flag = orientation_flag(roll)
    as_taken = f"{100 * judgement.shares[0]:.0f} %"
    if judgement.shares[0] == 0 and result.ok and np.any(result.label == 1):  # (a ground found, but rolled as no camera mounted so stands)
        as_taken += f", its ground rolled {abs(roll_off_mounting(result.camera_pose, choice.camera)):.0f} deg: a wall, or a camera mounted another way"
    return [f"  warning: turned by {turn} deg, this frame shows the ground: the camera {pose['height_m']:.2f} m above it, "
            f"pitched {pose['pitch_deg']:.1f} deg, {100 * judgement.shares[turn]:.0f} % drivable (as taken: "
            f"{as_taken}). If the camera is mounted {turn_words(roll)}, label with {flag}; label finds it "
            f"where most of five frames show this and nothing (no flag, no mounted_roll in its camera file) says how the camera is mounted"], turn, pose