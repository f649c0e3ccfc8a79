"""What every subcommand shares: turning library errors into one line and exit code 2."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from deeptrack_cli.errors import UserInputError

stderr = Console(stderr=True)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Print a UserInputError as 'Error: ...' on stderr and exit 2."""
    try:
        yield
    except UserInputError as err:
        typer.echo(f"Error: {err}", err=True)
        raise typer.Exit(2) from None


class ProgressReporter:
    """A progress bar on stderr (stdout stays machine-readable): done/total, rate, time left.

    Call it with (done, total); the rate counts only what this run did, not resumed work.
    """

    def __init__(self, description: str, unit: str):
        self.unit = unit
        self.progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]:.1f} " + unit + "/s"), TimeElapsedColumn(),
            TextColumn("left"), TimeRemainingColumn(), console=stderr,
        )
        self.task = self.progress.add_task(description, total=None, rate=0.0)
        self.start: tuple[float, int] | None = None
        self.started = False

    def __enter__(self) -> ProgressReporter:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.started:
            self.progress.stop()

    def __call__(self, done: int, total: int, **fields: object) -> None:
        if not self.started:  # shown from the first report on, so a bad option prints no empty bar
            self.progress.start()
            self.started = True
        now = time.monotonic()
        if self.start is None:
            self.start = (now, done)
        elapsed = now - self.start[0]
        rate = (done - self.start[1]) / elapsed if elapsed > 0 else 0.0
        self.progress.update(self.task, completed=done, total=total, rate=rate, **fields)
