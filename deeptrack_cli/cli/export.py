"""`deeptrack export`: a thin wrapper over deeptrack_cli.model.export."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.common import user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.train import ExportConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.paths import check_outputs


@config_command(ExportConfig, "export", field_options(ExportConfig))
def export_command(source: ConfigSource) -> None:
    """Write a checkpoint as ONNX: uint8 images (and the own velocity) in, outputs in m, rad, m/s."""
    # torch: only when the command runs
    from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind, load_checkpoint, model_from_checkpoint
    from deeptrack_cli.model.export import PhysicalUnits, export_onnx

    with user_errors():
        config = source.build()
        if not config.model:
            raise UserInputError("--model is missing; pass a checkpoint, e.g. --model models/follower.pt")
        check_outputs({"--out": config.out}, {"--model": config.model}, config.overwrite)
        if checkpoint_kind(config.model) == DETECTOR_KIND:
            return _export_detector(config)
        model = model_from_checkpoint(load_checkpoint(config.model))
        path = export_onnx(model, config.out, config.overwrite, source=config.model)
    wrapped = PhysicalUnits(model)
    typer.echo(f"wrote {path}: inputs {', '.join(wrapped.input_names)} "
               f"({model.config.input_size}x{model.config.input_size} uint8 RGB, NCHW); "
               f"outputs {', '.join(wrapped.names)}")


def _export_detector(config: ExportConfig) -> None:
    """A robot detector as ONNX, checked to answer as torch does."""
    # torch: only when the command runs
    from deeptrack_cli.model.detector_checkpoint import load_detector
    from deeptrack_cli.model.detector_export import export_detector

    model, _ = load_detector(config.model)
    path, difference = export_detector(model, config.out, config.overwrite, source=config.model)
    c = model.config
    typer.echo(f"wrote {path}: input frames ({c.height}x{c.width}x{3 * c.frames} uint8 RGB, NHWC); outputs "
               f"{', '.join(c.outputs)}; onnxruntime answers within {difference:.1e} of torch")
