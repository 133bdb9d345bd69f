"""Time MotionDataset.sample: 100,000 windows with history 5 (budget 0.1 s).

Run: ``python benchmarks/bench_dataset.py [--motions PATH ...] [--n 100000] [--device cpu]``.
"""

from __future__ import annotations

import argparse
import time

import torch

from hmamp.motion.clip import default_motion_paths, load_clips
from hmamp.motion.dataset import MotionDataset

BUDGET_S = 0.1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", nargs="+", default=None, help="clip files or folders (default: built-in clip)")
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--history", type=int, default=5)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()

    clips = load_clips(args.motions or default_motion_paths())
    ds = MotionDataset(clips, history=args.history, device=args.device)
    gen = torch.Generator(device=args.device).manual_seed(0)
    ds.sample(args.n, gen)  # warm-up
    times = []
    for _ in range(args.repeats):
        if ds.device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        batch = ds.sample(args.n, gen)
        if ds.device.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t0)
    best, median = min(times), sorted(times)[len(times) // 2]
    print(f"clips {ds.num_clips}  windows {ds.num_windows}  batch {tuple(batch.shape)}  "
          f"torch threads {torch.get_num_threads()}  device {args.device}")
    print(f"sample({args.n}) median {median * 1e3:.2f} ms  best {best * 1e3:.2f} ms  "
          f"budget {BUDGET_S * 1e3:.0f} ms  ratio {median / BUDGET_S:.3f}")


if __name__ == "__main__":
    main()
