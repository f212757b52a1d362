"""CLID inference speed on the CPU: frames per second at 320x240 (batched, no_grad).

    .venv/bin/python bench/bench_clid.py [--model results/clid/model.pt] [--threads 2]
        [--batch 8] [--frames 64] [--height 240 --width 320]

Without --model it times a freshly initialised network of the default config (the speed
depends only on the architecture, not on the weights).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from lightning_pipe.clid.checkpoint import load_model
from lightning_pipe.clid.config import model_config, parse_params
from lightning_pipe.clid.infer import decompose, match_training_resolution
from lightning_pipe.clid.model import CLIDNet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="checkpoint (default: untrained default-config network)")
    parser.add_argument("--params", default="{}", help="clid params JSON (model size)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--frames", type=int, default=64)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--width", type=int, default=320)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.model:
        model, meta = load_model(args.model)
        match_training_resolution(model, meta, args.height)  # as `relight` does
    else:
        torch.manual_seed(0)
        model = CLIDNet(model_config(parse_params(args.params))).eval()
    rng = np.random.default_rng(0)
    images = rng.uniform(0, 0.6, (args.batch, args.height, args.width, 3)).astype(np.float32)
    levels = np.full(args.batch, 0.5, dtype=np.float32)
    decompose(model, images, levels)  # warm-up
    batches = max(1, args.frames // args.batch)
    started = time.perf_counter()
    for _ in range(batches):
        decompose(model, images, levels)
    elapsed = time.perf_counter() - started
    n = batches * args.batch
    params = sum(p.numel() for p in model.parameters())
    print(f"CLID {model.config.to_json()} ({params / 1e3:.0f} k parameters, U-Net input pooled "
          f"{model.encoder.input_scale}x), "
          f"{args.width}x{args.height}, batch {args.batch}, {args.threads} threads: "
          f"{n / elapsed:.1f} frames/s ({1e3 * elapsed / n:.1f} ms/frame)")


if __name__ == "__main__":
    main()
