"""`deeptrack track`: a thin wrapper over deeptrack_cli.track."""

from __future__ import annotations

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.ray_head import start_early

OPTIONS = field_options(TrackConfig, flags={"policies": ("--policy", "--policies")}) + field_options(
    WorldSpec, prefix=("world",))


@config_command(TrackConfig, "track", OPTIONS)
def track_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="Reuse an existing run folder."),
) -> None:
    """Closed-loop following in the simulator: every policy on the same seeded episodes.

    --mode stop-and-go is the paper's protocol; --mode continuous moves both robots at once
    and runs the follower at --camera-hz.
    """
    with user_errors():
        config = source.build()
        start_early(config.backend, config.ray_address, config.workers)  # before the imports, to overlap them
        # torch, pybullet, matplotlib: only when the command runs
        from deeptrack_cli.track.session import format_table, track

        with ProgressReporter("track", "episodes") as progress:
            result = track(config, resume=resume, on_progress=progress)
    typer.echo(format_table(result))
    typer.echo(f"wrote {result.folder}/" + ", ".join(("track.json", "track.csv", *result.mode.plots)))
