"""Each compiled kernel of the label generator against its numpy twin, on the maps
of a real frame (:mod:`drivable.kernels`), single-threaded.

    python benchmarks/bench_kernels.py [--data DIR] [--repeats 7]

Prints a Markdown table: ms per call of the numba kernel and of its numpy twin
(the minimum over ``--repeats`` runs of 20 calls, the two alternating), their ratio, and whether the
two gave the same numbers.  A kernel slower than its twin is a kernel to drop.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import timeit  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from drivable import generate_label, params_for_mode  # noqa: E402
from drivable.dataset import example_data_dir, list_frames, read_depth, read_rgb  # noqa: E402
from drivable.geometry import D415, GMRPD_GEOMETRY, disparity_camera  # noqa: E402
from drivable import kernels  # noqa: E402
from drivable.sslg.ground import PROFILE_BAND_MM, PROFILE_BIN_MM, PROFILE_MAX_SLOPE_DEG, height_above_ground  # noqa: E402
from drivable.sslg.lines import _edges_for_hough  # noqa: E402
from drivable.sslg.matlab_compat import _BWAREA_LUT, _interleaved_matrix, _resize_axis0, _resize_matrix  # noqa: E402
from drivable.sslg.fusion import _contact_starts  # noqa: E402
from drivable.sslg.prepare import _lookup_tables, _matlab_disparity_table, _nearest_indices  # noqa: E402
from drivable.sslg.rgb_anomaly import lab_image  # noqa: E402


def kernel_arguments(data: Path) -> dict[str, tuple]:
    """The arguments each kernel's loop takes in the label generator, from the first frame of ``data``."""
    ref = list_frames(data)[0]
    rgb, depth = read_rgb(ref.rgb), read_depth(ref.depth)
    res = generate_label(rgb, depth, params_for_mode("default"))
    d, h, region = res.frame.disparity, res.height_mm, res.anomaly_region
    ground = d * np.float32(0.9)
    crop = GMRPD_GEOMETRY.crop(depth)  # (sampled at the nearest pixels of the processing size, as default mode does)
    nearest = _nearest_indices(crop.shape[0], GMRPD_GEOMETRY.proc_height), _nearest_indices(crop.shape[1], GMRPD_GEOMETRY.proc_width)
    p = res.plane
    along = np.float32(p.a) * np.arange(d.shape[1], dtype=np.float32) + np.float32(p.c)
    down = np.float32(p.b) * np.arange(d.shape[0], dtype=np.float32)
    v, u = np.nonzero(res.drivable[::6, ::6] & np.isfinite(d[::6, ::6]))
    fit = (u * 6.0, v * 6.0, d[::6, ::6][v, u].astype(np.float64), 4, 0.3, kernels.MAD_TO_SIGMA, kernels.INLIER_SIGMAS)
    bw = _edges_for_hough(res.vdisparity_filtered)  # (what Hough reads)
    y, x = np.nonzero(bw)
    theta = np.deg2rad(np.arange(-90.0, 90.0))
    q = int(np.ceil(np.hypot(*bw.shape)))
    a50, dmin = np.float32(50.0), np.float32(8.0)
    return {
        "ground_and_height": (kernels._ground_and_height_loop, kernels._ground_and_height_numpy,
                              d, along, down, np.linspace(0, 0.2, 4000).astype(np.float32), np.float32(50.0), np.float32(800.0)),
        "lookup_depth": (kernels._lookup_depth_loop, kernels._lookup_depth_numpy,
                         crop, *_lookup_tables(disparity_camera(D415, GMRPD_GEOMETRY)), *nearest),
        "row_histograms": (kernels._row_histograms_loop, kernels._row_histograms_numpy,
                           res.frame.disparity_int, int(res.frame.disparity_int.max()) + 1, 2),
        "robust_plane_fit": (kernels._robust_plane_fit_loop, kernels._robust_plane_fit_numpy, *fit),
        "profile_walk": (kernels._profile_walk_loop, kernels._profile_walk_numpy, *profile_inputs(res, d)),
        "hough_votes": (kernels._hough_votes_loop, kernels._hough_votes_numpy,
                        x.astype(np.float64), y.astype(np.float64), np.cos(theta), np.sin(theta), float(-q), 2 * q + 1),
        "clipped_inside": (kernels._clipped_inside_loop, kernels._clipped_inside_numpy, h, region, np.float32(0.02), np.float32(0.5)),
        "ground_within": (kernels._ground_within_loop, kernels._ground_within_numpy, h, ground, a50, dmin),
        "closure_and_reach": (kernels._closure_and_reach_loop, kernels._closure_and_reach_numpy,
                              res.drivable, d, ground, h, dmin, a50),
        "label_lookup": (kernels._label_lookup_loop, kernels._label_lookup_numpy, *components_and_table(res.drivable)),
        "ring_counts": (kernels._ring_counts_loop, kernels._ring_counts_numpy, *rings(res.drivable)),
        "without_last_runs": (kernels._without_last_runs_loop, kernels._without_last_runs_numpy,
                              cv2.Canny(res.vdisparity_filtered.view(np.uint8) * 255, 50, 150, L2gradient=True) > 0),
        "rounded_disparity": (kernels._rounded_disparity_loop, kernels._rounded_disparity_numpy,
                              np.where(np.isfinite(d), d, np.inf).astype(np.float64)),
        "window_sums": (kernels._window_sums_loop, kernels._window_sums_numpy, *outer_boundaries(res.drivable), _BWAREA_LUT),
        "row_minmax": (kernels._row_minmax_loop, kernels._row_minmax_numpy, res.rgb_anomaly_original, region),
        "squared_distance": (kernels._squared_distance_loop, kernels._squared_distance_numpy, *lab_and_blur(res.frame.rgb)),
        "lookup_u16": (kernels._lookup_u16_loop, kernels._lookup_u16_numpy,
                       _matlab_disparity_table(disparity_camera(D415, GMRPD_GEOMETRY)), GMRPD_GEOMETRY.crop(depth)),
        "canny_maxima": (kernels._canny_maxima_loop, kernels._canny_maxima_numpy, *canny_gradients(res.vdisparity_filtered), 0.1, 0.3),
        "level_counts": (kernels._level_counts_loop, kernels._level_counts_numpy, canny_gradients(res.vdisparity_filtered)[2], 63),
        "within_row_bands": (kernels._within_row_bands_loop, kernels._within_row_bands_numpy, res.frame.disparity_int,
                             *(np.linspace(5, 60, d.shape[0]) + k for k in (-3.0, 3.0))),
        "sparse_rows": (kernels._sparse_rows_loop, kernels._sparse_rows_numpy, *row_pass(GMRPD_GEOMETRY.crop(rgb))),
        "sparse_rows, columns": (kernels._sparse_rows_loop, kernels._sparse_rows_numpy, *column_pass(GMRPD_GEOMETRY.crop(rgb))),
        "contact_walk": (kernels._contact_walk_loop, kernels._contact_walk_numpy, *contact_starts(res)),
        "alike_components": (kernels._alike_components_loop, kernels._alike_components_numpy, *raised_grid(res)),
    }


def raised_grid(res) -> tuple:
    """Default mode's raised structures on their 2x2 grid, with the grid's disparity, as the boundaries split them."""
    from drivable.labels import ANOMALY_HEIGHT_MM
    from drivable.sslg.boundaries import DEPTH_STEP, _pooled

    with np.errstate(invalid="ignore"):
        raised = _pooled((res.height_mm >= ANOMALY_HEIGHT_MM) & ~res.drivable)
    return raised, _pooled(res.frame.disparity), np.float32(DEPTH_STEP)


def contact_starts(res) -> tuple:
    """Default mode's walk down to the ground: the starts below the frame's anomalies, the maps and a mask."""
    view = disparity_camera(D415, GMRPD_GEOMETRY)
    anomaly = res.label == 2
    rows, cols, d, alive, reach = _contact_starts(anomaly, res.frame.disparity, res.ground_disparity, D415, view.fb,
                                                  view.fy_px / GMRPD_GEOMETRY.scale[0] * 50.0, 3.0)
    return rows[alive], cols[alive], d[alive], reach[alive], res.frame.disparity, res.ground_disparity, anomaly.copy()


def profile_inputs(res, d: np.ndarray) -> tuple:
    """Default mode's ground profile: heights and depths on every 3rd pixel, and the walk's settings."""
    sub = d[::3, ::3]
    height = height_above_ground(sub, res.plane.disparity(d.shape, 3), res.plane.normal_and_height(D415, GMRPD_GEOMETRY)[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.float32(disparity_camera(D415, GMRPD_GEOMETRY).fb) / sub
    reach = PROFILE_BAND_MM + np.tan(np.radians(PROFILE_MAX_SLOPE_DEG)) * 6000.0
    return (height, depth, reach, 6000.0, PROFILE_BIN_MM, int(np.ceil(reach)) + 1, 64, PROFILE_BAND_MM,
            np.tan(np.radians(PROFILE_MAX_SLOPE_DEG)) * PROFILE_BIN_MM + 5.0, 22)


def row_pass(image: np.ndarray) -> tuple:
    """Reference mode's row pass of the colour crop: its matrix and the crop's rows, read
    where they lie, as uint8, rounded to uint8 (as MATLAB rounds after each pass)."""
    m = _resize_matrix(image.shape[0], GMRPD_GEOMETRY.proc_height).astype(np.float32)
    return m.indptr, m.indices, m.data, image.reshape(image.shape[0], -1), GMRPD_GEOMETRY.proc_height, True


def column_pass(image: np.ndarray) -> tuple:
    """Its column pass: the interleaved matrix over the row pass's columns (transposed)."""
    rows = _resize_axis0(image, GMRPD_GEOMETRY.proc_height, np.float32)
    k = _interleaved_matrix(image.shape[1], GMRPD_GEOMETRY.proc_width, 3, np.dtype(np.float32).str)
    return k.indptr, k.indices, k.data, cv2.transpose(rows.reshape(rows.shape[0], -1)), k.shape[0], True


def canny_gradients(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gradients and normalised magnitude MATLAB's Canny takes of the filtered v-disparity map."""
    image = mask.astype(np.float64)
    dx, dy = cv2.Sobel(image, cv2.CV_64F, 1, 0), cv2.Sobel(image, cv2.CV_64F, 0, 1)
    mag = np.hypot(dx, dy)
    return dx, dy, mag / max(mag.max(), 1e-12)


def lab_and_blur(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame's Lab image and a blurred copy (what Algorithm 1 compares), at the processing size."""
    lab = lab_image(rgb, exact=False)
    return lab, cv2.GaussianBlur(lab, (0, 0), 20.0)


def outer_boundaries(drivable: np.ndarray) -> tuple[np.ndarray, int]:
    """The outer boundary of every region that is not drivable, labelled (what reference mode measures by bwarea)."""
    contours, hierarchy = cv2.findContours((~drivable).view(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    labels = np.zeros(drivable.shape, np.int32)
    outer = [c for c, h in zip(contours, hierarchy[0]) if h[3] == -1]
    for k, c in enumerate(outer, start=1):
        labels[c[:, 0, 1], c[:, 0, 0]] = k
    return labels, len(outer)


def rings(drivable: np.ndarray) -> tuple:
    """The components of what is not drivable, their dilated labels, and two masks to count on their rings."""
    n, comp = cv2.connectedComponents((~drivable).view(np.uint8), connectivity=8)
    dilated = cv2.dilate(comp.astype(np.uint16), np.ones((3, 3), np.uint8))
    return dilated, comp, n, drivable, np.ones(drivable.shape, bool)


def components_and_table(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every other 8-connected component of what is not ``mask``, as a table, and the labels."""
    n, labels = cv2.connectedComponents((~mask).view(np.uint8), connectivity=8)
    return np.arange(n) % 2 == 1, labels


def same(a, b) -> bool:
    if isinstance(a, tuple):
        return all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and (np.array_equal(a, b, equal_nan=True) or np.allclose(a, b, rtol=1e-9, equal_nan=True))
    return a == b or (np.isfinite(a) and abs(a - b) <= 1e-9 * abs(a))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=example_data_dir())
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    if not kernels.numba_enabled():
        print("numba is not installed (pip install -e '.[fast]') or DRIVABLE_NUMBA=0: nothing to compare", file=sys.stderr)
        return 1
    cv2.setNumThreads(1)
    import numba

    print(f"numba {numba.__version__}, one frame of {args.data}; ms per call, minimum of {args.repeats} runs of 20 calls\n")
    print("| kernel | numba | numpy | numpy / numba | the same numbers |")
    print("|---|---|---|---|---|")
    for name, (loop, twin, *call) in kernel_arguments(args.data).items():
        compiled = kernels._compiled(loop)
        agree = same(compiled(*call), twin(*call))
        runs: list[list[float]] = [[], []]
        for _ in range(args.repeats):  # (alternating: the machine's load falls on both alike)
            for k, f in enumerate((compiled, twin)):
                runs[k].append(timeit.timeit(lambda f=f: f(*call), number=20) / 20 * 1000)
        ms = [min(r) for r in runs]
        print(f"| {name} | {ms[0]:.3f} | {ms[1]:.3f} | {ms[1] / ms[0]:.1f} | {'yes' if agree else 'NO'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
