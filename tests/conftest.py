"""Shared fixtures.  The real GMRPD example frames are read from
``$DRIVABLE_DATA/gmrpd-examples`` (default ``../shared/data`` next to the
project).  Without them the real-frame tests are skipped, unless
``DRIVABLE_REQUIRE_DATA=1`` (set by CI) makes their absence a failure.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
FRAME_NAMES = [f"example0{i}.png" for i in range(1, 6)]


def data_root() -> Path:
    env = os.environ.get("DRIVABLE_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def gmrpd_dir() -> Path:
    d = data_root() / "gmrpd-examples"
    if not (d / "rgb").is_dir():
        msg = f"real GMRPD example frames not found at {d} (set DRIVABLE_DATA)"
        if os.environ.get("DRIVABLE_REQUIRE_DATA") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return d


@pytest.fixture(scope="session")
def real_frames(gmrpd_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    from drivable.dataset import read_depth, read_label, read_rgb
    from drivable.geometry import GMRPD_GEOMETRY

    frames = {}
    for name in FRAME_NAMES:
        frames[name] = {
            "rgb": read_rgb(gmrpd_dir / "rgb" / name),
            "depth": read_depth(gmrpd_dir / "depth_u16" / name),
            "gt": GMRPD_GEOMETRY.nearest_to_proc(read_label(gmrpd_dir / "label" / name)),
            "reference": read_label(gmrpd_dir / "reference-sslg" / name),
        }
    return frames


@pytest.fixture(autouse=True, scope="session")
def _single_thread_opencv() -> None:
    cv2.setNumThreads(1)
