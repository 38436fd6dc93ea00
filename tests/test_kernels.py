"""The compiled kernels (numba) against their numpy twins, and the label generator
with and without them."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

from drivable import generate_label, params_for_mode
from drivable.geometry import D415, GMRPD_GEOMETRY, disparity_camera
from drivable import kernels
from drivable.sslg.prepare import _lookup_tables, prepare_frame

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'drivable[fast]')")


@pytest.fixture
def use_numba():
    """Call ``use_numba(True/False)`` to switch the kernels for the rest of the test."""
    with contextlib.ExitStack() as stack:
        yield lambda on: stack.enter_context(kernels.numba_switched(on))


def both(loop, twin, *args):
    return kernels._compiled(loop)(*args), twin(*args)


def disparity_with_gaps(seed: int = 0, shape=(60, 80)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = (rng.random(shape, np.float32) * 90).astype(np.float32)
    d[rng.random(shape) < 0.1] = np.nan
    d[0, :5] = [0.0, -3.0, np.inf, 1e-6, 89.999]
    return d


def test_the_switch_keeps_the_numpy_twins(use_numba):
    use_numba(False)
    assert not kernels.numba_enabled()
    use_numba(True)
    assert kernels.numba_enabled()


@pytest.mark.parametrize("with_lift", [False, True])
def test_ground_and_height_is_the_same_in_numba_and_numpy(with_lift):
    d = disparity_with_gaps()
    lift = np.linspace(0, 0.3, 1000).astype(np.float32) if with_lift else np.zeros(1, np.float32)
    along = np.float32(0.01) * np.arange(80, dtype=np.float32) + np.float32(-4.0)
    down = np.float32(0.2) * np.arange(60, dtype=np.float32)
    (g1, h1), (g2, h2) = both(kernels._ground_and_height_loop, kernels._ground_and_height_numpy,
                              d, along, down, lift, np.float32(50.0), np.float32(500.0))
    np.testing.assert_array_equal(g1, g2)
    np.testing.assert_array_equal(h1, h2)  # (NaN where the other is NaN)
    assert np.isnan(h1[0, :2]).all() and np.isnan(h1[np.isnan(d)]).all()


def test_ground_and_height_knows_the_answer_on_a_tilted_plane():
    """A plane's own disparity is at height 0, twice it at half the camera's height."""
    rows, cols = np.mgrid[0:40, 0:50].astype(np.float32)
    plane = (0.02, 0.3, 2.0)
    ground = np.float32(0.02) * cols + np.float32(0.3) * rows + np.float32(2.0)
    for on in (True, False):
        for d, expected in ((ground, 0.0), (2 * ground, 300.0)):
            with kernels.numba_switched(on):
                g, h = kernels.ground_and_height(d, plane, 600.0)
            np.testing.assert_allclose(g, ground, atol=1e-5)
            np.testing.assert_allclose(h, expected, atol=1e-3)


def test_lookup_depth_is_the_same_in_numba_and_numpy():
    tables = _lookup_tables(disparity_camera(D415, GMRPD_GEOMETRY))
    depth = np.random.default_rng(1).integers(0, 65536, (48, 64)).astype(np.uint16)
    depth[0, :3] = [0, 65535, 10001]
    whole = np.arange(48, dtype=np.int32), np.arange(64, dtype=np.int32)
    (d1, r1, t1), (d2, r2, t2) = both(kernels._lookup_depth_loop, kernels._lookup_depth_numpy, depth, *tables, *whole)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(r1, r2)
    assert t1 == t2 == r2.max()
    crop, rows, cols = depth[5:40, 3:60], np.array([0, 0, 7, 34], np.int32), np.arange(56, -1, -3, dtype=np.int32)
    (d1, r1, t1), (d2, r2, t2) = both(kernels._lookup_depth_loop, kernels._lookup_depth_numpy, crop, *tables, rows, cols)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(r1, np.take(tables[1], crop[np.ix_(rows, cols)]))  # (the crossings of rows and cols)
    assert t1 == t2 and d1.shape == (4, 19)
    with pytest.raises(ValueError, match="index"):
        kernels.lookup_depth(crop, *tables, rows=np.array([35], np.int32))
    with pytest.raises(ValueError, match="uint16"):
        kernels.lookup_depth(depth.astype(np.int32), *tables)


@pytest.mark.parametrize("step", [1, 2, 3])
def test_row_histograms_are_the_same_in_numba_and_numpy(step):
    rng = np.random.default_rng(2)
    values = rng.integers(-3, 40, (30, 47)).astype(np.int32)
    values[10:20] = np.repeat(rng.integers(-3, 40, (10, 8)), 6, axis=1)[:, :47]  # (runs of one value, as disparities have)
    a, b = both(kernels._row_histograms_loop, kernels._row_histograms_numpy, values, 35, step)
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float32 and a.shape == (30, 35)
    assert a.sum() == np.count_nonzero((values[:, ::step] >= 0) & (values[:, ::step] < 35))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_ground_profile_walk_is_the_same_in_numba_and_numpy(dtype):
    rng = np.random.default_rng(23)
    depth = rng.uniform(500, 7000, (90, 120)).astype(dtype)
    ramp = np.where(depth > 3000, (depth - 3000) * np.tan(np.radians(4.0)), 0.0)
    height = (ramp + rng.normal(0, 8, depth.shape)).astype(dtype)
    height[rng.random(depth.shape) < 0.2] = rng.uniform(-400, 400)  # (objects, lower ground)
    depth[rng.random(depth.shape) < 0.05] = np.nan
    height[:3] = np.round(height[:3])  # (ties: medians of an even count)
    args = dict(reach=120.0 + np.tan(np.radians(6.0)) * 6000.0, max_depth=6000.0, bin_mm=200.0, offset=752, units=64, band=100.0,
                step=np.tan(np.radians(6.0)) * 200.0 + 5.0, min_pixels=22)
    a, b = both(kernels._profile_walk_loop, kernels._profile_walk_numpy, height, depth, *args.values())
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert a[1].size > 20 and a[2].max() > 100  # (bins taken, the ramp followed)
    empty = both(kernels._profile_walk_loop, kernels._profile_walk_numpy, height, np.full_like(depth, np.nan), *args.values())
    assert all(r[1].size == 0 for r in empty)


@pytest.mark.parametrize("label_type", [np.uint16, np.float32])
def test_ring_counts_are_the_same_in_numba_and_numpy(label_type):
    import cv2

    rng = np.random.default_rng(24)
    n, comp = cv2.connectedComponents((rng.random((60, 80)) < 0.3).view(np.uint8), connectivity=8)
    dilated = cv2.dilate(comp.astype(label_type), np.ones((3, 3), np.uint8))
    first, second = rng.random(comp.shape) < 0.5, np.ones(comp.shape, bool)
    a, b = both(kernels._ring_counts_loop, kernels._ring_counts_numpy, dilated, comp, n, first, second)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert a[1].sum() == np.count_nonzero((dilated > 0) & (comp == 0)) and a[0][0] == a[1][0] == 0


def test_the_last_runs_are_cleared_alike_in_numba_and_numpy():
    mask = np.random.default_rng(25).random((40, 30)) < 0.6
    mask[0], mask[1], mask[2, :] = True, False, np.arange(30) < 7  # (a full row, an empty one, a run from the left edge)
    a, b = both(kernels._without_last_runs_loop, kernels._without_last_runs_numpy, mask)
    np.testing.assert_array_equal(a, b)
    assert not a[0].any() and not a[2].any() and (a <= mask).all() and a.sum() < mask.sum()


def test_the_robust_plane_fit_finds_the_plane_through_outliers_in_both():
    rng = np.random.default_rng(3)
    u, v = rng.uniform(0, 640, 5000), rng.uniform(200, 480, 5000)
    d = 0.002 * u + 0.1 * v - 5.0 + rng.normal(0, 0.2, u.size)
    d[:800] += rng.uniform(3, 30, 800)  # things standing on the ground
    args = (u, v, d, 4, 0.3, kernels.MAD_TO_SIGMA, kernels.INLIER_SIGMAS)
    (c1, s1, n1), (c2, s2, n2) = both(kernels._robust_plane_fit_loop, kernels._robust_plane_fit_numpy, *args)
    np.testing.assert_allclose(c1, c2, rtol=1e-9, atol=1e-12)
    assert s1 == pytest.approx(s2, rel=1e-9) and n1 == n2
    assert np.all(np.abs(c1 - [0.002, 0.1, -5.0]) < [2e-4, 2e-4, 0.05]), c1
    assert s1 == pytest.approx(0.2, rel=0.1) and 4000 < n1 < 4300  # (the outliers left out)


def test_a_degenerate_plane_fit_is_none_in_both(use_numba):
    u = np.arange(10.0)
    for on in (True, False):
        use_numba(on)
        assert kernels.robust_plane_fit(u, u, u) is None  # (all points on one line: singular)


def test_the_label_generator_gives_the_same_labels_with_and_without_numba(real_frames, use_numba):
    params = params_for_mode("default")
    for name, f in list(real_frames.items())[:3]:
        use_numba(True)
        fast = generate_label(f["rgb"], f["depth"], params)
        use_numba(False)
        slow = generate_label(f["rgb"], f["depth"], params)
        np.testing.assert_array_equal(fast.label, slow.label, err_msg=name)
        np.testing.assert_allclose(fast.height_mm, slow.height_mm, atol=1e-3, err_msg=name)
        assert fast.camera_pose == pytest.approx(slow.camera_pose, rel=1e-6)
        frame = prepare_frame(f["rgb"], f["depth"], params)
        np.testing.assert_array_equal(fast.frame.disparity_int, frame.disparity_int)


def test_hough_votes_are_the_same_in_numba_and_numpy_and_a_line_peaks():
    from drivable.sslg import matlab_compat as mc

    bw = np.zeros((120, 90), bool)
    rows = np.arange(10, 110)
    bw[rows, (0.5 * rows + 7).astype(int)] = True  # a line of 100 pixels
    bw[np.random.default_rng(4).random(bw.shape) < 0.02] = True  # and scattered points
    theta, rho = mc._theta_rho(bw.shape)
    y, x = np.nonzero(bw)
    t = np.deg2rad(theta)
    a, b = both(kernels._hough_votes_loop, kernels._hough_votes_numpy, x.astype(float), y.astype(float),
                np.cos(t), np.sin(t), float(rho[0]), rho.size)
    np.testing.assert_array_equal(a, b)
    assert a.sum() == x.size * theta.size  # (every point votes once at every angle)
    r_idx, t_idx = mc.houghpeak(a)
    assert a[r_idx, t_idx] >= 60 and abs(theta[t_idx] - np.degrees(np.arctan2(-0.5, 1))) <= 2.0, (a[r_idx, t_idx], theta[t_idx])


@pytest.mark.parametrize("missing", [0.5, np.nan])
def test_clipped_inside_is_the_same_in_numba_and_numpy(missing):
    values = disparity_with_gaps(5) * np.float32(3) - np.float32(40)  # (negative, above 1 after scaling, NaN, inf)
    region = np.random.default_rng(5).random(values.shape) < 0.7
    a, b = both(kernels._clipped_inside_loop, kernels._clipped_inside_numpy, values, region, np.float32(0.02), np.float32(missing))
    np.testing.assert_array_equal(a, b)
    assert (a[~region] == 0).all() and np.nanmin(a) >= 0 and np.nanmax(a) <= 1



def test_the_drivable_and_closure_masks_are_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(7)
    height = (rng.normal(0, 80, (60, 80))).astype(np.float32)
    height[rng.random(height.shape) < 0.1] = np.nan
    ground = disparity_with_gaps(7) * np.float32(0.3)
    disparity = disparity_with_gaps(8) * np.float32(0.3)
    drivable = rng.random(height.shape) < 0.5
    for d_min in (0.0, 8.0, np.inf):
        a, b = both(kernels._ground_within_loop, kernels._ground_within_numpy, height, ground, np.float32(50), np.float32(d_min))
        np.testing.assert_array_equal(a, b)
        (c1, r1), (c2, r2) = both(kernels._closure_and_reach_loop, kernels._closure_and_reach_numpy,
                                  drivable, disparity, ground, height, np.float32(d_min), np.float32(50))
        np.testing.assert_array_equal(c1, c2)
        np.testing.assert_array_equal(r1, r2)
        if d_min == 8.0:  # (a range limit inside the data: both masks hold some pixels, not all)
            assert 0 < a.sum() < a.size and 0 < c1.sum() < c1.size and 0 < r1.sum() < r1.size



def test_a_kernel_numba_cannot_compile_falls_back_to_its_twin(monkeypatch, use_numba):
    from numba.core.errors import TypingError

    use_numba(True)

    def refuses(*args):
        raise TypingError("no such type here")

    monkeypatch.setattr(kernels, "_compiled", lambda loop: refuses)
    monkeypatch.setattr(kernels, "_NOT_COMPILED", {})
    values = np.random.default_rng(10).integers(-1, 9, (6, 7)).astype(np.int32)
    with pytest.warns(RuntimeWarning, match="could not compile _row_histograms_loop"):
        counts = kernels.row_histograms(values, 8)
    np.testing.assert_array_equal(counts, kernels._row_histograms_numpy(values, 8, 1))
    assert "_row_histograms_loop" in kernels._NOT_COMPILED
    kernels.row_histograms(values, 8)  # (warned once; the twin from then on)


def test_warm_up_compiles_every_kernel_the_label_generator_calls(real_frames, use_numba):
    """After ``warm_up`` a stream's first frame compiles nothing (numba compiles once
    per type signature: read-only tables, int32 or float32, are types of their own)."""
    use_numba(True)
    kernels.warm_up()
    loops = [v for k, v in vars(kernels).items() if k.endswith("_loop")]
    before = {loop: set(kernels._compiled(loop).signatures) for loop in loops}
    assert all(before.values())
    f = next(iter(real_frames.values()))
    for mode in ("default", "reference", "paper"):
        generate_label(f["rgb"], f["depth"], params_for_mode(mode))
    for loop in loops:
        assert set(kernels._compiled(loop).signatures) == before[loop], loop.__name__


def test_the_plane_fit_refuses_points_that_are_not_finite(use_numba):
    u = np.arange(20.0)
    for on in (True, False):
        use_numba(on)
        with pytest.raises(ValueError, match="finite"):
            kernels.robust_plane_fit(u, u % 4, np.where(u > 10, np.nan, u))


def test_label_lookup_is_the_same_in_numba_and_numpy_and_refuses_labels_beyond_its_table(use_numba):
    import cv2

    mask = np.random.default_rng(11).random((60, 80)) < 0.4
    n, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    table = np.random.default_rng(12).random(n) < 0.5
    (a, bad_a), (b, bad_b) = both(kernels._label_lookup_loop, kernels._label_lookup_numpy, table, labels)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, table[labels])
    assert bad_a == bad_b == 0
    for on in (True, False):
        use_numba(on)
        with pytest.raises(ValueError, match="outside the table"):
            kernels.label_lookup(table[:-1], labels)


def test_rounded_disparity_is_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(14)
    d = rng.normal(20, 15, (50, 70))
    d[rng.random(d.shape) < 0.05] = np.inf
    d[rng.random(d.shape) < 0.05] = -np.inf
    d[rng.random(d.shape) < 0.05] = np.nan
    d[0, :6] = [0.5, -0.5, 1.5, 2.4999999, -1e-9, 0.0]
    (f1, r1), (f2, r2) = both(kernels._rounded_disparity_loop, kernels._rounded_disparity_numpy, d)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(r1, r2)
    assert r1[0, :6].tolist() == [1, -1, 2, 2, 0, 0] and np.isnan(f1[0, [1, 4, 5]]).all()


def test_window_sums_are_the_same_in_numba_and_numpy_and_measure_bwarea():
    import cv2

    from drivable.sslg import matlab_compat as mc

    mask = np.random.default_rng(15).random((40, 50)) < 0.3
    n, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=4)
    labels[labels % 2 == 0] = 0  # (sets that may touch diagonally: the largest label owns a shared window)
    a, b = both(kernels._window_sums_loop, kernels._window_sums_numpy, labels, n - 1, mc._BWAREA_LUT)
    np.testing.assert_array_equal(a, b)
    square = np.zeros((10, 10), np.int32)
    square[2:6, 3:7] = 1
    assert kernels.window_sums(square, 1, mc._BWAREA_LUT)[1] == 16.0  # (bwarea of a 4x4 square)


def test_row_minmax_is_the_same_in_numba_and_numpy():
    x = (np.random.default_rng(17).random((30, 40)) * 900).astype(np.float32)
    x[3] = 7.0  # (a flat row: 0)
    a, b = both(kernels._row_minmax_loop, kernels._row_minmax_numpy, x, np.zeros((0, 0), bool))
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float64 and (a[3] == 0).all() and a.min() == 0 and a.max() == 1
    inside = np.random.default_rng(18).random(x.shape) < 0.6  # (kept inside a region, 0 outside: R_f of reference mode)
    a, b = both(kernels._row_minmax_loop, kernels._row_minmax_numpy, x, inside)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, kernels.row_minmax(np.where(inside, x, np.float32(0))))
    assert not a[~inside].any()


def test_squared_distance_is_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(18)
    a, b = ((rng.random((40, 50, 3)) * 130 - 30).astype(np.float32) for _ in range(2))
    x, y = both(kernels._squared_distance_loop, kernels._squared_distance_numpy, a, b)
    np.testing.assert_array_equal(x, y)
    assert x.shape == (40, 50) and x.dtype == np.float32
    x, y = both(kernels._squared_distance_loop, kernels._squared_distance_numpy, a[..., :2].copy(), b[..., :2].copy())
    np.testing.assert_array_equal(x, y)  # (any number of channels, not only Lab's three)


def test_lab_f_is_the_same_in_numba_and_numpy_and_the_cube_root_rounded():
    rng = np.random.default_rng(18)
    eps, slope, offset = np.float32((6 / 29) ** 3), np.float32(1 / (3 * (6 / 29) ** 2)), np.float32(4 / 29)
    t = np.concatenate([rng.random(200_000, np.float32) * np.float32(1.1), rng.random(50_000, np.float32) * np.float32(0.02),
                        np.array([0.0, eps, np.nextafter(eps, np.float32(1)), 1.0, 8.0, 27.0, 1e-30, 1e30, -1.0], np.float32)])
    x, y = both(kernels._lab_f_loop, kernels._lab_f_numpy, t, eps, slope, offset)
    np.testing.assert_array_equal(x, y)
    cube_root = np.cbrt(t.astype(np.float64)).astype(np.float32)  # (the C library's float64 cube root, rounded)
    above = t > eps
    assert np.count_nonzero(x[above] != cube_root[above]) <= 2  # (float64's own last-place errors, near float32's ties)
    np.testing.assert_array_equal(x[~above], t[~above] * slope + offset)  # (the toe in float32, as before)
    assert x[t == 8.0][0] == 2.0 and x[t == 27.0][0] == 3.0
    image = t[:3 * 40 * 50].reshape(40, 50, 3)
    assert kernels.lab_f(image, eps, slope, offset).shape == (40, 50, 3)


def test_lookup_u16_is_the_same_in_numba_and_numpy():
    from drivable.sslg.prepare import _matlab_disparity_table

    table = _matlab_disparity_table(disparity_camera(D415, GMRPD_GEOMETRY))
    depth = np.random.default_rng(19).integers(0, 65536, (40, 60)).astype(np.uint16)[:, 5:50]  # (a crop)
    (a, fa), (b, fb) = both(kernels._lookup_u16_loop, kernels._lookup_u16_numpy, table, depth)
    np.testing.assert_array_equal(a, b)
    assert fa is fb is True
    (_, none), _ = both(kernels._lookup_u16_loop, kernels._lookup_u16_numpy, table, np.zeros((3, 3), np.uint16))
    assert not none


def test_canny_maxima_and_level_counts_are_the_same_in_numba_and_numpy():
    import cv2

    rng = np.random.default_rng(20)
    image = cv2.GaussianBlur((rng.random((60, 50)) < 0.2).astype(np.float64), (0, 0), 1.5)
    dx, dy = cv2.Sobel(image, cv2.CV_64F, 1, 0), cv2.Sobel(image, cv2.CV_64F, 0, 1)
    dx[10, :] = 0.0  # (zero gradients: the divisions give inf and NaN alike)
    dy[10, :20] = 0.0
    mag = np.hypot(dx, dy)
    mag /= mag.max()
    (w1, s1), (w2, s2) = both(kernels._canny_maxima_loop, kernels._canny_maxima_numpy, dx, dy, mag, 0.1, 0.3)
    np.testing.assert_array_equal(w1, w2)
    np.testing.assert_array_equal(s1, s2)
    assert 0 < s1.sum() < w1.sum() < w1.size
    a, b = both(kernels._level_counts_loop, kernels._level_counts_numpy, mag, 63)
    np.testing.assert_array_equal(a, b)
    assert a.sum() == mag.size


def test_within_row_bands_is_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(21)
    values = rng.integers(-1, 60, (40, 30)).astype(np.int32)
    centre = rng.uniform(0, 60, 40)
    centre[::7] = np.nan
    a, b = both(kernels._within_row_bands_loop, kernels._within_row_bands_numpy, values, centre - 3.0, centre + 3.0)
    np.testing.assert_array_equal(a, b)
    assert 0 < a.sum() and not a[::7].any()


def test_sparse_rows_are_the_same_in_numba_and_numpy_with_infinities_spreading():
    from drivable.sslg import matlab_compat as mc

    m = mc._resize_matrix(37, 23)
    rng = np.random.default_rng(22)
    colour = rng.integers(0, 256, (37, 15)).astype(np.uint8)
    weights = m.data.astype(np.float32)
    a, b = both(kernels._sparse_rows_loop, kernels._sparse_rows_numpy, m.indptr, m.indices, weights, colour, 23, False)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[0].dtype == np.float32
    rounded = kernels.sparse_rows(m.indptr, m.indices, weights, colour, 23, to_uint8=True)  # (MATLAB's rounding of a pass)
    np.testing.assert_array_equal(rounded, np.clip(np.floor(a[0] + np.float32(0.5)), 0, 255).astype(np.uint8))
    sharp = np.where(colour > 128, 255, 0).astype(np.uint8)[:, 2:]  # (overshoots past 0 and 255: saturated; a crop's rows)
    a, b = both(kernels._sparse_rows_loop, kernels._sparse_rows_numpy, m.indptr, m.indices, weights, sharp, 23, True)
    np.testing.assert_array_equal(a[1], b[1])
    assert a[1].dtype == np.uint8 and {0, 255} <= set(np.unique(a[1]).tolist())
    disparity = rng.uniform(1, 60, (37, 15))
    disparity[10, 3] = np.inf
    a, b = both(kernels._sparse_rows_loop, kernels._sparse_rows_numpy, m.indptr, m.indices, m.data, disparity, 23, False)
    np.testing.assert_array_equal(a[0], b[0])
    assert np.isnan(a[0][:, 3]).any() or np.isinf(a[0][:, 3]).any()  # (0 * inf: the stored zeros spread it as NaN)


def test_a_signal_while_numba_compiles_is_not_dropped(monkeypatch, use_numba):
    """numba compiles inside C callbacks, where ctypes prints and drops the exception
    a signal handler raises: the kernels hold SIGINT and SIGTERM while a kernel is
    first called and raise them once it is back."""
    import ctypes
    import os
    import signal

    callback = ctypes.CFUNCTYPE(None)(lambda: (os.kill(os.getpid(), signal.SIGINT), sum(range(1000)))[1] and None)

    def compiling(*args):  # (a compilation: Python code called back from C)
        callback()
        return kernels._row_histograms_numpy(*args)

    use_numba(True)
    monkeypatch.setattr(kernels, "_compiled", lambda loop: compiling)
    monkeypatch.setattr(kernels, "_CALLED", set())
    values = np.zeros((3, 4), np.int32)
    with pytest.raises(KeyboardInterrupt):
        kernels.row_histograms(values, 2)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # (the handler is back)
    assert "_row_histograms_loop" not in kernels._CALLED  # (an interrupted first call counts for none)
    monkeypatch.setattr(kernels, "_compiled", lambda loop: kernels._row_histograms_numpy)
    np.testing.assert_array_equal(kernels.row_histograms(values, 2), np.array([[4.0, 0.0]] * 3))
    assert "_row_histograms_loop" in kernels._CALLED


@pytest.mark.parametrize("bpp", [1, 2, 3, 4, 6, 8])
def test_png_rows_are_unfiltered_alike_in_numba_and_numpy(bpp):
    rng = np.random.default_rng(bpp)
    raw = rng.integers(0, 256, (41, 1 + 19 * bpp), dtype=np.uint8)
    raw[:, 0] = np.arange(41) % 5  # (every filter type after every other)
    loop = {2: kernels._png_unfilter2_loop, 3: kernels._png_unfilter3_loop}.get(bpp, kernels._png_unfilter_loop)
    for row_loop in {loop, kernels._png_unfilter_loop}:
        a, b = np.empty((41, 19 * bpp), np.uint8), np.empty((41, 19 * bpp), np.uint8)
        assert kernels._compiled(row_loop)(raw, a, bpp) == kernels._png_unfilter_numpy(raw, b, bpp) == -1
        np.testing.assert_array_equal(a, b)
    raw[7, 0] = 5
    assert kernels.png_unfilter(raw, bpp)[1] == 7


def test_the_walk_down_to_the_ground_is_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(3)
    ground = np.tile(np.linspace(20.0, 60.0, 80, dtype=np.float32)[:, None], (1, 50))
    disparity = ground + rng.normal(0, 1.5, ground.shape).astype(np.float32)
    disparity[rng.random(ground.shape) < 0.1] = np.nan
    rows, cols = rng.integers(0, 80, 300), rng.integers(0, 50, 300)
    d = ground[rows, cols].astype(np.float64) + rng.uniform(0, 6, 300)
    reach = rng.uniform(0, 30, 300)
    a, b = both(kernels._contact_walk_loop, kernels._contact_walk_numpy, rows, cols, d, reach, disparity, ground,
                np.zeros(ground.shape, bool))
    assert a.any() and np.array_equal(a, b)


def test_components_that_part_where_depth_jumps_are_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(4)
    for _ in range(60):
        h, w = rng.integers(1, 30), rng.integers(1, 40)
        raised = rng.random((h, w)) < rng.uniform(0.3, 0.9)
        d = (rng.choice([10.0, 10.5, 12.0, 20.0], size=(h, w)) + rng.normal(0, 0.3, (h, w))).astype(np.float32)
        d[rng.random((h, w)) < 0.05] = np.nan  # (raised or not: NaN joins nothing)
        a, b = both(kernels._alike_components_loop, kernels._alike_components_numpy, raised, d, np.float32(0.1))
        assert a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert a[0] > 2


def test_rectangles_splatted_at_their_least_are_the_same_in_numba_and_numpy():
    rng = np.random.default_rng(31)
    h, w, n = 30, 40, 400
    x0, y0 = rng.integers(0, w - 4, n).astype(np.int32), rng.integers(0, h - 4, n).astype(np.int32)
    wide, tall = rng.integers(-1, 4, n).astype(np.int32), rng.integers(-1, 4, n).astype(np.int32)  # (some flipped)
    values = rng.integers(1, 60000, n).astype(np.uint16)
    base = y0 * w + x0
    a, b = both(kernels._rectangles_min_loop, kernels._rectangles_min_numpy, np.full(h * w, 65535, np.uint16), base, wide, tall, values,
                np.int32(w))
    np.testing.assert_array_equal(a, b)
    want = np.full((h, w), 65535, np.uint16)  # (one rectangle at a time, the slow way)
    for i in range(n):
        dx, dy = (wide[i], tall[i]) if wide[i] >= 0 and tall[i] >= 0 else (0, 0)
        block = want[y0[i] : y0[i] + dy + 1, x0[i] : x0[i] + dx + 1]
        np.minimum(block, values[i], out=block)
    np.testing.assert_array_equal(a.reshape(h, w), want)
