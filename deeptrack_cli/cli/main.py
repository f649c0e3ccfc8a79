"""The `deeptrack` command: each subcommand parses options and calls one library function."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.baseline import baseline_command
from deeptrack_cli.cli.collect import collect_command, info_command, relabel_command
from deeptrack_cli.cli.combine import combine_command
from deeptrack_cli.cli.common import OneLineErrors
from deeptrack_cli.cli.export import export_command
from deeptrack_cli.cli.reproduce import reproduce_command
from deeptrack_cli.cli.track import track_command
from deeptrack_cli.cli.train import cv_command, dagger_command, evaluate_command, split_command, train_command
from deeptrack_cli.version import __version__

app = typer.Typer(
    name="deeptrack",
    cls=OneLineErrors,
    help="Reproduce and extend Deep-Track: camera-only robot following with a two-stream CNN.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("collect")(collect_command)
app.command("info")(info_command)
app.command("relabel")(relabel_command)
app.command("split")(split_command)
app.command("train")(train_command)
app.command("cv")(cv_command)
app.command("evaluate")(evaluate_command)
app.command("baseline")(baseline_command)
app.command("track")(track_command)
app.command("reproduce")(reproduce_command)
app.command("dagger")(dagger_command)
app.command("export")(export_command)
app.command("combine")(combine_command)


def _version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")) -> None:
    """Reproduce and extend Deep-Track."""


if __name__ == "__main__":
    app()
