"""Depth registered to the colour image: a depth camera's image seen from the
colour camera beside it.

A depth image taken by a camera next to the colour camera (a RealSense's stereo
pair, a Kinect's infrared camera, a time-of-flight sensor beside an RGB one) is
brought into the colour image from both cameras' intrinsics and the rigid motion
between them: each depth pixel is deprojected at its depth (the pinhole of
Eq. 4), moved into the colour camera and projected.  RealSense SDK recordings
(:mod:`~drivable.realsense`) and ROS bags (:mod:`~drivable.streams`, with the
motion from the bag's ``/tf_static``) use it.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from .kernels import rectangles_min

__all__ = ["Intrinsics", "Calibration", "align_depth_to_colour", "check_ros_intrinsics", "intrinsics_of_camera_info", "quaternion_matrix",
           "pinhole", "transform_between", "undistorted", "on_colour_grid", "rectified_as_recorded", "border_shift_px"]

MILLIMETRES = 0.001
"""Depth units (metres per unit) of depth in millimetres."""


@dataclass(frozen=True)
class Intrinsics:
    """One stream's pinhole intrinsics (pixels) and its distortion (``model``: the
    RealSense SDK's names, or ROS's ``plumb_bob`` / ``rational_polynomial``)."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "none"
    coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def distorts_projection(self) -> bool:
        """Whether projecting into this stream applies the Brown-Conrady distortion
        (the SDK's inverse model only undistorts when deprojecting)."""
        return any(self.coeffs) and "inverse" not in self.model.lower()


@dataclass(frozen=True)
class Calibration:
    """What aligning depth to colour needs: both intrinsics, the rigid motion from
    the depth camera to the colour camera (``p_c = rotation @ p_d + translation_m``)
    and the depth unit."""

    depth: Intrinsics
    colour: Intrinsics
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    depth_units_m: float = MILLIMETRES


def align_depth_to_colour(depth_raw: np.ndarray, calib: Calibration, colour_z: bool = False) -> np.ndarray:
    """Depth registered to the colour image (uint16, in the recording's depth units,
    0 = none), the method of the RealSense SDK's ``rs2::align``: the top-left and
    bottom-right corners of every valid depth pixel are deprojected at its depth
    (Eq. 4), moved into the colour camera and projected; every colour pixel of the
    rectangle between them (rounded as the SDK rounds) takes that depth, the
    nearest one where several depth pixels land; rectangles reaching outside the
    colour image are dropped.  The value kept is the depth camera's own Z, as the
    SDK's, or with ``colour_z`` the colour camera's Z of the pixel's centre (as ROS's
    ``depth_image_proc/register`` keeps it: the depth of the colour camera's pinhole).

    Examples
    --------
    Two identical cameras side by side (10 cm apart) see a wall at 2 m shifted by
    ``f b / Z`` = 5 pixels:

    >>> i = Intrinsics(40, 30, 100.0, 100.0, 19.5, 14.5)
    >>> cal = Calibration(i, i, translation_m=np.array([-0.1, 0.0, 0.0]))
    >>> a = align_depth_to_colour(np.full((30, 40), 2000, np.uint16), cal)
    >>> int(a[15, 20]), bool(a[15, 36:].any()), bool(a[15, :34].all())
    (2000, False, True)
    """
    d, c = calib.depth, calib.colour
    if depth_raw.shape != (d.height, d.width):
        raise ValueError(f"depth image is {depth_raw.shape[1]}x{depth_raw.shape[0]}, its stream info says {d.width}x{d.height}")
    flat = np.flatnonzero(depth_raw)
    raw = depth_raw.ravel()[flat]
    v, u = np.divmod(flat.astype(np.int32), np.int32(d.width))
    z = raw.astype(np.float32) * np.float32(calib.depth_units_m)
    (x0, y0), (x1, y1), z_colour = _corners(u, v, z, calib)
    if colour_z:
        raw = np.clip(np.rint(z_colour / np.float32(calib.depth_units_m)), 1, np.iinfo(np.uint16).max - 1).astype(np.uint16)
    # (C's truncation of x + 0.5 is >= 0 from x > -1; compared as floats, NaN and far-off corners are outside, never wrapped)
    inside = (x0 > -1) & (y0 > -1) & (x1 < c.width) & (y1 < c.height) & (z_colour > 0)
    x0, y0, x1, y1 = (a[inside].astype(np.int32) for a in (x0, y0, x1, y1))
    raw = raw[inside]
    out = np.full(c.height * c.width, np.iinfo(np.uint16).max, np.uint16)
    rectangles_min(out, y0 * np.int32(c.width) + x0, x1 - x0, y1 - y0, raw, c.width)
    out[out == np.iinfo(np.uint16).max] = 0
    return out.reshape(c.height, c.width)


def _corners(u: np.ndarray, v: np.ndarray, z: np.ndarray, calib: Calibration):
    """Colour pixels (plus a half, float32) of the top-left and
    bottom-right corners of depth pixels ``u, v`` at depth ``z``, and the colour
    camera's Z of their centres: the pixel's centre ray is rotated once, its
    half-pixel offsets are one constant vector."""
    d = calib.depth
    rot = calib.rotation.astype(np.float32)
    xn = (u.astype(np.float32) - np.float32(d.ppx)) / np.float32(d.fx)
    yn = (v.astype(np.float32) - np.float32(d.ppy)) / np.float32(d.fy)
    centre = rot[:, 0:1] * xn + rot[:, 1:2] * yn + rot[:, 2:3]  # R (x, y, 1)
    half = rot @ np.array([0.5 / d.fx, 0.5 / d.fy, 0.0], np.float32)  # R (half a pixel, half a pixel, 0)
    t = calib.translation_m.astype(np.float32)[:, None]
    z_colour = z * centre[2] + t[2]
    return (_project(z * (centre - half[:, None]) + t, calib.colour), _project(z * (centre + half[:, None]) + t, calib.colour),
            z_colour)


def _project(q: np.ndarray, c: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of camera points ``q`` (3xN), plus a half (float32: C's cast of
    them truncates): Brown-Conrady's radial and tangential distortion where the
    stream has it (``rational_polynomial``: OpenCV's eight-coefficient radial ratio)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = q[0] / q[2], q[1] / q[2]
    if c.distorts_projection():
        k1, k2, p1, p2, k3, k4, k5, k6 = (np.float32(k) for k in (tuple(c.coeffs) + (0.0,) * 8)[:8])
        r2 = x * x + y * y
        f = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        if c.model == "rational_polynomial":
            f = f / (1 + k4 * r2 + k5 * r2 * r2 + k6 * r2 * r2 * r2)
        x, y = x * f + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * f + 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
    return x * np.float32(c.fx) + np.float32(c.ppx + 0.5), y * np.float32(c.fy) + np.float32(c.ppy + 0.5)


SUPPORTED_DISTORTION = ("", "none", "plumb_bob", "rational_polynomial")
"""ROS ``camera_info`` distortion models registration handles (a fisheye's
``equidistant`` is refused by name)."""


def intrinsics_of_camera_info(msg) -> Intrinsics:
    """A ROS ``sensor_msgs/CameraInfo`` (ROS 1 ``K``/``D`` or ROS 2 ``k``/``d``) as :class:`Intrinsics`."""
    k = [float(x) for x in getattr(msg, "K", getattr(msg, "k", []))]
    dist = tuple(float(x) for x in getattr(msg, "D", getattr(msg, "d", [])))
    return Intrinsics(int(msg.width), int(msg.height), k[0], k[4], k[2], k[5], str(msg.distortion_model), dist or (0.0,) * 5)


def check_ros_intrinsics(intr: Intrinsics, source: str) -> Intrinsics:
    """``intr`` where registration can use it; ``ValueError`` naming ``source`` where
    its camera matrix or distortion model cannot be."""
    if not (intr.fx > 0 and intr.fy > 0 and intr.width > 0 and intr.height > 0):
        raise ValueError(f"{source}: camera_info is not a camera's (fx {intr.fx}, fy {intr.fy}, {intr.width}x{intr.height})")
    if intr.model not in SUPPORTED_DISTORTION and any(intr.coeffs):
        raise ValueError(f"{source}: distortion model {intr.model!r} is not supported ({', '.join(SUPPORTED_DISTORTION[2:])})")
    return intr


def pinhole(intr: Intrinsics) -> Intrinsics:
    """The camera of ``intr``'s matrix and size without its lens distortion."""
    return Intrinsics(intr.width, intr.height, intr.fx, intr.fy, intr.ppx, intr.ppy)


def on_colour_grid(depth: np.ndarray, colour_shape: tuple[int, ...]) -> np.ndarray:
    """A depth image registered to colour but on a coarser or finer pixel grid of the
    same field of view (an OAK-D's depth aligned to its RGB camera: 1280x720 for
    1920x1080 colour), resampled onto the colour image's grid: nearest neighbour,
    pixel centres aligned (colour pixel ``u`` takes depth at ``(u + 0.5) w_d / w_c - 0.5``),
    the camera's own measurements, none blended.  Only for exactly the colour's
    aspect ratio (``w_c h_d == h_c w_d``); any other size is returned as it is, for
    the frame's size check to name (unregistered depth of another camera: 848x480
    beside 1280x720 colour is 0.6 % off).

    Examples
    --------
    >>> on_colour_grid(np.array([[1, 2], [3, 4]], np.uint16), (4, 4, 3)).tolist()
    [[1, 1, 2, 2], [1, 1, 2, 2], [3, 3, 4, 4], [3, 3, 4, 4]]
    >>> on_colour_grid(np.zeros((480, 848), np.uint16), (720, 1280)).shape
    (480, 848)
    """
    h, w = colour_shape[:2]
    hd, wd = depth.shape[:2]
    if (hd, wd) == (h, w) or w * hd != h * wd:
        return depth
    return cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST_EXACT)


def rectified_as_recorded(colour: np.ndarray, depth: np.ndarray, lens: Intrinsics | None) -> tuple[np.ndarray, np.ndarray]:
    """Colour and the depth registered to it as recorded: the depth on the colour's
    grid (:func:`on_colour_grid`), and both rectified to the pinhole of ``lens``
    where the colour camera distorts (colour bilinear, depth nearest; a depth of
    another size is left for the frame's size check to name)."""
    depth = on_colour_grid(depth, colour.shape)
    if lens is None:
        return colour, depth
    if depth.shape == colour.shape[:2]:
        depth = undistorted(depth, lens)
    return undistorted(colour, lens, nearest=False), depth


def undistorted(image: np.ndarray, intr: Intrinsics, *, nearest: bool = True) -> np.ndarray:
    """An image of a camera with lens distortion resampled to :func:`pinhole` of it
    (as ROS's ``image_proc`` rectifies a monocular image): nearest neighbour for
    depth (never mixed across an edge; 0 where nothing maps), bilinear for
    colour; the image itself where the camera has no distortion."""
    if not any(intr.coeffs):
        return image
    if image.shape[:2] != (intr.height, intr.width):
        raise ValueError(f"image is {image.shape[1]}x{image.shape[0]}, its camera info says {intr.width}x{intr.height}")
    map_x, map_y = _undistortion_maps(intr)
    return cv2.remap(image, map_x, map_y, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def _opencv_lens(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """``intr``'s camera matrix and distortion coefficients as OpenCV reads them."""
    k = np.array([[intr.fx, 0, intr.ppx], [0, intr.fy, intr.ppy], [0, 0, 1]])
    n = next((n for n in (5, 8, 12, 14) if n >= len(intr.coeffs)), 14)  # (the lengths OpenCV reads; 5 for plumb_bob)
    return k, np.array((tuple(intr.coeffs) + (0.0,) * n)[:n], float)


def border_shift_px(intr: Intrinsics) -> float:
    """How far (pixels) :func:`undistorted` moves the image's border at most: each of
    64 points along each side against where the pinhole camera of ``intr`` sees it.

    >>> border_shift_px(Intrinsics(640, 480, 500.0, 500.0, 320.0, 240.0, "plumb_bob", (-0.3, 0.1, 0.0, 0.0, 0.0)))
    99.9
    """
    w, h = intr.width, intr.height
    edge = np.concatenate([np.stack([np.linspace(0, w - 1, 64), np.full(64, y)], 1) for y in (0, h - 1)]
                          + [np.stack([np.full(64, x), np.linspace(0, h - 1, 64)], 1) for x in (0, w - 1)])
    k, coeffs = _opencv_lens(intr)
    ideal = cv2.undistortPoints(edge.reshape(-1, 1, 2), k, coeffs, P=k).reshape(-1, 2)
    return round(float(np.nanmax(np.hypot(*(ideal - edge).T))), 1)


@functools.lru_cache(maxsize=8)
def _undistortion_maps(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    k, coeffs = _opencv_lens(intr)
    maps = cv2.initUndistortRectifyMap(k, coeffs, None, k, (intr.width, intr.height), cv2.CV_32FC1)
    for m in maps:
        m.flags.writeable = False
    return maps


def quaternion_matrix(q) -> np.ndarray:
    """The rotation of a unit quaternion (an object with ``x, y, z, w``)."""
    x, y, z, w = (float(getattr(q, k)) for k in "xyzw")
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


Motion = tuple[np.ndarray, np.ndarray]
"""``(R, t)``: ``p_to = R @ p_from + t`` (metres)."""


def transform_between(transforms: Mapping[tuple[str, str], Motion], source: str, target: str) -> Motion | None:
    """The motion taking points in frame ``source`` to frame ``target`` through a
    tree of transforms, None where no chain of them joins the two.

    ``transforms[(parent, child)]`` is ROS's ``TransformStamped`` of ``child`` in
    ``parent`` (``p_parent = R p_child + t``), as ``/tf_static`` holds them.

    Examples
    --------
    >>> I = np.eye(3)
    >>> tf = {("base", "depth"): (I, np.array([0.0, 0.0, 0.0])), ("base", "colour"): (I, np.array([0.015, 0.0, 0.0]))}
    >>> R, t = transform_between(tf, "depth", "colour")
    >>> t.round(3).tolist()
    [-0.015, 0.0, 0.0]
    """
    edges: dict[str, list[tuple[str, np.ndarray]]] = {}
    for (parent, child), (rot, t) in transforms.items():
        up = np.eye(4)
        up[:3, :3], up[:3, 3] = rot, t
        edges.setdefault(child, []).append((parent, up))  # child -> parent
        edges.setdefault(parent, []).append((child, np.linalg.inv(up)))
    seen = {source: np.eye(4)}  # frame -> the motion from source to it
    todo = deque([source])
    while todo:
        frame = todo.popleft()
        if frame == target:
            m = seen[frame]
            return m[:3, :3].copy(), m[:3, 3].copy()
        for other, step in edges.get(frame, ()):
            if other not in seen:
                seen[other] = step @ seen[frame]
                todo.append(other)
    return None
