"""What every subcommand shares: turning library errors into one line and exit code 2."""

from __future__ import annotations

import contextlib
import importlib
import sys
import time
from collections.abc import Iterator
from typing import Any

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
from typer.core import TyperGroup

from deeptrack_cli.errors import UserInputError, one_line

# The exceptions of the Click that Typer runs on (its own copy in typer 0.2x, click itself before),
# found from Typer's command group rather than imported by name.
click_errors = importlib.import_module(TyperGroup.__mro__[1].__module__.rsplit(".", 1)[0] + ".exceptions")

stderr = Console(stderr=True)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Print a UserInputError as 'Error: ...' on stderr and exit 2."""
    try:
        yield
    except UserInputError as err:
        typer.echo(f"Error: {one_line(err)}", err=True)
        raise typer.Exit(2) from None


NO_ARGS = getattr(click_errors, "NoArgsIsHelpError", ())  # `deeptrack` alone: the help, as before


class OneLineErrors(TyperGroup):
    """The command group: a parse error (unknown option, bad value) is one 'Error:' line and exit 2.

    Click would print the usage, a hint and a boxed message; the line names the option and
    where to read about it instead, as every other bad input is answered.
    """

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except NO_ARGS as err:
            typer.echo(err.ctx.get_help() if err.ctx else str(err))
            code = err.exit_code
        except click_errors.UsageError as err:
            typer.echo(usage_line(err), err=True)
            code = 2
        except click_errors.ClickException as err:
            typer.echo(f"Error: {one_line(err.format_message())}", err=True)
            code = err.exit_code
        except typer.Abort:
            typer.echo("Aborted.", err=True)
            code = 1
        if not standalone_mode:
            return code
        sys.exit(code if isinstance(code, int) else 0)


def usage_line(err: click_errors.UsageError) -> str:
    """'Error: <what click found>; see '<command> --help'', on one line."""
    message = " ".join(line.strip() for line in err.format_message().splitlines() if line.strip()).rstrip(".")
    where = err.ctx.command_path if err.ctx else "deeptrack"
    return f"Error: {message}; see '{where} --help'"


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

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if self.started:
            if exc_type is not None and exc_type is not KeyboardInterrupt:
                self.progress.live.transient = True  # a failure's one Error: line stands alone: the bar is
                self.progress.live.stop()  # taken down, without the blank line Progress.stop adds in a log
                return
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
