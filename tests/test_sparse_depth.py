"""Anomalies on ground the depth camera hardly measured (a stereo camera's invalid
bands, where its few depths are its weakest matches) are dropped; objects on
measured ground stay, with depth or without."""

import numpy as np
import pytest

from drivable import generate_label, params_for_mode
from drivable.geometry import D415, CameraPose, FrameGeometry
from drivable.synth.boxes import Box, render_boxes

WHOLE = FrameGeometry(720, 1280, 0, 720, 0, 1280, 360, 640)  # (the whole frame: the bands are processed)
BAND = slice(1120, 1280)  # (full-size columns; 560-640 processed)


@pytest.fixture(scope="module")
def scene():
    s = render_boxes(CameraPose(0.4, 8.0), (Box(0.0, 2.5, 0.3, 0.3, 0.2),), D415)
    rng = np.random.default_rng(1)
    depth = s["depth_mm"].copy()
    # the right band: a third of its pixels measured, in patches 5-45 % too near (heights of 5-18 cm)
    factor = np.kron(rng.uniform(0.55, 0.8, (31, 7)), np.ones((24, 24)))[:720, :160]
    kept = rng.random((720, 160)) < 0.35
    depth[:, BAND] = np.where(kept, depth[:, BAND] * factor, 0).astype(np.uint16)
    return s, depth, WHOLE.nearest_to_proc(s["object_id"].astype(np.uint8)) == 1


def test_what_stands_on_hardly_measured_ground_is_no_anomaly(scene):
    s, depth, box = scene
    assert params_for_mode("default").min_measured_around > 0  # (on by default)
    without = generate_label(s["rgb"], depth, params_for_mode("default", min_measured_around=0.0), D415, WHOLE).label
    assert (without[:, 571:] == 2).sum() > 300  # (the band's noise, taken for objects)
    result = generate_label(s["rgb"], depth, params_for_mode("default"), D415, WHOLE)
    label = result.label
    assert not (label[:, 571:] == 2).any()  # (beyond the reach of a ring from outside the band: none)
    dropped = (without == 2) & (label != 2)
    assert np.array_equal(result.unmeasured, dropped)  # (the frame's record says how much)
    assert result.summary()["unmeasured_fraction"] == pytest.approx(dropped.mean(), abs=1e-5)
    assert (label[box] == 2).mean() > 0.99 and np.array_equal(label[:, :550], without[:, :550])


def test_an_object_without_depth_on_measured_ground_stays(scene):
    s, depth, box = scene
    black = depth.copy()
    black[s["object_id"] == 1] = 0  # (a black or glossy object: no depth on it)
    label = generate_label(s["rgb"], black, params_for_mode("default"), D415, WHOLE).label
    assert (label[box] == 2).mean() > 0.9


def test_an_object_whose_edges_have_no_depth_stays(scene):
    """A time-of-flight camera drops the mixed pixels at an object's edges (and a
    stereo camera leaves an occlusion shadow beside it): the object stays."""
    import cv2

    s, depth, box = scene
    rim = cv2.dilate((s["object_id"] == 1).astype(np.uint8), np.ones((13, 13), np.uint8)).astype(bool)
    rim &= ~cv2.erode((s["object_id"] == 1).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    edged = depth.copy()
    edged[rim] = 0  # (6 full-size pixels out from its outline, 2 in: 3 and 1 processed)
    label = generate_label(s["rgb"], edged, params_for_mode("default"), D415, WHOLE).label
    assert (label[box] == 2).mean() > 0.9
