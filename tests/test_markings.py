"""Paint on the walkway (lane lines, tactile strips, crossing bands) is drivable, no
anomaly, while what stands on it is one (default mode; GMRPD's definition: an
anomaly stands 5 cm or more above the ground)."""

from dataclasses import replace

import numpy as np
import pytest

from drivable import GMRPD_GEOMETRY, generate_label, params_for_mode
from drivable.cameras import CAMERAS
from drivable.dataset import example_data_dir, list_frames, read_frame
from drivable.geometry import default_geometry
from drivable.labels import ANOMALY, DRIVABLE
from drivable.synth import SynthConfig, render_frame, sample_scene
from drivable.synth.objects import make_object
from drivable.synth.scene import MARKING_COLOURS, Marking, ranges_for

NO_RULE = {"ground_markings": False}


@pytest.fixture(scope="module")
def painted_walkway():
    """A sampled indoor walkway with a yellow tactile strip along its left and a
    white line along its right, a box standing on the white line, and a compact
    yellow patch (30 x 30 cm): the frame, the same scene unpainted, where the lines
    and where the patch are painted, the objects' ids and the exact labels."""
    d415 = CAMERAS["d415"]
    ranges = replace(ranges_for(d415, "wheelchair"), ground_markings=True)
    scene = sample_scene(7, ranges)
    box = make_object("box", np.random.default_rng(3), scene.markings[1].x, 2.6, (0.7, 0.2, 0.1))
    patch = Marking("line", 0.3, MARKING_COLOURS["yellow"], x=-0.35, z=2.0, dash=0.3, gap=50.0)
    lines = replace(scene, objects=(box,))
    config = SynthConfig(ranges=ranges, render_scale=1)
    plain, lined = render_frame(replace(lines, markings=()), config), render_frame(lines, config)
    frame = render_frame(replace(lines, markings=lines.markings + (patch,)), config)
    g = GMRPD_GEOMETRY

    def painted(a, b):
        return g.nearest_to_proc((np.abs(a["rgb"].astype(int) - b["rgb"]).sum(axis=-1) > 30).astype(np.uint8)).astype(bool)

    return frame, plain, painted(lined, plain), painted(frame, lined), g.nearest_to_proc(frame["object_id"].astype(np.uint8)), \
        g.nearest_to_proc(frame["label"])


def _labels(frame, **over):
    return generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default", **over)).label


def test_painted_lines_are_drivable_not_anomalies(painted_walkway):
    frame, _, lines, _, _, truth = painted_walkway
    lines &= truth == DRIVABLE
    before, after = _labels(frame, **NO_RULE), _labels(frame)
    assert (before[lines] == ANOMALY).sum() > 300  # (colour alone made the strip an anomaly)
    assert (after[lines] == ANOMALY).sum() < 0.05 * (before[lines] == ANOMALY).sum()
    assert np.mean(after[lines] == DRIVABLE) > 0.97
    result = generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default"))
    assert result.markings[lines].sum() >= 0.95 * (before[lines] == ANOMALY).sum()  # (kept for figures and debugging)
    assert result.summary()["marking_fraction"] == pytest.approx(result.markings.mean(), abs=1e-5) and result.markings.any()


def test_what_stands_on_a_marking_and_a_compact_patch_stay(painted_walkway):
    frame, plain, _, patch, object_id, truth = painted_walkway
    before, after, unpainted = _labels(frame, **NO_RULE), _labels(frame), _labels(plain)
    box = object_id == 1
    assert np.mean(after[box] == ANOMALY) > 0.9
    assert np.mean(after[box] == ANOMALY) >= np.mean(unpainted[box] == ANOMALY) - 0.02
    compact = patch & (before == ANOMALY)
    assert compact.sum() > 100  # (colour alone makes the patch an anomaly: the depth cannot tell it from a fallen sign)
    assert np.mean(after[compact] == ANOMALY) > 0.95


def test_markings_in_sampled_scenes_of_other_cameras():
    """Over sampled scenes with markings (structured light and time of flight on a
    wheelchair), the rule removes most false anomalies and no true ones."""
    removed = kept = lost = 0
    for name, mount in (("kinect", "wheelchair"), ("azure-kinect-nfov", "wheelchair")):
        camera = CAMERAS[name]
        g = default_geometry(camera)
        ranges = replace(ranges_for(camera, mount), ground_markings=True)
        for seed in (4, 5, 7):  # (the scenes whose markings colour alone makes anomalies: 6400 pixels)
            frame = render_frame(sample_scene(seed, ranges, camera, g), SynthConfig(camera=camera, ranges=ranges))
            truth = g.nearest_to_proc(frame["label"])
            run = lambda **over: generate_label(frame["rgb"], frame["depth_mm"], params_for_mode("default", **over), camera, g).label
            before, after = run(**NO_RULE), run()
            false_before, false_after = (before == ANOMALY) & (truth != ANOMALY), (after == ANOMALY) & (truth != ANOMALY)
            removed += int(false_before.sum() - false_after.sum())
            kept += int(((after == ANOMALY) & (truth == ANOMALY)).sum())
            lost += int(((before == ANOMALY) & (truth == ANOMALY) & (after != ANOMALY)).sum())
    assert removed > 4000 and lost <= 0.005 * kept


def test_gmrpd_frames_have_no_markings_and_keep_their_labels():
    data = example_data_dir()
    if data is None:
        pytest.skip("GMRPD example frames not found (DRIVABLE_DATA)")
    for ref in list_frames(data):
        rgb, depth = read_frame(ref)
        a = generate_label(rgb, depth, params_for_mode("default")).label
        b = generate_label(rgb, depth, params_for_mode("default", **NO_RULE)).label
        assert np.array_equal(a, b), ref.name


def test_synth_markings_end_to_end(tmp_path):
    """``drivable synth --markings`` records the paint in each scene's JSON, and
    ``drivable label`` then ``evaluate`` score those frames against exact labels
    that call the paint drivable."""
    import json

    from drivable.cli import main

    data, out = tmp_path / "syn", tmp_path / "lab"
    assert main(["synth", "--n", "2", "--out", str(data), "--camera", "kinect", "--mount", "wheelchair", "--markings",
                 "--quiet", "--seed", "4"]) == 0
    scenes = [json.loads(p.read_text()) for p in sorted((data / "scene").glob("*.json"))]
    assert all(s["markings"] for s in scenes) and {m["kind"] for s in scenes for m in s["markings"]} <= {"line", "crossing"}
    assert main(["label", str(data), "--out", str(out), "--quiet"]) == 0
    assert main(["evaluate", str(out), str(data)]) == 0
    records = [json.loads(p.read_text()) for p in sorted((out / "label").glob("*.json"))]
    assert all(0.0 <= r["marking_fraction"] < 0.5 for r in records)  # (each frame's record says how much paint was dropped)
