"""`deeptrack baseline`: a thin wrapper over deeptrack_cli.baseline."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.baseline import BaselineConfig


@config_command(BaselineConfig, "baseline", field_options(BaselineConfig))
def baseline_command(source: ConfigSource) -> None:
    """A baseline without learning: the velocity from the target's detected pose in I1 and I2, per fold as cv."""
    # matplotlib and the reader's modules: when the command runs, so that --help is quick
    from deeptrack_cli.baseline.evaluate import format_baseline, run_baseline

    with user_errors():
        config = source.build()
        with ProgressReporter("baseline", "pairs") as bar:
            result = run_baseline(config, on_progress=bar)
    typer.echo(format_baseline(result))
    typer.echo(f"wrote {result.folder}/baseline.json, baseline.csv, pairs.csv, confusion.png, split.json")
