"""The label generator's speed against another commit of this repository, in one run.

    python benchmarks/bench_against.py REV [--mode default] [--rounds 3] [--repeats 25] [--data DIR]

Absolute times on a shared machine drift by up to 2x from day to day, so a speed
claim ("within 10 % of what it was") needs both versions measured side by side.
This checks ``REV`` out into a temporary git worktree and, for ``--rounds``
rounds, times the five real frames (or ``--data``) in a fresh process of each
version in turn: per stage and in total, the minimum over ``--repeats`` runs of
each frame, averaged over the frames, single-threaded.  Prints a Markdown table
and the ratio of the totals per round.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run inside each version's own process; only the API every version has.
_TIMER = """
import json, sys, time
import cv2, numpy as np
cv2.setNumThreads(1)
from drivable import generate_label, params_for_mode
from drivable.dataset import list_frames, read_depth, read_rgb
data, mode, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
frames = [(read_rgb(r.rgb), read_depth(r.depth)) for r in list_frames(data)]
params = params_for_mode(mode)
best, stages = [float("inf")] * len(frames), {}
for _ in range(repeats):
    for i, f in enumerate(frames):
        t = time.perf_counter(); res = generate_label(*f, params); dt = time.perf_counter() - t
        best[i] = min(best[i], dt)
        for k, v in res.timings_ms.items():
            s = stages.setdefault(k, [float("inf")] * len(frames)); s[i] = min(s[i], v)
out = {k: float(np.mean(v)) for k, v in stages.items()}
out["total"] = 1000 * float(np.mean(best))
print(json.dumps(out))
"""


def time_version(src: Path, data: Path, mode: str, repeats: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", _TIMER, str(data), mode, str(repeats)], env=env, check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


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
        try:
            print(f"{args.mode} mode, {data}: ms per frame (min of {args.repeats} runs of each frame), this checkout against {args.rev}\n")
            print("| round | version | " + " | ".join(["stages", "total", "ratio"]) + " |")
            print("|---|---|---|---|---|")
            for k in range(1, args.rounds + 1):
                then = time_version(other / "src", data, args.mode, args.repeats)
                now = time_version(ROOT / "src", data, args.mode, args.repeats)
                for name, t in ((args.rev, then), ("this checkout", now)):
                    stages = ", ".join(f"{s} {v:.2f}" for s, v in t.items() if s != "total")
                    ratio = f"{now['total'] / then['total']:.3f}" if t is now else ""
                    print(f"| {k} | {name} | {stages} | {t['total']:.2f} | {ratio} |", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)], check=False)


if __name__ == "__main__":
    main()
