"""Deployment: a Controller that turns one camera image into the next light command.

``Controller.step(image, previous_level) -> level`` is what a robot's control loop calls
(at 0.5-1 Hz): linear RGB at any size in, one of the candidate levels out. The torch and
the ONNX Runtime back ends share preprocessing and the logits -> level mapping, so the
exported model is a drop-in replacement (``export_onnx``).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.errors import InputError
from lightning_pipe.policy.preprocess import policy_input

ONNX_FORMAT = "lightning_pipe.policy.onnx/1"
ONNX_OPSET = 17


class _ControllerBase:
    """Preprocessing and level mapping shared by the back ends."""

    def __init__(self, levels: Sequence[float], input_width: int, input_height: int):
        self.levels = np.asarray(levels, dtype=np.float32)
        self.input_width = int(input_width)
        self.input_height = int(input_height)

    def _logits(self, image_nchw: np.ndarray, previous: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def check_config(self, params, source: str | Path) -> None:
        """Refuse a model made for other levels or another input size than ``params``."""
        problems = []
        if len(self.levels) != params.num_levels or not np.allclose(self.levels, params.levels,
                                                                    atol=1e-6):
            problems.append(f"levels {self.levels.tolist()} (config: {list(params.levels)})")
        if (self.input_width, self.input_height) != (params.input_width, params.input_height):
            problems.append(f"input size {self.input_width}x{self.input_height} (config: "
                            f"{params.input_width}x{params.input_height})")
        if problems:
            raise InputError(source, "policy model is of another config: " + "; ".join(problems))

    def prepare(self, image: np.ndarray) -> np.ndarray:
        """(H, W, 3) linear RGB -> (1, 3, h, w) float32 network input (raises ImageProblem)."""
        small = policy_input(image, self.input_width, self.input_height)
        return np.ascontiguousarray(small.transpose(2, 0, 1)[None])

    def _check_level(self, previous_level: float) -> float:
        level = float(previous_level)
        if not math.isfinite(level) or not 0.0 <= level <= 1.0:
            raise ValueError(f"previous light level must be in [0, 1], got {previous_level!r}")
        return level

    def logits(self, image: np.ndarray, previous_level: float) -> np.ndarray:
        """(K,) logits over the candidate levels."""
        level = self._check_level(previous_level)
        return self._logits(self.prepare(image), np.array([[level]], dtype=np.float32))[0]

    def decide(self, image: np.ndarray, previous_level: float) -> int:
        """Index of the commanded level."""
        return int(np.argmax(self.logits(image, previous_level)))

    def step(self, image: np.ndarray, previous_level: float) -> float:
        """The next light command for ``image`` (taken under ``previous_level``)."""
        return float(self.levels[self.decide(image, previous_level)])


class Controller(_ControllerBase):
    """The torch back end (loads a policy checkpoint; one thread unless told otherwise)."""

    def __init__(self, model, levels: Sequence[float], input_width: int, input_height: int):
        super().__init__(levels, input_width, input_height)
        self.model = model.eval()

    @classmethod
    def from_checkpoint(cls, path: str | Path, params=None) -> Controller:
        from lightning_pipe.policy.checkpoint import load_policy

        model, meta = load_policy(path, params)
        cfg = meta["config"]
        return cls(model, cfg["levels"], cfg["input_width"], cfg["input_height"])

    def _logits(self, image_nchw: np.ndarray, previous: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            return self.model(torch.from_numpy(image_nchw), torch.from_numpy(previous)).numpy()


class OnnxController(_ControllerBase):
    """The ONNX Runtime back end: no torch needed on the robot."""

    def __init__(self, path: str | Path, threads: int = 1):
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise InputError(path, "ONNX model does not exist")
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), options,
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise InputError(path, f"not a loadable ONNX model ({exc})") from exc
        meta = self.session.get_modelmeta().custom_metadata_map
        if meta.get("format") != ONNX_FORMAT:
            raise InputError(path, f"ONNX metadata format is {meta.get('format')!r}, "
                                   f"expected {ONNX_FORMAT!r}")
        super().__init__(json.loads(meta["levels"]), int(meta["input_width"]),
                         int(meta["input_height"]))

    def _logits(self, image_nchw: np.ndarray, previous: np.ndarray) -> np.ndarray:
        return self.session.run(["logits"], {"image": image_nchw, "previous_level": previous})[0]


def export_onnx(checkpoint: str | Path, output: str | Path, params=None) -> dict[str, object]:
    """Export a policy checkpoint to ONNX (batch axis dynamic, metadata: levels, input size)."""
    import onnx
    import torch

    from lightning_pipe.policy.checkpoint import load_policy

    model, meta = load_policy(checkpoint, params)
    cfg = meta["config"]
    example = (torch.zeros(1, 3, cfg["input_height"], cfg["input_width"]),
               torch.zeros(1, 1))
    with atomic_path(output) as tmp, warnings.catch_warnings():
        # The legacy (TorchScript) exporter is deprecated but needs no onnxscript; the input
        # size is fixed by the checkpoint, so the tracer's constant padding is exact.
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(model, example, str(tmp), dynamo=False, opset_version=ONNX_OPSET,
                          input_names=["image", "previous_level"], output_names=["logits"],
                          dynamic_axes={"image": {0: "batch"}, "previous_level": {0: "batch"},
                                        "logits": {0: "batch"}})
        proto = onnx.load(str(tmp))
        for key, value in {"format": ONNX_FORMAT, "levels": json.dumps(cfg["levels"]),
                           "input_width": str(cfg["input_width"]),
                           "input_height": str(cfg["input_height"])}.items():
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.checker.check_model(proto)
        onnx.save(proto, str(tmp))
    return {"path": str(output), "bytes": Path(output).stat().st_size, "opset": ONNX_OPSET}
