"""The robot detector as an ONNX graph: the camera's frames in as they come, the heads' answers out.

Input ``frames`` (N, H, W, 3 x frames) uint8 RGB, the frame (and for a two-frame detector the one
before it, stacked on the channels) exactly as the camera gives it; outputs the detector's named
answers (configs/detector.py), which ``model.detector.decode`` turns into robots as it does torch's.
After writing, the graph is run by onnxruntime beside torch on the same frames: answers that differ
by more than ``TOLERANCE`` are an error, and the file is not kept.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_path, check_output_file
from deeptrack_cli.model.detector import RobotDetector, answer
from deeptrack_cli.model.export import _exporter_quiet, require_exporter
from deeptrack_cli.streams import stream

TOLERANCE = 1e-4


class CameraFrames(nn.Module):
    """The detector taking uint8 NHWC frames; returns its outputs as a tuple in ``names`` order."""

    def __init__(self, model: RobotDetector):
        super().__init__()
        self.model = model.eval()
        self.names = model.config.outputs

    def forward(self, frames: torch.Tensor):
        outputs = self.model(frames.permute(0, 3, 1, 2).float() / 255.0)
        return tuple(outputs[name] for name in self.names)


def example_frames(model: RobotDetector, batch: int = 2, seed: int = 0) -> np.ndarray:
    config = model.config
    return stream(seed).integers(0, 256, (batch, config.height, config.width, 3 * config.frames), dtype=np.uint8)


def export_detector(model: RobotDetector, path: str | Path, overwrite: bool = False,
                    source: str | Path | None = None) -> tuple[Path, float]:
    """Write ``model`` as ONNX (batch size free) to ``path``, atomically, once onnxruntime answers as torch does;
    the path and the largest difference seen."""
    check_output_file(path, overwrite, inputs={"--model": source})
    require_exporter("onnxruntime")
    import onnxruntime  # installed: checked above
    wrapped = CameraFrames(model).eval()
    frames = example_frames(model)
    try:
        with atomic_path(path) as tmp:
            with _exporter_quiet():
                program = torch.onnx.export(wrapped, (torch.from_numpy(frames),), input_names=["frames"],
                                            output_names=list(wrapped.names),
                                            dynamic_shapes={"frames": {0: torch.export.Dim("batch")}}, dynamo=True,
                                            verbose=False)
                program.save(str(tmp))
            difference = _largest_difference(model, str(tmp), frames, onnxruntime)
            if not difference <= TOLERANCE:
                raise UserInputError(f"the ONNX graph answers up to {difference:.2g} away from torch (more than "
                                     f"{TOLERANCE:g}); nothing written, report it with the checkpoint")
    except OSError as err:
        raise UserInputError(f"--out {path}: cannot write it ({err.strerror or err}); choose another --out") from None
    return Path(path), difference


def _largest_difference(model: RobotDetector, graph: str, frames: np.ndarray, onnxruntime) -> float:
    want = answer(model.eval(), frames)
    session = onnxruntime.InferenceSession(graph, providers=["CPUExecutionProvider"])
    got = dict(zip([o.name for o in session.get_outputs()], session.run(None, {"frames": frames}), strict=True))
    return max(float(np.abs(got[name] - want[name]).max()) for name in model.config.outputs)
