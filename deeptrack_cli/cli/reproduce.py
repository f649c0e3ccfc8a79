"""`deeptrack reproduce`: a thin wrapper over deeptrack_cli.reproduce."""

from __future__ import annotations

from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.configs.reproduce import ReproduceConfig, quick_config


def reproduce_command(
    out: Path | None = typer.Option(None, help="Run folder (default: runs/paper, or runs/quick with --quick)."),
    quick: bool = typer.Option(False, help="The same pipeline scaled down: minutes instead of an hour."),
    data: Path | None = typer.Option(None, help="Use this dataset instead of collecting one."),
) -> None:
    """The paper's experiment end to end: collect, split, cv (Table 1), train, track, report.md."""
    from deeptrack_cli.reproduce.pipeline import reproduce
    from deeptrack_cli.reproduce.report import write_report

    with user_errors():
        config = quick_config() if quick else ReproduceConfig()
        changes = {"out": str(out)} if out else {}
        if data:
            changes["data"] = str(data)
        if changes:
            import dataclasses

            config = dataclasses.replace(config, **changes)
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
