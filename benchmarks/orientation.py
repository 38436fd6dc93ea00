"""How a camera is mounted, judged on five frames (:mod:`drivable.orientation`), on
synthetic sets of every camera preset and mounting: hanging upside down, on either
side, and upright.

    python benchmarks/orientation.py [--n 5] [--seed 3] [--workers 2] [--cameras d415 d435 ...] [--rolls 180 90 270 0]

For every preset, mounting (wheelchair, robot, cart, the wheelchair rolled +-8 deg),
roll as mounted (upside down, on the right side, on the left side, upright) and scene
kind (plain; with boundaries and markings) it renders ``--n`` frames and runs
:func:`~drivable.orientation.judge_orientation` on them with the camera taken as
upright, as ``label`` does where nothing says how it is mounted.  Prints a Markdown
table: per preset and roll, the sets judged as mounted, those judged turned another
way than mounted, and the frames of each set counted for the turn judged (or the one
most voted for; and those counted for the camera as taken); then the verdicts on
GMRPD's five real frames, as recorded and turned as its D415 would record them
hanging or on either side.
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
from drivable.orientation import judge_orientation, turn_words  # noqa: E402
from drivable.parallel import init_worker  # noqa: E402
from drivable.sslg.mounting import turned  # noqa: E402
from drivable.synth import SynthConfig, render_frame, sample_scene  # noqa: E402
from drivable.synth.scene import ranges_for  # noqa: E402

MOUNTINGS = {"wheelchair": ("wheelchair", None), "robot": ("robot", None), "cart": ("cart", None),
             "wheelchair, roll +-8": ("wheelchair", (-8.0, 8.0))}


def judge_set(camera_name: str, mounting: str, roll: int, features: bool, n: int, seed: int) -> tuple:
    """The vote on ``n`` frames of one set: (camera, mounting, roll, features, frames, turn judged, frames only
    at the turn judged (or at the most voted turn), frames only as taken)."""
    init_worker()
    taken = CAMERAS[camera_name]  # (as label takes a camera nothing says the orientation of: upright)
    rendered = replace(taken, mounted_roll=roll)
    mount, wobble = MOUNTINGS[mounting]
    ranges = replace(ranges_for(rendered, mount, roll_deg=wobble), boundary_features=features, ground_markings=features)
    config = SynthConfig(camera=rendered, ranges=ranges)
    frames = []
    for k in range(n):
        f = render_frame(sample_scene(seed * 1000 + k, ranges, rendered, default_geometry(rendered)), config)
        frames.append((f["rgb"], f["depth_mm"]))
    vote = judge_orientation(frames, taken, default_geometry(taken))
    shown = vote.turn or vote.leading_turn
    return camera_name, mounting, roll, features, vote.frames, vote.turn, vote.only.get(shown, 0) if shown else 0, vote.as_taken


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cameras", nargs="+", default=list(CAMERAS))
    ap.add_argument("--rolls", nargs="+", type=int, default=[180, 90, 270, 0], choices=[0, 90, 180, 270])
    args = ap.parse_args()
    jobs = [(c, m, r, f, args.n, args.seed) for c in args.cameras for r in args.rolls for m in MOUNTINGS for f in (False, True)]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(judge_set, *zip(*jobs)))
    print(f"{args.n} synthetic frames a set (seed {args.seed}); the camera taken as upright, as label takes it where nothing says\n")
    print("| camera | mounted | sets judged as mounted | judged turned, wrongly | frames counted for the turn judged "
          "(or voted most), each set (for the camera as taken) |")
    print("|---|---|---|---|---|")
    for camera in args.cameras:
        for roll in args.rolls:
            rows = [r for r in results if r[0] == camera and r[2] == roll]
            votes = " ".join(f"{r[6]}/{r[4]}" + (f" ({r[7]})" if r[7] else "") for r in rows)
            wrong = sum(1 for r in rows if r[5] and r[5] != roll)
            print(f"| {camera} | {turn_words(roll)} | {sum(r[5] == roll for r in rows)} of {len(rows)} | {wrong} | {votes} |")
    init_worker()
    gmrpd = [read_frame(ref)[:2] for ref in list_frames(example_data_dir())]
    vote = judge_orientation(gmrpd, D415, GMRPD_GEOMETRY)
    print(f"\nGMRPD's {vote.frames} real frames: {vote.turned} counted for a turn, {vote.as_taken} for the camera as taken; "
          f"judged {turn_words(vote.turn)}")
    for roll in (180, 90, 270):  # (turned as its D415 would record them mounted so: the camera and its crop turned alike)
        back = (360 - roll) % 360
        taken = replace(replace(D415, mounted_roll=back).upright(), mounted_roll=0)
        vote = judge_orientation([(turned(rgb, -roll), turned(d, -roll)) for rgb, d in gmrpd], taken, GMRPD_GEOMETRY.turned(back))
        print(f"  turned as mounted {turn_words(roll)}: {vote.only.get(roll, 0)} of {vote.frames} counted for that turn; "
              f"judged {turn_words(vote.turn)}")


if __name__ == "__main__":
    main()
