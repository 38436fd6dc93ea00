"""Which way up a camera is, judged on five frames (:mod:`drivable.orientation`), on
synthetic sets of every camera preset and mounting, hanging upside down and upright.

    python benchmarks/orientation.py [--n 5] [--seed 3] [--workers 2] [--cameras d415 d435 ...]

For every preset, mounting (wheelchair, robot, cart, the wheelchair rolled +-8 deg),
way up (hanging upside down, upright) and scene kind (plain; with boundaries and
markings) it renders ``--n`` frames and runs :func:`~drivable.orientation.judge_orientation`
on them with the camera taken as upright, as ``label`` does where nothing says which
way up it is.  Prints a Markdown table: per preset and way up, the sets judged upside
down and the frames of each set that show their ground only turned (and only as
taken); then the verdicts on GMRPD's five real frames.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import replace  # noqa: E402

from drivable.cameras import CAMERAS  # noqa: E402
from drivable.dataset import example_data_dir, list_frames, read_frame  # noqa: E402
from drivable.geometry import GMRPD_GEOMETRY, D415, default_geometry  # noqa: E402
from drivable.orientation import judge_orientation  # noqa: E402
from drivable.parallel import init_worker  # noqa: E402
from drivable.synth import SynthConfig, render_frame, sample_scene  # noqa: E402
from drivable.synth.scene import ranges_for  # noqa: E402

MOUNTINGS = {"wheelchair": ("wheelchair", None), "robot": ("robot", None), "cart": ("cart", None),
             "wheelchair, roll +-8": ("wheelchair", (-8.0, 8.0))}


def judge_set(camera_name: str, mounting: str, hanging: bool, features: bool, n: int, seed: int) -> tuple:
    """The vote on ``n`` frames of one set: (camera, mounting, hanging, features, frames, turned, as_taken, upside down?)."""
    init_worker()
    taken = CAMERAS[camera_name]  # (as label takes a camera nothing says the orientation of: upright)
    rendered = replace(taken, upside_down=hanging)
    mount, roll = MOUNTINGS[mounting]
    ranges = replace(ranges_for(rendered, mount, roll_deg=roll), boundary_features=features, ground_markings=features)
    config = SynthConfig(camera=rendered, ranges=ranges)
    frames = []
    for k in range(n):
        f = render_frame(sample_scene(seed * 1000 + k, ranges, rendered, default_geometry(rendered)), config)
        frames.append((f["rgb"], f["depth_mm"]))
    vote = judge_orientation(frames, taken, default_geometry(taken))
    return camera_name, mounting, hanging, features, vote.frames, vote.turned, vote.as_taken, vote.other_way_up


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cameras", nargs="+", default=list(CAMERAS))
    args = ap.parse_args()
    jobs = [(c, m, h, f, args.n, args.seed) for c in args.cameras for h in (True, False) for m in MOUNTINGS for f in (False, True)]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(judge_set, *zip(*jobs)))
    print(f"{args.n} synthetic frames a set (seed {args.seed}); the camera taken as upright, as label takes it where nothing says\n")
    print("| camera | mounted | sets judged upside down | frames showing the ground only turned, each set (only as taken) |")
    print("|---|---|---|---|")
    for camera in args.cameras:
        for hanging in (True, False):
            rows = [r for r in results if r[0] == camera and r[2] == hanging]
            votes = " ".join(f"{r[5]}/{r[4]}" + (f" ({r[6]})" if r[6] else "") for r in rows)
            print(f"| {camera} | {'upside down' if hanging else 'upright'} | {sum(r[7] for r in rows)} of {len(rows)} | {votes} |")
    init_worker()
    gmrpd = [read_frame(ref)[:2] for ref in list_frames(example_data_dir())]
    vote = judge_orientation(gmrpd, D415, GMRPD_GEOMETRY)
    print(f"\nGMRPD's {vote.frames} real frames: {vote.turned} show the ground only turned, {vote.as_taken} only as taken; "
          f"judged {'upside down' if vote.other_way_up else 'upright'}")


if __name__ == "__main__":
    main()
