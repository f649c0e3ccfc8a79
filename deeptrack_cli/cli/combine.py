"""`deeptrack combine`: a thin wrapper over model.checkpoint.write_ensemble and train.combine_cv."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.common import user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.train import CombineConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.train.kinds.pairs import PAIR_KIND


@config_command(CombineConfig, "combine", field_options(CombineConfig))
def combine_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="--runs: continue an interrupted combination in --out at the fold "
                                            "it stopped in."),
) -> None:
    """Several pair networks as one checkpoint (`evaluate` and `track` average their answers), or the
    Table 1 of finished cross-validations' networks combined fold by fold."""
    with user_errors():
        config = source.build()
        if config.runs:
            # torch: only when the command runs
            from deeptrack_cli.train.combine_cv import combine_cross_validations

            result = combine_cross_validations(config, on_fold=lambda k, n: typer.echo(f"fold {k}/{n}", err=True),
                                               resume=resume)
            typer.echo(PAIR_KIND.format_cv(result))
            return
        # torch: only when the command runs
        from deeptrack_cli.model.checkpoint import write_ensemble

        if not config.models:
            raise UserInputError("give --models A.pt,B.pt (checkpoints) or --runs RUN,RUN (cross-validations)")
        check_outputs({"--out": config.destination}, {"--models": config.models}, config.overwrite)
        path = write_ensemble(list(config.models), config.destination)
    typer.echo(f"wrote {path}: {len(config.models)} networks, their class probabilities averaged")
