"""Stage VII of Fig. 3: fusion of the anomaly maps (Eq. 7) and the final
segmentation label generator (Algorithm 2); beyond the paper, each anomaly
carried down to where it stands on the ground.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import CameraModel
from ..labels import ANOMALY, ANOMALY_HEIGHT_MM, DRIVABLE
from ..kernels import contact_walk
from ..masks import bounding_slices, check_mask, hysteresis
from . import matlab_compat as mc

__all__ = ["fuse_anomaly_maps", "final_label", "extend_to_ground_contact", "drop_unmeasured_anomalies"]


def fuse_anomaly_maps(rgb_final: np.ndarray, depth_final: np.ndarray, *, alpha: float = 0.5) -> np.ndarray:
    """Eq. (7): ``M_A = alpha * R_f + (1 - alpha) * D_f``.

    Examples
    --------
    >>> fuse_anomaly_maps(np.array([1.0, 0.0]), np.array([0.2, 0.6]), alpha=0.5).tolist()
    [0.6000000238418579, 0.30000001192092896]
    """
    if np.shape(rgb_final) != np.shape(depth_final):
        raise ValueError(f"R_f {np.shape(rgb_final)} and D_f {np.shape(depth_final)} differ in shape")
    fused = cv2.addWeighted(np.asarray(rgb_final, np.float32), alpha, np.asarray(depth_final, np.float32), 1.0 - alpha, 0.0)
    return fused.reshape(np.shape(rgb_final))


def final_label(
    fused: np.ndarray,
    drivable: np.ndarray,
    *,
    kappa: float = 0.3,
    inclusive: bool = False,
    median_size: int = 0,
    seed: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 2: anomaly where ``M_A > kappa``, else drivable where ``M_D``, else unknown.

    ``inclusive`` uses ``>=`` (the reference demo); ``median_size > 1`` cleans the
    anomaly mask with a zero-padded median first (the demo uses 5); ``seed``
    keeps only the anomaly components that hold a pixel with ``M_A >= seed``
    (hysteresis: a component needs one pixel that one modality is sure of).
    Returns ``(label uint8, anomaly mask)``.

    Examples
    --------
    >>> fused = np.array([[0.1, 0.4, 0.2]]); drivable = np.array([[True, True, False]])
    >>> final_label(fused, drivable, kappa=0.3)[0].tolist()
    [[1, 2, 0]]
    """
    drivable = check_mask(drivable, "drivable", np.shape(fused))
    anomaly = fused >= kappa if inclusive else fused > kappa
    if median_size > 1:
        anomaly = mc.medfilt2_binary(anomaly, median_size)
    if seed is not None:
        anomaly = hysteresis(anomaly, fused >= seed)
    label = drivable.view(np.uint8) * np.uint8(DRIVABLE)  # (UNKNOWN is 0: a product, a tenth of a masked assignment's time)
    label[anomaly] = ANOMALY
    return label, anomaly


MEASURED_RING_PX = 7
"""Width of the ring around an anomaly on which :func:`drop_unmeasured_anomalies`
counts the measured depth (processing pixels: 1 % of a 640-pixel-wide frame),
3 pixels out from it."""


def drop_unmeasured_anomalies(anomaly: np.ndarray, measured: np.ndarray, ground_view: np.ndarray, *,
                              min_share: float, ring_px: int = MEASURED_RING_PX, gap_px: int = 3) -> np.ndarray:
    """The anomaly mask without its 8-connected components around which the depth
    camera measured less than ``min_share`` of the ground in view.

    A stereo camera's depth is sparse where its two views barely overlap (the
    invalid bands at a frame's sides) and on surfaces it can hardly match; the
    few depths it returns there are its weakest matches, and their heights are
    noise, not objects.  An object on the ground stands on measured ground: the
    ring of ``ring_px`` pixels around it, ``gap_px`` pixels out (a depth camera
    loses the pixels at an object's edges: a time-of-flight camera drops its
    mixed pixels, a stereo camera's occlusion shadow lies beside it) and counted
    only where ``ground_view`` (the trusted ground's part of the image: not the
    sky, not beyond the range), is mostly ``measured``; the component's own
    pixels are not counted (a black or glossy object without depth is found by
    its hole).  A component whose ring holds no ground in view is kept.

    Examples
    --------
    >>> a = np.zeros((30, 30), bool); a[5:9, 5:9] = True; a[20:24, 20:24] = True
    >>> measured = np.ones((30, 30), bool); measured[14:, 14:] = False; measured[20:24, 20:24] = True
    >>> kept = drop_unmeasured_anomalies(a, measured, np.ones((30, 30), bool), min_share=0.5)
    >>> bool(kept[6, 6]), bool(kept[21, 21])
    (True, False)
    """
    anomaly = check_mask(anomaly, "anomaly")
    if not anomaly.any() or min_share <= 0:
        return anomaly
    roi = bounding_slices(anomaly, margin=ring_px + gap_px)
    a = anomaly[roi]
    n, comp = cv2.connectedComponents(a.view(np.uint8), connectivity=8)
    label_type = np.uint16 if n < 65536 else np.float32
    near = cv2.dilate(comp.astype(label_type), np.ones((2 * (gap_px + ring_px) + 1,) * 2, np.uint8))  # (the largest label within reach)
    rim = cv2.dilate(a.view(np.uint8), np.ones((2 * gap_px + 1,) * 2, np.uint8)).view(bool)
    ring = ~rim & (near > 0) & ground_view[roi]
    around = np.bincount(near[ring].astype(np.int64), minlength=n)
    seen = np.bincount(near[ring & measured[roi]].astype(np.int64), minlength=n)
    stays = ~((around > 0) & (seen < min_share * around))
    stays[0] = False
    if stays[1:].all():
        return anomaly
    out = anomaly.copy()
    out[roi] = stays[comp]
    return out


CONTACT_SIGMAS = 3.0
"""An anomaly is carried down to the ground only from a pixel this many depth
errors in front of the ground behind it (an object's face, not a blob of noise)."""


def extend_to_ground_contact(
    anomaly: np.ndarray,
    disparity: np.ndarray,
    ground_disparity: np.ndarray,
    camera: CameraModel,
    *,
    fb: float,
    row_focal_px: float,
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM,
    min_sigmas: float = CONTACT_SIGMAS,
) -> np.ndarray:
    """The anomaly mask carried down, column by column, to where each anomaly
    stands on the ground (default mode, beyond the paper).

    An object is an anomaly as a whole, but the evidence of Eq. 7 only marks its
    parts well above the ground: the lowest few centimetres of a box have too
    little height to pass ``kappa``, and a band at its foot is left drivable.  Yet
    an object standing at depth ``Z`` reaches down to the image row where the
    ground lies at ``Z`` (its contact row, where the ground's disparity equals
    the object's).  Below the lowest anomaly pixel of every column (disparity
    ``d``), each pixel down to that row joins the anomaly while it shows the
    object's face rather than the ground behind it: its disparity is nearer
    ``d`` than the ground's, or it has none.  Only from a lowest pixel at least
    ``min_sigmas`` depth errors of ``camera`` (its :class:`~drivable.geometry.DepthNoise`)
    in front of the ground behind it, and no further than the image height of
    ``anomaly_height_mm`` at ``Z`` (the part below the evidence is lower than
    that).  A flat anomaly (a colour find) has its contact row where it lies
    and gains nothing.

    ``fb`` is the disparity map's ``f b`` (``disparity = fb / Z``),
    ``row_focal_px`` the focal length in rows of the map.

    Examples
    --------
    A box's face at disparity 50 whose evidence stops at row 3, over a ground
    whose disparity grows by one a row and reaches 50 at row 6:

    >>> from drivable.geometry import D415
    >>> g = np.tile(np.arange(44.0, 52.0)[:, None], (1, 1)); d = g.copy(); d[:6] = 50.0
    >>> a = np.zeros((8, 1), bool); a[:4] = True
    >>> extend_to_ground_contact(a, d, g, D415, fb=75340.0, row_focal_px=951.0)[:, 0].astype(int).tolist()
    [1, 1, 1, 1, 1, 1, 0, 0]
    """
    anomaly = check_mask(anomaly, "anomaly")
    rows, cols, d, alive, reach = _contact_starts(anomaly, disparity, ground_disparity, camera, fb, row_focal_px * anomaly_height_mm,
                                                  min_sigmas)
    out = anomaly.copy()
    return contact_walk(rows[alive], cols[alive], d[alive], reach[alive], disparity, ground_disparity, out)


def _contact_starts(anomaly: np.ndarray, disparity: np.ndarray, ground_disparity: np.ndarray, camera: CameraModel, fb: float,
                    reach_mm_px: float, min_sigmas: float) -> tuple[np.ndarray, ...]:
    """:func:`extend_to_ground_contact`'s starting pixels (the lowest of every
    column's run of anomaly): rows, columns, disparity, whether each stands
    ``min_sigmas`` depth errors in front of the ground behind it, and how many
    rows down it may reach (``reach_mm_px`` = row focal length x height, over Z)."""
    roi = bounding_slices(anomaly, margin=0)  # (anomalies are small: their box only)
    box = anomaly[roi] if roi is not None else anomaly[:0, :0]
    below = np.zeros_like(box)
    below[:-1] = box[1:]
    rows, cols = np.divmod(np.flatnonzero(box & ~below), max(box.shape[1], 1))
    if roi is not None:
        rows, cols = rows + roi[0].start, cols + roi[1].start
    d, ground = disparity[rows, cols].astype(np.float64), ground_disparity[rows, cols].astype(np.float64)
    sigma = camera.noise.disparity_sigma(d, camera, fb)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = fb / d
        alive = (d > 0) & np.isfinite(z) & (d - ground >= min_sigmas * sigma)
        reach = np.where(alive, reach_mm_px / z, 0.0) + 1.0
    return rows, cols, d, alive, reach
