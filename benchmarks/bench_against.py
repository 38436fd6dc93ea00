"""The label generator's speed against another commit of this repository, in one run.

    python benchmarks/bench_against.py REV [--mode default] [--rounds 3] [--repeats 25] [--data DIR]

Absolute times on a shared machine drift by up to 2x within minutes, so a speed
claim ("within 10 % of what it was") needs both versions measured side by side.
This checks ``REV`` out into a temporary git worktree and starts one process of
each version (single-threaded, the allocator settings of this checkout's
``drivable label`` for both: :func:`drivable.parallel.keep_freed_memory`); they label the
five real frames (or ``--data``) in turn, frame by frame, which of them goes first
alternating, on one core, so that both see the same load.  Each round takes, per stage and in
total, the minimum over ``--repeats`` runs of each frame, averaged over the
frames.  Prints a Markdown table, the ratio of the totals per round and their
median.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs inside each version's own process, on the API every version has: one line
# in (a frame's index), one line out (its time and its stages' times).
_WORKER = """
import json, sys, time
import cv2
cv2.setNumThreads(1)
from drivable import generate_label, params_for_mode
from drivable.dataset import list_frames, read_depth, read_rgb
try:  # (the allocator settings of this checkout's drivable label, for both versions alike)
    import ctypes
    libc = ctypes.CDLL(None)
    libc.mallopt(-3, int(sys.argv[3])), libc.mallopt(-1, int(sys.argv[4]))
except (OSError, AttributeError):
    pass
frames = [(read_rgb(r.rgb), read_depth(r.depth)) for r in list_frames(sys.argv[1])]
params = params_for_mode(sys.argv[2])
for f in frames:
    generate_label(*f, params)  # (compiled kernels loaded, caches warm)
print(len(frames), flush=True)
for line in sys.stdin:
    f = frames[int(line)]
    t = time.perf_counter(); res = generate_label(*f, params); dt = time.perf_counter() - t
    print(json.dumps({"total": 1000 * dt, **res.timings_ms}), flush=True)
"""


def _on_one_core() -> None:
    """Both versions on the same core (they never run at once): a core that another
    machine's load shares slows both alike, not one of them."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


class Version:
    """One version's labelling process."""

    def __init__(self, src: Path, data: Path, mode: str) -> None:
        env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        from drivable.parallel import MMAP_THRESHOLD, TRIM_THRESHOLD

        argv = [sys.executable, "-c", _WORKER, str(data), mode, str(MMAP_THRESHOLD), str(TRIM_THRESHOLD)]
        self.proc = subprocess.Popen(argv, env=env, text=True, preexec_fn=_on_one_core,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        first = self.proc.stdout.readline()
        if not first.strip():
            raise SystemExit(f"the process of {src} did not start (its error is above)")
        self.n_frames = int(first)

    def label(self, index: int) -> dict[str, float]:
        self.proc.stdin.write(f"{index}\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def one_round(versions: list[Version], repeats: int) -> list[dict[str, float]]:
    """Per version: the minimum over ``repeats`` of each frame's times, averaged over the frames."""
    n = versions[0].n_frames
    best: list[list[dict[str, float]]] = [[{} for _ in range(n)] for _ in versions]
    for rep in range(repeats):
        for i in range(n):
            order = range(len(versions)) if (rep + i) % 2 == 0 else reversed(range(len(versions)))
            for v in order:
                for stage, ms in versions[v].label(i).items():
                    best[v][i][stage] = min(best[v][i].get(stage, float("inf")), ms)
    return [{stage: statistics.fmean(b[stage] for b in per_frame) for stage in per_frame[0]} for per_frame in best]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("rev", help="the commit to compare with (any git revision)")
    ap.add_argument("--mode", default="default", choices=["default", "reference", "paper"])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=25)
    ap.add_argument("--data", type=Path, default=None, help="frames to time (default: the five real GMRPD frames)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    from drivable.dataset import example_data_dir

    data = args.data or example_data_dir()
    if data is None:
        sys.exit("no frames to time: pass --data DIR (GMRPD layout) or set DRIVABLE_DATA")
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(other), args.rev], check=True)
        versions = []
        try:
            versions = [Version(other / "src", data, args.mode), Version(ROOT / "src", data, args.mode)]
            print(f"{args.mode} mode, {data}: ms per frame (min of {args.repeats} runs of each frame, the two versions "
                  f"frame by frame in turn), this checkout against {args.rev}\n")
            print("| round | version | stages | total | ratio |")
            print("|---|---|---|---|---|")
            ratios = []
            for k in range(1, args.rounds + 1):
                then, now = one_round(versions, args.repeats)
                ratios.append(now["total"] / then["total"])
                for name, t in ((args.rev, then), ("this checkout", now)):
                    stages = ", ".join(f"{s} {v:.2f}" for s, v in t.items() if s != "total")
                    ratio = f"{ratios[-1]:.3f}" if t is now else ""
                    print(f"| {k} | {name} | {stages} | {t['total']:.2f} | {ratio} |", flush=True)
            print(f"\nmedian ratio {statistics.median(ratios):.3f} (this checkout / {args.rev}; "
                  f"{1 / statistics.median(ratios):.2f}x)")
        finally:
            for v in versions:
                v.close()
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)], check=False)


if __name__ == "__main__":
    main()
