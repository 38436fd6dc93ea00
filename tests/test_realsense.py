"""RealSense SDK recordings (written by the SDK itself: tests/data/realsense/make_fixtures.py)
and live cameras."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from drivable.cli import main
from drivable.dataset import DatasetError
from drivable.realsense import Calibration, Intrinsics, RealSenseBag, align_depth_to_colour, open_live_camera
from drivable.streams import open_bag, registered_depth_mm

DATA = Path(__file__).parent / "data" / "realsense"
RECORDINGS = {"ros1": DATA / "sdk-ros1.bag", "ros2": DATA / "sdk-ros2.db3"}
# the fixtures' calibration (make_fixtures.py): depth -> colour 0.5 deg about x, 1 deg about y, 15 mm
BASELINE_M = (0.015, 0.0003, 0.0002)


def _within_one_pixel(mine: np.ndarray, sdk: np.ndarray) -> float:
    """Share of the pixels both images hold whose depth lies within the range of the
    SDK's depths in the 3x3 neighbourhood."""
    valid = sdk > 0
    s = sdk.astype(np.float32)
    hi = cv2.dilate(np.where(valid, s, 0), np.ones((3, 3), np.uint8))
    lo = cv2.erode(np.where(valid, s, 65535), np.ones((3, 3), np.uint8))
    both = (mine > 0) & valid
    return float(((mine >= lo) & (mine <= hi))[both].mean())


@pytest.mark.parametrize("kind", ["ros1", "ros2"])
def test_sdk_recordings_are_read_with_their_calibration(kind):
    bag = open_bag(RECORDINGS[kind])
    assert isinstance(bag, RealSenseBag)
    cal = bag.calibration
    assert (cal.depth.width, cal.depth.height, cal.colour.width, cal.colour.height) == (212, 120, 320, 240)
    np.testing.assert_allclose(cal.translation_m, BASELINE_M, atol=1e-6)
    angle_y = np.degrees(np.arcsin(cal.rotation[0, 2]))
    assert abs(angle_y - 1.0) < 0.01 and abs(np.degrees(np.arcsin(-cal.rotation[1, 2])) - 0.5) < 0.01
    assert abs(cal.depth_units_m - 0.001) < 1e-9
    cam = bag.camera()
    assert (cam.width, cam.height, round(cam.fx, 3), round(cam.cx, 3)) == (320, 240, 300.0, 159.6)


@pytest.mark.parametrize("kind, identical", [("ros2", 0.999), ("ros1", None)])
def test_alignment_agrees_with_the_sdks_own(kind, identical):
    """The depth the SDK's rs.align gave on playback of the same file: the same
    values (SDK 2.59) or the same within one pixel (SDK 2.55, whose align differs)."""
    frames = list(open_bag(RECORDINGS[kind]).frames())
    assert len(frames) == 2
    for f in frames:
        sdk = cv2.imread(str(DATA / f"sdk-{kind}-aligned-{f.index}.png"), cv2.IMREAD_UNCHANGED)
        assert f.depth_mm.shape == sdk.shape and f.rgb.shape == sdk.shape + (3,)
        if identical:
            assert (f.depth_mm == sdk).mean() >= identical
        assert _within_one_pixel(f.depth_mm, sdk) >= 0.995
        assert abs((f.depth_mm > 0).mean() - (sdk > 0).mean()) < 0.01
        truth = cv2.imread(str(DATA / f"truth-{f.index}.png"), cv2.IMREAD_UNCHANGED).astype(float)
        ok = f.depth_mm > 0  # the depth camera's own Z, as the SDK's: within 2 % of the colour camera's
        assert np.median(np.abs(f.depth_mm[ok] - truth[ok]) / truth[ok]) < 0.02


def test_alignment_of_a_known_shift():
    """A wall 2 m away seen by two identical cameras 10 cm apart moves by f b / Z = 5 px."""
    i = Intrinsics(64, 48, 100.0, 100.0, 31.5, 23.5)
    depth = np.full((48, 64), 2000, np.uint16)
    depth[20:28, 30:34] = 1000  # a post 1 m away moves by 10 px: a shadow where the wall behind it is hidden
    a = align_depth_to_colour(depth, Calibration(i, i, translation_m=np.array([-0.1, 0.0, 0.0])))
    assert (a[10, :60] == 2000).all() and not a[:, 60:].any()  # (each pixel's rectangle spans two columns)
    assert (a[20:28, 20:25] == 1000).all() and (a[20:28, 25] == 2000).all()
    assert not a[21:28, 26:29].any() and (a[20:28, 29:60] == 2000).all()  # (row 20: the wall above, rounded down)
    with pytest.raises(ValueError, match="64x48"):
        align_depth_to_colour(depth[:10], Calibration(i, i))


def test_label_and_extract_read_a_viewer_recording(tmp_path):
    """The RealSense Viewer's .bag labelled directly: the ground is found and the
    camera's 0.5 m height and 10 degree pitch come back; extract gives the same frames."""
    out = tmp_path / "labels"
    assert main(["label", str(RECORDINGS["ros1"]), "--out", str(out), "--quiet"]) == 0
    records = [json.loads(p.read_text()) for p in sorted((out / "label").glob("*.json"))]
    assert len(records) == 2
    for rec in records:
        assert rec["status"] == "ok"
        assert abs(rec["camera"]["height_m"] - 0.5) < 0.025 and abs(rec["camera"]["pitch_deg"] - 10.0) < 1.0
    camera = json.loads((out / "camera.json").read_text())["camera"]
    assert camera["fx"] == pytest.approx(300.0) and camera["width"] == 320
    ext = tmp_path / "frames"
    assert main(["extract", str(RECORDINGS["ros2"]), "--out", str(ext), "--quiet"]) == 0
    depth = cv2.imread(str(sorted((ext / "depth_u16").glob("*.png"))[0]), cv2.IMREAD_UNCHANGED)
    assert (depth == next(iter(open_bag(RECORDINGS["ros2"]).frames())).depth_mm).all()


def test_a_live_camera_without_pyrealsense2_is_named(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # (import fails as where it is not installed)
    with pytest.raises(DatasetError, match=r"needs pyrealsense2 \(pip install 'drivable\[realsense\]'\)"):
        open_live_camera("realsense")
    with pytest.raises(DatasetError, match="WIDTHxHEIGHT"):
        open_live_camera("realsense@640x")
    assert main(["run", "realsense", "--quiet"]) == 2


def test_the_live_path_through_the_sdk_on_a_recording():
    """Where pyrealsense2 imports: the live camera's code (pipeline, SDK alignment,
    depth scale, intrinsics) on a recording played back as if it were the camera;
    its frames are those of our own alignment."""
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        pytest.skip("pyrealsense2 (with its libusb) is not importable here")
    from drivable.realsense import LiveRealSense

    ours = list(open_bag(RECORDINGS["ros2"]).frames())
    for _ in range(5):  # (the SDK may play this 0.1 s file before it is told not to run in real time)
        live = LiveRealSense(playback=str(RECORDINGS["ros2"])).start()
        assert (live.camera().width, live.camera().fx) == (320, pytest.approx(300.0))
        theirs = list(live.frames())
        if theirs:
            break
    assert len(theirs) >= 1
    for f in theirs:
        assert f.rgb.shape == (240, 320, 3) and f.depth_mm.dtype == np.uint16
        assert max((f.depth_mm == g.depth_mm).mean() for g in ours) >= 0.99  # the SDK's alignment is ours


def test_depth_units_other_than_millimetres_are_converted():
    """An L500's recording holds depth in quarter millimetres (Depth Units 0.00025 m)."""
    i = Intrinsics(8, 6, 10.0, 10.0, 3.5, 2.5)
    bag = RealSenseBag(Path("x.bag"), "", "", None, 0, calibration=Calibration(i, i, depth_units_m=0.00025))
    raw = np.full((6, 8), 8000, np.uint16)  # 2 m
    assert (registered_depth_mm(raw, bag.calibration, colour_z=bag.colour_z) == 2000).all()


class _FakeSDK:
    """pyrealsense2's calls that the live path makes, with the SDK's contract: a
    pipeline started with a frame queue delivers to the queue, and its
    ``wait_for_frames`` / ``try_wait_for_frames`` raise (as librealsense does)."""

    def __init__(self, frames):
        import types

        sdk = self
        self.frames, self.stopped = list(frames), False
        self.stream = types.SimpleNamespace(depth="depth", color="color")
        self.format = types.SimpleNamespace(z16="z16", rgb8="rgb8")
        self.camera_info = types.SimpleNamespace(name="name")
        intr = types.SimpleNamespace(fx=300.0, fy=300.0, ppx=159.5, ppy=119.5, width=320, height=240)
        sensor = types.SimpleNamespace(get_depth_scale=lambda: 0.0001)  # (a D405-like 0.1 mm unit)
        device = types.SimpleNamespace(first_depth_sensor=lambda: sensor, supports=lambda info: True, get_info=lambda info: "Intel RealSense D435")
        video = types.SimpleNamespace(as_video_stream_profile=lambda: types.SimpleNamespace(get_intrinsics=lambda: intr))
        profile = types.SimpleNamespace(get_device=lambda: device, get_stream=lambda s: video)

        class config:
            def enable_stream(self, *a): pass
            def enable_device(self, serial): pass

        class frame_queue:
            def __init__(self, capacity):
                assert capacity == 1
            def try_wait_for_frame(self, timeout_ms=5000):
                return (True, sdk.frames.pop(0)) if sdk.frames else (False, None)

        class pipeline:
            def start(self, cfg, queue=None):
                if queue is None:
                    raise AssertionError("a live camera is started with a frame queue")
                self.queue = queue
                return profile
            def try_wait_for_frames(self, timeout_ms=5000):
                raise RuntimeError("wait_for_frames cannot be called if a callback was provided")
            def stop(self):
                sdk.stopped = True

        class align:
            def __init__(self, to): pass
            def process(self, fs): return fs

        self.config, self.frame_queue, self.pipeline, self.align = config, frame_queue, pipeline, align


def _fake_frameset(number, depth_value):
    import types

    rgb = np.full((240, 320, 3), number, np.uint8)
    raw = np.full((240, 320), depth_value, np.uint16)
    colour = types.SimpleNamespace(get_frame_number=lambda: number, get_data=lambda: rgb, get_timestamp=lambda: 1000.0 + 33.3 * number)
    depth = types.SimpleNamespace(get_data=lambda: raw, get_timestamp=lambda: 1000.0 + 33.3 * number)
    fs = types.SimpleNamespace(get_color_frame=lambda: colour, get_depth_frame=lambda: depth)
    return types.SimpleNamespace(as_frameset=lambda: fs)


def test_a_live_camera_is_read_from_its_frame_queue(monkeypatch):
    """The SDK's contract, without a camera: frames come from the queue of one the
    pipeline was started with (its wait_for_frames would raise), depth in the
    device's own unit becomes millimetres, gaps in the frame numbers are dropped
    frames, and a camera that stops sending is an error that stops the pipeline."""
    import sys

    sdk = _FakeSDK([_fake_frameset(n, 20000) for n in (1, 2, 5)])
    monkeypatch.setitem(sys.modules, "pyrealsense2", sdk)
    live = open_live_camera("realsense@320x240@30")
    assert (live.camera().width, live.camera().fx) == (320, 300.0)
    got = []
    with pytest.raises(DatasetError, match="sent no frames"):
        for frame in live.frames():
            got.append(frame)
    assert [f.rgb[0, 0, 0] for f in got] == [1, 2, 5] and live.stats.dropped == 2
    assert all((f.depth_mm == 2000).all() and f.depth_mm.dtype == np.uint16 for f in got)  # 20000 x 0.1 mm
    assert got[1].stamp_ns - got[0].stamp_ns == pytest.approx(33.3e6) and sdk.stopped
