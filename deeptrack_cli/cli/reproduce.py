"""`deeptrack reproduce`: a thin wrapper over deeptrack_cli.reproduce."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options, merge
from deeptrack_cli.configs.reproduce import ReproduceConfig, quick_config

OPTIONS = field_options(ReproduceConfig)


@config_command(ReproduceConfig, "reproduce", OPTIONS)
def reproduce_command(
    source: ConfigSource,
    quick: bool = typer.Option(False, help="The same pipeline scaled down: minutes instead of an hour "
                               "(run folder runs/quick)."),
) -> None:
    """The paper's experiment end to end: collect, split, cv (Table 1), train, track, report.md."""
    # torch, pybullet, matplotlib: only when the command runs
    from deeptrack_cli.reproduce.pipeline import reproduce
    from deeptrack_cli.reproduce.report import write_report

    with user_errors():
        if quick:
            source = ConfigSource(source.cls, merge(quick_config().to_dict(), source.from_file), source.given)
        config = source.build()
        with ProgressReporter("reproduce", "items") as bar:
            def on_stage(name: str, skipped: bool) -> None:
                bar.start = None
                bar.progress.update(bar.task, description=f"{name}{' (done, skipped)' if skipped else ''}",
                                    completed=0, total=None)

            def progress(name: str):
                return lambda done, total, **_: bar(done, total)

            folder = reproduce(config, on_stage=on_stage, progress=progress)
        report = write_report(folder)
    typer.echo(f"wrote {report} and {report.with_suffix('.html')}")
