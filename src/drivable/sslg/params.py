"""Every parameter of the label generator, in one frozen dataclass, and the modes.

The dataclass defaults are the paper's values (Sec. III-B); where the paper
gives no number, the authors' published demo supplies it (hole sizes, Hough
gaps).  Three presets:

``paper``      the method as the paper's text describes it.
``reference``  the authors' published MATLAB demo, quirks included (the labels
               of ``reference-sslg/``): one longest Hough line, the band centred
               one disparity off, row-wise normalisation of the RGB map,
               threshold 0.5 (inclusive), holes measured by their boundary,
               5x5 medians, bicubic resize of the disparity.
``default``    this project's best label generator (see README, "Default
               mode"): a robust ground plane in (u, v, disparity) space, metric
               heights, a range limit from the depth noise, missing depth as
               neutral evidence, and hysteresis on the fused map.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

from ..labels import ANOMALY_HEIGHT_MM, LARGE_ANOMALY_HEIGHT_MM

__all__ = ["SSLGParams", "MODES", "params_for_mode", "PAPER", "REFERENCE", "DEFAULT"]


@dataclass(frozen=True)
class SSLGParams:
    # --- preprocessing: crop + resize to the processing geometry
    resize: Literal["matlab", "area", "fast"] = "area"
    """``matlab``: bicubic antialiased resize of RGB and of the disparity (infinite
    where depth is invalid, spreading NaN around holes), as the demo; ``area``:
    area-averaged RGB and valid-only area average of the disparity; ``fast``:
    bilinear RGB and nearest-neighbour depth (no mixing across depth edges)."""

    # --- III-IV: v-disparity and steerable filter
    vdisparity_column_step: int = 1
    """The v-disparity map counts every this-many-th column, scaled back (2: the
    same histogram of each row from half its pixels, in half the time)."""
    steer_sigma: float = 3.0
    steer_angles_deg: tuple[float, ...] = (0.0, 45.0, 90.0)
    steer_threshold: float = 30.0

    # --- IV-V: Hough lines and their reading
    line_reading: Literal["paper", "longest"] = "paper"
    """``paper``: several lines; dominant = drivable, smallest disparity =
    infinity plane, the rest anomalies filtered by metric height (Sec. III-B);
    ``longest``: the single longest segment of the strongest Hough cell (demo)."""
    edge_detector: Literal["matlab", "opencv"] = "matlab"
    """Edges of the filtered v-disparity map before the Hough transform: a port of
    MATLAB's ``edge(.., 'canny')`` (the demo) or OpenCV's Canny (faster)."""
    min_ground_slope: float = 0.005
    """A ground line's disparity must grow downwards by more than this per row
    (Eq. 5: ``b cos(theta) / m`` per row); flatter lines (walls, Eq. 6) are
    no ground."""
    ground_line: Literal["strongest", "sloped"] = "strongest"
    """``strongest``: the strongest Hough cell is the ground (the demo); ``sloped``:
    the strongest cell whose segment rises like a ground line (Eq. 5), so that a
    wall's vertical line (Eq. 6) is never taken for the ground."""
    hough_fill_gap: float = 20.0
    hough_min_length: float = 40.0
    max_lines: int = 10

    # --- V: drivable area
    ground_model: Literal["line", "plane"] = "line"
    """``line``: band around the v-disparity line (paper); ``plane``: robust plane
    in (u, v, disparity) space and metric heights (default mode)."""
    drivable_band_px: float = 3.0
    band_offset_px: float = 0.0
    drivable_median: int = 5

    # --- VI: holes -> depth anomaly map
    hole_min: float = 25.0
    hole_max: float = 500.0
    """Holes kept in line mode: MATLAB ``bwarea`` of their boundary strictly between
    these (the demo's 25 and 500)."""
    hole_contact: float = 1.0
    """Default mode: a hole closed partly by far ground must touch the drivable
    area at least this many times as much as it touches that far ground."""

    # --- I-II: RGB anomaly map (Algorithm 1)
    rgb_sigma_scale: float = 12.0
    rgb_kernel_factor: float = 3.0
    rgb_blur_downsample: int = 1
    """Compute the wide blur of Algorithm 1 on an image this much smaller (its
    effect on R_o is far below the pixel quantisation; see ``rgb_anomaly``)."""
    rgb_work_scale: int = 1
    """Compute the whole RGB anomaly map this many times smaller and interpolate."""
    rgb_surround: Literal["image", "drivable"] = "image"
    """What a pixel's colour is compared with: the blurred whole image
    (Algorithm 1) or the blurred drivable area only (normalised convolution)."""
    exact_lab: bool = True
    rgb_normalisation: Literal["global", "row", "colour"] = "global"
    """R_f's normalisation to [0, 1]: min-max over the frame (the paper), per row
    (the demo's ``mapminmax``), or by a colour difference (``rgb_delta_e``)."""
    rgb_delta_e: float = 30.0
    """For ``colour`` normalisation: the CIELAB colour difference that counts as
    certain (R_f = 1)."""

    # --- VII: fusion (Eq. 7) and Algorithm 2
    alpha: float = 0.5
    kappa: float = 0.3
    kappa_inclusive: bool = False
    anomaly_median: int = 0
    anomaly_seed: float | None = None
    """Hysteresis: keep only anomaly components holding a pixel with
    ``M_A >= anomaly_seed`` (0.5 = one modality fully certain); None = off."""
    drivable_includes_holes: bool = False
    """Label the depth-anomaly holes drivable where they are not anomalies (demo)."""

    # --- metric geometry (beyond the paper)
    anomaly_height_mm: float = ANOMALY_HEIGHT_MM
    large_anomaly_height_mm: float = LARGE_ANOMALY_HEIGHT_MM
    range_limit: bool = True
    """Trust the ground only out to the range where the depth sensor's error
    reaches 2.5 anomaly heights (the camera's :class:`~drivable.geometry.DepthNoise`,
    :data:`~drivable.geometry.RANGE_ERROR_FACTOR`: 6.1 m for GMRPD's D415), where
    a pixel's height error stays within a third of the anomaly height (high
    mounts), and never beyond the camera's largest depth."""
    ground_fallback: bool = False
    """Default mode: where the v-disparity line fails (no line, too few pixels,
    or a plane that explains under ``min_ground_support`` of the lower half of
    the view: strong roll, steep pitch, little floor), find the ground by a
    robust plane fit in 3-D (:func:`~drivable.sslg.ground.ransac_ground_plane`)."""
    min_ground_support: float = 0.5
    min_fallback_support: float = 0.1
    """The least share of the lower half of the view the 3-D fit's plane must
    explain to be taken: planes found on sampled scenes rolled up to 25 deg explain
    0.44-1.0 of it, wrong ones (those of an upside-down camera taken as upright)
    0.005-0.03, and a frame without a trusted ground is labelled all unknown rather
    than by a wrong one."""
    plane_refine_mm: float = 0.0
    """Default mode: refit the line-seeded plane on the pixels within this many
    millimetres of it in metric height, and take the refit where it moves the
    camera's pose (0 = no refit)."""
    boundaries: bool = False
    """Default mode: raised structures longer than 2 m on the ground (walls,
    hedges, kerbs, railings) bound the drivable area and are unknown, with every
    anomaly that touches them (:mod:`~drivable.sslg.boundaries`)."""
    ground_markings: bool = False
    """Default mode: what colour alone makes an anomaly but the depth measures flat
    on the ground over more than 2 m (lane and crossing lines, tactile paving,
    long shadows) is a marking, not an anomaly (:mod:`~drivable.sslg.markings`)."""
    min_measured_around: float = 0.0
    """Default mode: an anomaly is kept only where the depth camera measured at
    least this share of the ground in view around it
    (:func:`~drivable.sslg.fusion.drop_unmeasured_anomalies`; 0 = every one).
    On GMRPD's five frames processed whole, the false anomalies in the D415's
    invalid bands had 0.07-0.53 of their ring measured, its objects 0.97-1.0; the
    426 true anomalies of 360 synthetic frames of six cameras 0.75 or more."""
    anomaly_to_contact: bool = False
    """Default mode: an anomaly reaches down to where it meets the ground
    (:func:`~drivable.sslg.fusion.extend_to_ground_contact`): the part of an
    object lower than the anomaly evidence threshold is the object too."""
    ground_profile: bool = False
    """Default mode: follow a ground that bends along the view (a ramp, a slope
    break) with a slope-limited height profile over depth
    (:func:`~drivable.sslg.ground.ground_profile`); a step is not followed."""
    plane_iterations: int = 4
    plane_seed_band_px: float = 6.0
    """Pixels within this many disparities of the v-disparity line seed the plane
    fit (wider than the drivable band: the Hough line follows the band's
    small-disparity edge, about 2 px off, and camera roll spreads the ground's
    disparity across a row)."""
    missing_depth_evidence: float = 0.5
    """D_f where the depth is missing inside the drivable area: 0.5 = no
    evidence either way, so the RGB map decides (Eq. 7)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if self.drivable_median < 0 or self.anomaly_median < 0:
            raise ValueError("median sizes must be >= 0")
        if self.rgb_blur_downsample < 1 or self.rgb_work_scale < 1:
            raise ValueError("rgb_blur_downsample and rgb_work_scale must be >= 1")


PAPER = SSLGParams(rgb_blur_downsample=4)
"""The paper as written: its parameters are :class:`SSLGParams`' defaults.  Only the
way Algorithm 1's wide Gaussian (sigma = min(h, w) / 12, 40 px at 640x480) is
computed differs: on a 4x smaller image, as reference mode does, ten times faster;
the labels agree with the full-resolution blur's on at least 99.9 % of every
frame's pixels (77 frames: the five real GMRPD ones and 72 synthetic ones)."""

REFERENCE = replace(
    PAPER,
    resize="matlab",
    line_reading="longest",
    band_offset_px=1.0,
    rgb_normalisation="row",
    kappa=0.5,
    kappa_inclusive=True,
    anomaly_median=5,
    drivable_includes_holes=True,
    rgb_blur_downsample=4,
    exact_lab=False,
    range_limit=False,
)

DEFAULT = replace(
    PAPER,
    ground_model="plane",
    resize="fast",
    vdisparity_column_step=2,
    line_reading="longest",
    ground_line="sloped",
    edge_detector="opencv",
    rgb_work_scale=2,
    rgb_blur_downsample=2,
    exact_lab=False,
    rgb_surround="drivable",
    rgb_normalisation="colour",
    rgb_delta_e=40.0,
    anomaly_median=5,
    anomaly_seed=0.5,
    hole_contact=0.25,
    ground_fallback=True,
    boundaries=True,
    ground_markings=True,
    plane_refine_mm=50.0,
    ground_profile=True,
    anomaly_to_contact=True,
    min_measured_around=0.67,
)

MODES: dict[str, SSLGParams] = {"default": DEFAULT, "reference": REFERENCE, "paper": PAPER}


def params_for_mode(mode: str, **overrides: object) -> SSLGParams:
    """The preset of ``mode`` with any field overridden by keyword.

    Examples
    --------
    >>> params_for_mode("reference").kappa, params_for_mode("default", kappa=0.4).kappa
    (0.5, 0.4)
    """
    try:
        base = MODES[mode]
    except KeyError:
        raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}") from None
    return replace(base, **overrides) if overrides else base
