"""Per-decision latency of the ILC controller on the CPU, one thread: torch vs ONNX Runtime.

A decision is what the robot's loop pays: resize the camera frame to the policy input,
run the network, pick the level. Usage:

    .venv/bin/python bench/bench_policy.py [--model results/policy/model.pt]
        [--frame 240x320] [--decisions 300]

Without ``--model`` the default architecture (CLID encoder of the default config + head)
is benchmarked with random weights: latency does not depend on the weights.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from lightning_pipe.clid.config import ModelConfig  # noqa: E402
from lightning_pipe.clid.model import CLIDEncoder  # noqa: E402
from lightning_pipe.policy.checkpoint import policy_config, save_policy  # noqa: E402
from lightning_pipe.policy.controller import Controller, OnnxController, export_onnx  # noqa: E402
from lightning_pipe.policy.model import IlluminationPolicy, parameter_count  # noqa: E402
from lightning_pipe.policy.params import PolicyParams  # noqa: E402


def _latencies(controller, frames: list[np.ndarray], warmup: int = 10) -> np.ndarray:
    level = 0.5
    for frame in frames[:warmup]:
        level = controller.step(frame, level)
    out = []
    for frame in frames:
        start = time.perf_counter()
        level = controller.step(frame, level)
        out.append(time.perf_counter() - start)
    return np.asarray(out) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="policy checkpoint (default: random default-size model)")
    parser.add_argument("--frame", default="240x320", help="camera frame HxW (resized per decision)")
    parser.add_argument("--decisions", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    h, w = (int(v) for v in args.frame.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        model_path = Path(args.model) if args.model else Path(tmp) / "policy.pt"
        if not args.model:
            params = PolicyParams.from_json({})
            torch.manual_seed(0)
            model = IlluminationPolicy(CLIDEncoder(ModelConfig()), params.num_levels,
                                       params.hidden, params.dropout).eval()
            save_policy(model_path, model, policy_config(params, ModelConfig()), {})
        onnx_path = Path(tmp) / "policy.onnx"
        info = export_onnx(model_path, onnx_path)
        torch_ctl = Controller.from_checkpoint(model_path)
        onnx_ctl = OnnxController(onnx_path, threads=1)
        rng = np.random.default_rng(0)
        frames = [rng.uniform(0, 1, (h, w, 3)).astype(np.float32) for _ in range(16)]
        frames = [frames[i % 16] for i in range(args.decisions)]
        print(f"policy: {parameter_count(torch_ctl.model):,} parameters, checkpoint "
              f"{model_path.stat().st_size / 1e6:.2f} MB, ONNX {info['bytes'] / 1e6:.2f} MB; "
              f"input {torch_ctl.input_width}x{torch_ctl.input_height}, camera frame {w}x{h}, "
              f"1 thread, {args.decisions} decisions")
        results = {}
        for name, ctl in (("torch", torch_ctl), ("onnxruntime", onnx_ctl)):
            ms = _latencies(ctl, frames)
            results[name] = ms
            print(f"{name:12s} p50 {np.percentile(ms, 50):6.2f} ms   p99 {np.percentile(ms, 99):6.2f} ms"
                  f"   -> {1e3 / np.percentile(ms, 50):6.0f} Hz at p50 "
                  f"({1e3 / np.percentile(ms, 99):.0f} Hz at p99)")
        ratio = np.percentile(results["torch"], 50) / np.percentile(results["onnxruntime"], 50)
        print(f"onnxruntime / torch speed-up at p50: {ratio:.2f}x")


if __name__ == "__main__":
    main()
