"""`deeptrack combine`: a thin wrapper over deeptrack_cli.model.checkpoint.write_ensemble."""

from __future__ import annotations

from pathlib import Path

import typer

from deeptrack_cli.cli.common import user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.train import CombineConfig
from deeptrack_cli.errors import UserInputError


@config_command(CombineConfig, "combine", field_options(CombineConfig))
def combine_command(source: ConfigSource) -> None:
    """Several pair networks as one checkpoint: `evaluate` and `track` average their answers."""
    from deeptrack_cli.model.checkpoint import write_ensemble

    with user_errors():
        config = source.build()
        if Path(config.out).exists() and not config.overwrite:
            raise UserInputError(f"{config.out} exists; pass --overwrite to replace it, or another --out")
        path = write_ensemble(list(config.models), config.out)
    typer.echo(f"wrote {path}: {len(config.models)} networks, their class probabilities averaged")
