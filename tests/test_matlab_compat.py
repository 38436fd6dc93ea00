"""The MATLAB-faithful primitives behind ``reference`` mode, on cases with known answers."""

import numpy as np
import pytest

from drivable.sslg import matlab_compat as mc


def test_round_half_away_from_zero():
    assert mc.round_half_away(np.array([0.5, 1.5, 2.5, -0.5, -1.5])).tolist() == [1, 2, 3, -1, -2]


def test_imresize_keeps_constants_and_ramps():
    const = np.full((69, 92), 7.25)
    out = mc.imresize_bicubic(const, (48, 64))
    assert out.shape == (48, 64)
    np.testing.assert_allclose(out, 7.25, atol=1e-12)
    # a linear ramp stays (nearly) linear away from the borders; the widened
    # antialiasing kernel reproduces it to within a few hundredths
    ramp = np.tile(np.arange(92, dtype=np.float64), (69, 1))
    out = mc.imresize_bicubic(ramp, (48, 64))
    x = np.arange(1, 65)
    expected = x / (64 / 92) + 0.5 * (1 - 92 / 64) - 1  # MATLAB's source coordinate, 0-based
    np.testing.assert_allclose(out[10, 8:-8], expected[8:-8], atol=0.05)


def test_imresize_uint8_saturates_and_rounds():
    img = np.zeros((40, 40, 3), np.uint8)
    img[:, 20:] = 255
    out = mc.imresize_bicubic(img, (20, 20))
    assert out.dtype == np.uint8
    assert out.min() == 0 and out.max() == 255  # overshoot of the cubic kernel is clipped


def test_imresize_spreads_infinity_like_ieee():
    a = np.ones((69, 92))
    a[30, 40] = np.inf
    out = mc.imresize_bicubic(a, (48, 64))
    bad = ~np.isfinite(out)
    assert bad.any() and bad.sum() < 100  # a neighbourhood, not the image
    assert np.isfinite(out[0, 0]) and out[0, 0] == pytest.approx(1.0)


def test_canny_finds_a_step_edge():
    img = np.zeros((40, 40))
    img[:, 20:] = 1.0
    edges = mc.canny(img)
    cols = np.nonzero(edges.any(axis=0))[0]
    assert set(cols.tolist()) <= {19, 20}
    assert edges[5:35].any(axis=1).all()  # one edge pixel on every interior row


def test_hough_peak_and_segment_of_a_drawn_line():
    bw = np.zeros((100, 80), bool)
    rows = np.arange(10, 90)
    cols = (5 + 0.5 * (rows - 10)).round().astype(int)
    bw[rows, cols] = True
    H, theta, rho = mc.hough(bw)
    peak = mc.houghpeak(H)
    assert peak is not None
    # x cos t + y sin t = rho with x - 0.5 y = 0: normal (1, -0.5), angle -26.6 deg
    assert theta[peak[1]] == pytest.approx(-26.57, abs=1.0)
    assert rho[peak[0]] == pytest.approx(0.0, abs=1.5)
    segs = mc.houghlines(bw, theta, rho, peak)
    longest = max(segs, key=lambda s: s.length_sq)
    assert longest.length_sq > 70**2


def test_bwarea_patterns():
    labels = np.zeros((10, 10), np.int32)
    labels[2, 2] = 1  # single pixel: area 1
    labels[5, 5:7] = 2  # horizontal pair: area 2
    labels[8, 1] = 3  # diagonal pair: 6 windows with one pixel (1/4) + one with both (3/4)
    labels[9, 2] = 3
    area = mc.bwarea_by_label(labels, 3)
    assert area[1] == pytest.approx(1.0)
    assert area[2] == pytest.approx(2.0)
    assert area[3] == pytest.approx(2.25)


def test_mapminmax_rows_normalises_each_row():
    x = np.array([[0.0, 1.0, 3.0], [2.0, 2.0, 2.0], [5.0, 0.0, 10.0]])
    out = mc.mapminmax_rows(x)
    np.testing.assert_allclose(out, [[0, 1 / 3, 1], [0, 0, 0], [0.5, 0, 1]])


def test_medfilt2_is_zero_padded():
    mask = np.ones((9, 9), bool)
    out = mc.medfilt2_binary(mask, 5)
    assert not out[0, 0]  # corner: 9 of 25 window cells inside the image
    assert out[0, 4]  # edge: 15 of 25 inside
    assert out[4, 4]


def test_rgb2lab_known_colours():
    rgb = np.array([[[255, 255, 255], [0, 0, 0], [255, 0, 0]]], np.uint8)
    lab = mc.rgb2lab(rgb)
    np.testing.assert_allclose(lab[0, 0], [100, 0, 0], atol=0.05)
    np.testing.assert_allclose(lab[0, 1], [0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(lab[0, 2], [53.24, 80.09, 67.20], atol=0.05)


def test_imresize_resizes_the_channels_of_a_colour_image_at_once_as_one_by_one():
    """The interleaved column pass sums each output's taps as the pass of one plane does."""
    rng = np.random.default_rng(0)
    for shape, out in (((101, 203, 3), (40, 60)), ((97, 55, 3), (60, 20)), ((48, 64, 3), (96, 128))):
        img = rng.integers(0, 256, shape).astype(np.uint8)
        together = mc.imresize_bicubic(img, out)
        assert together.flags.c_contiguous
        for c in range(3):
            plane = mc.imresize_bicubic(img[..., c], out)  # (2-D: its own transposed pass, in uint8 rounding too)
            np.testing.assert_array_equal(together[..., c], plane)
