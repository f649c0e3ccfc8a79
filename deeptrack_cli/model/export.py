"""A checkpoint as an ONNX graph in physical units, for robots that run onnxruntime, not torch.

Inputs: ``image1`` and ``image2`` (N, 3, S, S) uint8 RGB at the network's input size (the
band of rows in the model config's ``input_rows``, the whole frame by default, resized as
``model.inference.resize_square`` does; with a ``window`` in the model config, the pair cut
as ``model.window.network_pair`` does, ``config.channels`` of them), and for a follower
``own_velocity`` (N, 2) float32 [v m/s, w rad/s], and for a follower with a target hint ``hint``
(N, 3) float32 [distance m, bearing rad, known 0 or 1]. Outputs: the network's named outputs with
the scales undone: ``pose`` [m, rad, rad], ``velocity`` [m/s, rad/s], ``visible`` a
probability, ``class_logits`` as they are.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import logging
import warnings
from collections.abc import Iterator
from pathlib import Path

import torch
from torch import nn

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_path, check_output_file
from deeptrack_cli.model.network import (
    FREE_RANGE,
    FREE_RANGE_SCALE,
    POSE,
    POSE_SCALE,
    VELOCITY,
    VELOCITY_SCALE,
    VISIBLE_LOGIT,
    DeepTrackNet,
)

VISIBLE = "visible"


class PhysicalUnits(nn.Module):
    """The network with its input and output scales folded in; returns a tuple in ``names`` order."""

    def __init__(self, model: DeepTrackNet):
        super().__init__()
        self.model = model.eval()
        self.register_buffer("velocity_scale", torch.tensor(VELOCITY_SCALE, dtype=torch.float32))
        self.register_buffer("pose_scale", torch.tensor(POSE_SCALE, dtype=torch.float32))
        self.names = tuple(VISIBLE if name == VISIBLE_LOGIT else name for name in model.output_names)

    @property
    def input_names(self) -> tuple[str, ...]:
        base = ("image1", "image2")
        own = ("own_velocity",) if self.model.config.own_velocity_input else ()
        hint = ("hint",) if self.model.config.target_hint else ()
        return (*base, *own, *hint)

    def forward(self, image1: torch.Tensor, image2: torch.Tensor, own_velocity: torch.Tensor | None = None,
                hint: torch.Tensor | None = None):
        own = None if own_velocity is None else own_velocity / self.velocity_scale
        outputs = self.model(image1, image2, own, hint)
        physical = []
        for name in self.model.output_names:  # in ``names`` order, whatever order the heads were computed in
            value = outputs[name]
            if name == FREE_RANGE:
                value = value * FREE_RANGE_SCALE  # m
            elif name == POSE:
                value = value * self.pose_scale
            elif name == VELOCITY:
                value = value * self.velocity_scale
            elif name == VISIBLE_LOGIT:
                value = torch.sigmoid(value)
            physical.append(value)
        return tuple(physical)


def example_inputs(model: DeepTrackNet, batch: int = 1) -> tuple[torch.Tensor, ...]:
    size = model.config.input_size
    images = torch.zeros((batch, model.config.channels, size, size), dtype=torch.uint8)
    own = (torch.zeros((batch, 2)),) if model.config.own_velocity_input else ()
    hint = (torch.zeros((batch, 3)),) if model.config.target_hint else ()
    return (images, images.clone(), *own, *hint)


def require_exporter(*more: str) -> None:
    """Refuse in one line when a module torch's ONNX exporter needs (onnx, onnxscript), or one of ``more``
    (onnxruntime, to check a graph), is not installed: say so before the export fails deep inside."""
    names = ("onnx", "onnxscript", *more)
    missing = [name for name in names if importlib.util.find_spec(name) is None]
    if missing:
        raise UserInputError(f"ONNX export needs {', '.join(names)} ({', '.join(missing)} missing): "
                             "pip install -e '.[export]'")


def export_onnx(model: DeepTrackNet, path: str | Path, overwrite: bool = False, source: str | Path | None = None
                ) -> Path:
    """Write ``model`` as ONNX (batch size free) to ``path``, atomically; an existing file only with ``overwrite``,
    never ``source`` (the checkpoint it was read from)."""
    check_output_file(path, overwrite, inputs={"--model": source})
    require_exporter()
    wrapped = PhysicalUnits(model).eval()
    inputs = example_inputs(model)
    batch = torch.export.Dim("batch")
    shapes = {name: {0: batch} for name in wrapped.input_names}
    try:
        with atomic_path(path) as tmp, _exporter_quiet():
            program = torch.onnx.export(wrapped, inputs, input_names=list(wrapped.input_names),
                                        output_names=list(wrapped.names), dynamic_shapes=shapes, dynamo=True,
                                        verbose=False)
            program.save(str(tmp))
    except OSError as err:  # the folder checks passed, the file system still said no (full, read-only mount)
        raise UserInputError(f"--out {path}: cannot write it ({err.strerror or err}); choose another --out") from None
    return Path(path)


@contextlib.contextmanager
def _exporter_quiet() -> Iterator[None]:
    """The exporter's progress prints, log lines and deprecation warnings held back: they say nothing
    about the graph written (a failure still raises)."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)
