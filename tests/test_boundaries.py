"""What bounds the drivable area is unknown; what stands on it is an anomaly, also
at the image border or the far edge (GMRPD's definition)."""

from dataclasses import replace

import numpy as np
import pytest

from drivable import GMRPD_GEOMETRY, generate_label, params_for_mode
from drivable.synth import SynthConfig, render_frame, sample_scene
from drivable.synth.cast import HEDGE, WALL
from drivable.synth.objects import make_object
from drivable.synth.scene import Far, SceneRanges, Side


@pytest.fixture(scope="module")
def walkway():
    """A walkway between a wall with a skirting board (left) and a hedge (right), a
    box standing at the far end of the drivable area, a cone cut by the image
    border, a bottle in the middle."""
    rng = np.random.default_rng(1)
    objects = (
        make_object("box", rng, -0.2, 5.2, (0.7, 0.2, 0.1)),
        make_object("cone", rng, 0.75, 2.2, (0.95, 0.4, 0.05)),
        make_object("bottle", rng, 0.1, 2.8, (0.3, 0.5, 0.2)),
    )
    scene = replace(
        sample_scene(5),
        left=Side("wall", 1.1, 2.5, (0.7, 0.7, 0.68), skirting=0.12, skirting_colour=(0.3, 0.2, 0.15), doors=3.0),
        right=Side("hedge", 1.3, 0.9, (0.2, 0.36, 0.12)),
        far=Far("building", 20.0, 8.0, (0.7, 0.7, 0.7)),
        objects=objects,
        slope_deg=0.0,
    )
    frame = render_frame(scene, SynthConfig(render_scale=1))
    g = GMRPD_GEOMETRY
    return frame, g.nearest_to_proc(frame["surface"]), g.nearest_to_proc(frame["object_id"].astype(np.uint8))


def test_walls_and_hedges_are_no_anomalies_objects_on_the_walkway_are(walkway):
    frame, surface, obj = walkway
    bounds = np.isin(surface, [WALL, HEDGE])
    assert bounds.sum() > 20000  # both boundaries are in view
    result = generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default"))
    anomaly = result.label == 2
    assert anomaly[bounds].mean() < 0.002
    assert result.boundary[bounds].mean() > 0.5  # found as boundaries
    for k in (1, 2, 3):  # at the far edge, at the image border, in the open
        assert (obj == k).sum() > 300, k
        assert anomaly[obj == k].mean() > 0.8, k


def test_without_the_rule_boundaries_and_border_objects_go_wrong(walkway):
    frame, surface, obj = walkway
    result = generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default", boundaries=False))
    anomaly = result.label == 2
    assert (anomaly & np.isin(surface, [WALL, HEDGE])).sum() > 200
    assert anomaly[obj == 2].mean() < 0.5  # the cone at the border is not enclosed by the drivable area


def test_a_glossy_floor_mirrors_the_walls_and_the_objects_on_it_keep_their_depth():
    """The depth camera sees a wall's mirror image in a glossy floor (a depth
    behind the floor) in patches, and the objects standing on that floor at their
    own depth: the floor they hide mirrors nothing."""
    from drivable.synth.cast import GROUND, cast_scene
    from drivable.geometry import camera_rotation, pixel_rays
    from drivable.cameras import CAMERAS

    rng = np.random.default_rng(3)
    scene = replace(
        sample_scene(5),
        ground_kind="tiles", glossy_floor=True, slope_deg=0.0,
        left=Side("wall", 1.0, 2.5, (0.7, 0.7, 0.68)), right=Side("wall", 1.2, 2.5, (0.7, 0.7, 0.68)),
        objects=(make_object("box", rng, -0.3, 2.5, (0.7, 0.2, 0.1)), make_object("bricks", rng, 0.3, 1.8, (0.55, 0.55, 0.5))),
    )
    camera = CAMERAS["d435"]
    d = pixel_rays(camera, camera_rotation(scene.pose).astype(np.float32))
    buf = cast_scene(scene, d, camera_rotation(scene.pose).astype(np.float32), camera)
    mirrored = (buf.surface == GROUND) & (buf.sensed_t > buf.t * 1.01)
    assert mirrored.sum() > 1000  # the walls' images, behind the floor
    for k in (1, 2):
        on = buf.obj == k
        assert on.sum() > 200, k
        assert np.array_equal(buf.sensed_t[on], buf.t[on]), k  # each object at its own depth


def test_boundary_features_are_their_own_random_stream():
    """Scenes with boundary features differ only where the features are."""
    plain, rich = sample_scene(12), sample_scene(12, SceneRanges(boundary_features=True))
    assert plain.objects == rich.objects and plain.pose == rich.pose and plain.far == rich.far
    kinds = {sample_scene(s, SceneRanges(boundary_features=True)).left.kind for s in range(40)}
    assert {"hedge", "bushes"} <= kinds


def _pole_scene(lift_mm: int = 0, split_rows: tuple[int, int] | None = None):
    """A 2.5 m pole 10 cm thick 3 m ahead of a camera 0.5 m up: taller than the
    camera, it touches the ground only with its foot.  ``split_rows``: a band of
    missing depth across it (a dropout); ``lift_mm``: its depth missing up to this
    height (what is left floats)."""
    from drivable.geometry import CameraModel, CameraPose, DepthNoise, whole_frame_geometry
    from drivable.synth.boxes import Box, render_boxes

    cam = CameraModel(fx=500.0, width=640, height=480, baseline_mm=None, noise=DepthNoise("none"))
    s = render_boxes(CameraPose(0.5, 8.0), (Box(0.0, 3.0, 0.1, 0.1, 2.5),), camera=cam)
    depth = s["depth_mm"].copy()
    pole = s["object_id"] == 1
    if split_rows is not None:
        depth[split_rows[0] : split_rows[1]][pole[split_rows[0] : split_rows[1]]] = 0
    if lift_mm:
        rows = np.nonzero(pole.any(axis=1))[0]
        bottom = rows.max()
        cut = bottom - int(lift_mm / 1000.0 * 500.0 / 3.0)  # rows of the pole's lowest lift_mm at 3 m
        depth[cut:][pole[cut:]] = 0
    r = generate_label(s["rgb"], depth, params_for_mode("default"), cam, whole_frame_geometry(640, 480))
    return r, pole & (depth > 0)


def test_a_pole_taller_than_the_camera_stands_on_the_walkway():
    r, pole = _pole_scene()
    assert (r.label[pole] == 2).mean() > 0.8  # (its foot is a small share of the pixels around it)


def test_a_pole_split_by_a_dropout_stands_whole():
    r, pole = _pole_scene(split_rows=(150, 154))
    upper = pole.copy()
    upper[150:] = False
    assert (r.label[upper] == 2).mean() > 0.8 and (r.label[pole] == 2).mean() > 0.8


def test_what_floats_above_the_ground_does_not_stand_on_it():
    r, pole = _pole_scene(lift_mm=300)  # no depth on the lowest 30 cm: the rest rests on nothing seen
    assert (r.label[pole] == 2).mean() < 0.2


def test_an_anomaly_is_dropped_with_a_boundary_only_when_it_lines_it():
    from drivable.sslg.boundaries import drop_boundary_anomalies

    boundary = np.zeros((60, 80), bool)
    boundary[:20, :] = True  # a wall across the top
    boundary[40, 70] = True  # a speck of it further down
    anomaly = np.zeros_like(boundary)
    anomaly[20:23, 5:60] = True  # a strip along the wall's foot
    anomaly[35:50, 62:70] = True  # an object whose corner meets the speck
    kept = drop_boundary_anomalies(anomaly, boundary)
    assert not kept[20:23].any()  # (a tenth of its outline and more is wall)
    assert kept[35:50, 62:70].all()  # (one pixel of it is not)


def test_an_object_in_front_of_a_wall_is_no_part_of_it():
    """A box standing in front of a wall, the wall seen around its top and sides (as
    at a coarse processing size, where no pixel without depth parts them), stays an
    anomaly where the depth says the wall is behind it; the strip at the wall's foot,
    at the wall's own depth, still goes with the wall."""
    from drivable.sslg.boundaries import DEPTH_STEP, drop_boundary_anomalies

    wall_d, box_d = 20.0, 20.0 / (1 - 2 * DEPTH_STEP)  # (the box nearer by twice the step)
    boundary = np.zeros((60, 80), bool)
    boundary[:30, :] = True
    anomaly = np.zeros_like(boundary)
    anomaly[10:35, 30:45] = True  # the box, rising in front of the wall
    anomaly[30:33, 0:20] = True  # the strip along the wall's foot
    boundary &= ~anomaly
    disparity = np.full(boundary.shape, wall_d, np.float32)
    disparity[10:35, 30:45] = box_d
    disparity[40:, :] = 25.0  # (the ground before them)
    without = drop_boundary_anomalies(anomaly, boundary)
    kept = drop_boundary_anomalies(anomaly, boundary, disparity)
    assert not without[10:35, 30:45].any()  # (by the image alone, a third of its outline is wall)
    assert kept[10:35, 30:45].all() and not kept[30:33, 0:20].any()


def test_what_is_not_measured_over_a_low_structure_is_behind_it_not_the_views_edge():
    """A structure 1-2 m long leaves the view (and bounds the walkway) where a tenth of
    the pixels around it are outside the depth sensor's view.  Over the top edge of a
    structure lower than the camera (the ground plane in view there), a pixel without
    depth is the ground past the camera's range behind it; over a wall rising above
    the horizon (a time-of-flight camera's round view cutting it), the view's edge."""
    from drivable.sslg.boundaries import _leaving_view

    comp = np.zeros((60, 80), np.int32)
    comp[20:30, 20:60] = 1  # a box at the far end of the walkway, 40 x 10 pixels
    disparity = np.full(comp.shape, 10.0, np.float32)
    disparity[:20] = np.nan  # over it: nothing measured, up to the image's top
    stats = np.array([[0, 0, 80, 60, 0], [20, 20, 40, 10, 400]])
    unsure = np.array([False, True])
    assert _leaving_view(comp, 2, stats, disparity, unsure).tolist() == [True, True]  # (the image's top: component 0's box)
    horizon_at = lambda row: (lambda: np.arange(60)[:, None] >= np.full((60, 80), row))  # noqa: E731
    assert not _leaving_view(comp, 2, stats, disparity, unsure, horizon_at(10))[1]  # (ground in view over the box: behind it)
    assert _leaving_view(comp, 2, stats, disparity, unsure, horizon_at(25))[1]  # (its top above the horizon: the view's edge)
    disparity[:, :20] = np.nan  # the view's edge beside it (a stereo camera's band) still is one
    assert _leaving_view(comp, 2, stats, disparity, unsure, horizon_at(10))[1]


def test_a_rail_one_pixel_thin_stays_one_structure_on_the_grid():
    from drivable.sslg.boundaries import _pooled

    rail = np.zeros((40, 60), bool)
    rail[13, :] = True  # (an odd row: sampling every second row would lose it)
    rail[:, 31] = True
    pooled = _pooled(rail)
    assert pooled.shape == (20, 30) and pooled[6].all() and pooled[:, 15].all()
    d = np.full((3, 3), np.nan, np.float32)
    d[0, 1], d[2, 2] = 4.0, 7.0
    assert np.array_equal(_pooled(d), np.array([[4.0, np.nan], [np.nan, 7.0]], np.float32), equal_nan=True)


@pytest.mark.parametrize("z_m", [0.95, 1.02])
def test_an_object_just_beyond_the_trusted_ground_of_a_high_camera_stands(z_m):
    """A D435 1.2 m up (its depth imager's own view, 87 x 58 deg, and error) measures
    the ground's height to a third of 5 cm only out to 1.24 m of depth, its depth
    much farther.  A 30 cm box whose foot stands just beyond that (no drivable
    ground anywhere below it) has its upper part in range by its own depth: it
    stands on the ground beyond the trusted range, and that part is an anomaly; the
    ground beyond stays unknown."""
    from drivable.cameras import CAMERAS
    from drivable.geometry import CameraPose, default_geometry
    from drivable.synth.boxes import Box, render_boxes

    cam = CAMERAS["d435-depth"]
    g = default_geometry(cam)
    s = render_boxes(CameraPose(1.2, 30.0), (Box(0.0, z_m, 0.3, 0.3, 0.3),), camera=cam)
    r = generate_label(s["rgb"], s["depth_mm"], params_for_mode("default"), cam, g)
    box = g.nearest_to_proc((s["object_id"] == 1).astype(np.uint8)) > 0
    depth = g.nearest_to_proc(s["depth_mm"])
    reach = cam.noise.height_range_mm(50.0 / 3.0, 1200.0, cam)
    in_range = box & (depth <= reach)
    rows = np.flatnonzero(box.any(axis=1))
    below = np.zeros_like(box)
    below[rows[-1] + 1 : rows[-1] + 9] = box[rows[-1] - 3 : rows[-1] + 1].any(axis=0)
    assert round(reach) == 1236 and in_range.sum() > 1000
    assert not (r.label[below] == 1).any()  # (nothing drivable for it to stand on)
    assert (r.label[in_range] == 2).mean() > 0.95
    assert not (r.label[~box & (depth > reach)] == 1).any()


def test_only_a_solid_object_stands_on_the_ground_beyond_the_trusted_range():
    """Of two raised components resting on ground beyond the trusted range, the
    solid one (a box) stands and the one that fills a small share of its box (a
    railing's piece: a post and its rail) does not; on the drivable area both do."""
    from drivable.sslg.boundaries import _split_by_footprint
    from drivable.masks import components_with_stats

    raised = np.zeros((40, 60), bool)
    raised[10:20, 5:15] = True  # a box
    raised[5:20, 30:32] = True  # a post...
    raised[18:20, 30:50] = True  # ...and its rail (a fifth of their box)
    ground = np.zeros_like(raised)
    ground[20:30] = True  # the ground below both
    n, comp, stats = components_with_stats(raised)
    short = lambda which: np.zeros(n)  # noqa: E731 (every footprint short)
    no_ground = np.zeros_like(raised)
    _, beyond = _split_by_footprint(comp, n, stats, np.ones(raised.shape, np.float32), no_ground, short, 2000.0, ground)
    _, on_drivable = _split_by_footprint(comp, n, stats, np.ones(raised.shape, np.float32), ground, short, 2000.0)
    box, railing = comp[15, 10], comp[15, 31]
    assert beyond[box] and not beyond[railing]
    assert on_drivable[box] and on_drivable[railing]


def test_structures_part_where_depth_jumps_and_a_thin_post_stays_whole():
    """Raised pixels join where their disparities are alike: a box in front of the
    wall behind it are two structures, a post one pixel thin and the rail across its
    top one (every pixel of the post lies at a depth step to the ground seen beside
    it, and none is dropped); on one surface the components are the 8-connected ones."""
    from drivable.masks import bounding_slices, components_with_stats
    from drivable.sslg.boundaries import _surface_components

    raised = np.zeros((30, 40), bool)
    disparity = np.full(raised.shape, np.nan, np.float32)
    raised[2:10, 2:38], disparity[2:10, 2:38] = True, 10.0  # a wall...
    raised[10:20, 10:20], disparity[10:20, 10:20] = True, 13.0  # ...a box in front of it, touching it in the image
    raised[20:29, 30], disparity[20:29, 30] = True, 20.0  # a post...
    raised[20, 25:36], disparity[20, 25:36] = True, 20.3  # ...and its rail
    raised[24, 31], disparity[24, 31] = True, 20.1  # (a diagonal neighbour of the post)
    n, comp, stats = _surface_components(raised, disparity, bounding_slices(raised, margin=1))
    wall, box, post = comp[5, 20], comp[15, 15], comp[25, 30]
    assert n == 4 and len({wall, box, post}) == 3
    assert comp[20, 25] == post and comp[24, 31] == post
    assert stats[box].tolist() == [10, 10, 10, 10, 100] and stats[post, 4] == 9 + 10 + 1

    rng = np.random.default_rng(0)
    for _ in range(20):
        mask = rng.random((20, 30)) < 0.5
        n1, c1, _ = components_with_stats(mask)
        n2, c2, _ = _surface_components(mask, np.full(mask.shape, 10.0, np.float32))
        pairs = {(a, b) for a, b in zip(c1.ravel(), c2.ravel())}
        assert n1 == n2 and len(pairs) == n1  # (the same partition)
