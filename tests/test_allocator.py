"""The batch and stream processes keep freed memory for the next frame (glibc)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

FRAMES = """
import resource, sys
import numpy as np
from drivable.parallel import init_worker
if sys.argv[1] == "settings":
    init_worker()
def frame():  # (eight image-sized arrays made and freed, as a frame of the label generator does)
    arrays = [np.ones((480, 640), np.float32) for _ in range(8)]
    return sum(float(a[0, 0]) for a in arrays)
frame()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    frame()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the allocator setting is glibc's")
def test_a_worker_reuses_freed_memory_instead_of_faulting_in_fresh_pages():
    faults = {}
    for how in ("default", "settings"):
        out = subprocess.run([sys.executable, "-c", FRAMES, how], capture_output=True, text=True, check=True)
        faults[how] = int(out.stdout)
    # glibc's defaults hand most freed arrays back (some 47 000 faults here: 300 pages an array)
    assert faults["settings"] < 100 and faults["settings"] <= faults["default"], faults
