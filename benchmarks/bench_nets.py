"""Speed and memory of the segmentation networks on this machine.

    python benchmarks/bench_nets.py [--models ...] [--widths 0.25 1.0] [--sizes 240x320 480x640] [--threads 2]

For every model, width and input size: inference ms per batch (batch 1 and 4,
fp32 and bf16 autocast), frames per second at batch 1, one training step
(forward + backward + SGD) at batch 4 in fp32 and in bf16 autocast, and the peak resident memory (each
configuration runs in a process of its own, so the peak is its own).  Prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import torch

from drivable.nets import MODELS, build_model, count_parameters
from drivable.nets.train import native_bf16


def _time(fn, repeats: int) -> float:
    fn()  # warm-up
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t) / repeats * 1000


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(name: str, width: float, size: str, threads: int, repeats: int) -> dict:
    torch.set_num_threads(threads)
    h, w = (int(v) for v in size.split("x"))
    model = build_model(name, 3, width).eval()
    x1 = (torch.randn(1, 3, h, w), torch.rand(1, 1, h, w))
    x4 = (torch.randn(4, 3, h, w), torch.rand(4, 1, h, w))
    with torch.no_grad():
        t1 = _time(lambda: model(*x1), repeats)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            t1b = _time(lambda: model(*x1), repeats)
        t4 = _time(lambda: model(*x4), max(repeats // 2, 1))
    model.train()
    opt = torch.optim.SGD(model.parameters(), lr=1e-3, momentum=0.9)
    target = torch.randint(0, 3, (4, h, w))

    def step() -> None:
        loss = torch.nn.functional.cross_entropy(model(*x4), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    ts = _time(step, max(repeats // 2, 1))

    def step_bf16() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            logits = model(*x4)
        loss = torch.nn.functional.cross_entropy(logits.float(), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    tsb = _time(step_bf16, max(repeats // 2, 1))
    return {"params_m": count_parameters(model) / 1e6, "b1": t1, "b1_bf16": t1b, "b4": t4, "train_b4": ts, "train_b4_bf16": tsb,
            "peak_mb": peak_mb()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", nargs="+", default=list(MODELS))
    ap.add_argument("--widths", type=float, nargs="+", default=[0.25])
    ap.add_argument("--sizes", nargs="+", default=["240x320"])
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--single", nargs=3, metavar=("MODEL", "WIDTH", "SIZE"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.single:
        print(json.dumps(measure(args.single[0], float(args.single[1]), args.single[2], args.threads, args.repeats)))
        return
    native = {True: "native bfloat16 (AMX-BF16 or AVX512-BF16)", False: "no native bfloat16: bf16 autocast is emulated",
              None: "bfloat16 support unknown"}[native_bf16()]
    print(f"PyTorch {torch.__version__}, {args.threads} threads; this CPU: {native}\n")
    print("| model | width | size | params (M) | infer b1 fp32 ms | fps b1 | infer b1 bf16 ms | infer b4 fp32 ms | train step b4 ms "
          "| train step b4 bf16 ms | peak RSS MB |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.models:
        for width in args.widths:
            for size in args.sizes:
                cmd = [sys.executable, __file__, "--single", name, str(width), size, "--threads", str(args.threads), "--repeats", str(args.repeats)]
                r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])
                print(
                    f"| {name} | {width} | {size} | {r['params_m']:.2f} | {r['b1']:.1f} | {1000 / r['b1']:.1f} | "
                    f"{r['b1_bf16']:.1f} | {r['b4']:.1f} | {r['train_b4']:.1f} | {r['train_b4_bf16']:.1f} | {r['peak_mb']:.0f} |"
                )


if __name__ == "__main__":
    main()
