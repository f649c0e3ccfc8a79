"""`deeptrack track`: a thin wrapper over deeptrack_cli.track."""

from __future__ import annotations

from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.configs.track import TrackConfig

K = TrackConfig()


def track_command(
    model: Path | None = typer.Option(None, help="Checkpoint for the 'model' policy."),
    policy: str = typer.Option(",".join(K.policies), help="Comma-separated policies (oracle, still, "
                               "visual-servo, model, ...)."),
    data: Path | None = typer.Option(None, help="Dataset whose scene, step and classes to use "
                                     "(default: the checkpoint's)."),
    scenario: str = typer.Option(K.scenario, help="'classes', 'uniform', or 'file'."),
    scenario_file: Path | None = typer.Option(None, help="With --scenario file: one 'v, w' a step."),
    episodes: int = typer.Option(K.episodes),
    steps: int = typer.Option(K.steps, help="Steps per episode at most."),
    seed: int = typer.Option(K.seed),
    distance_band: float = typer.Option(K.distance_band, help="Lost when the distance leaves start*(1 +- band)."),
    out: Path = typer.Option(Path(K.out), help="Run folder (must not exist unless --resume)."),
    video: bool = typer.Option(False, help="Write an MP4 of the first episode of each policy."),
    workers: int = typer.Option(K.workers, help="Processes; 0 = one per core."),
    resume: bool = typer.Option(False, help="Reuse an existing run folder."),
) -> None:
    """Closed-loop following in the simulator: every policy on the same seeded episodes."""
    from deeptrack_cli.track.session import format_table, track  # torch: only when tracking

    with user_errors():
        names = tuple(p.strip() for p in policy.split(",") if p.strip())
        config = TrackConfig(policies=names, model=str(model) if model else None, data=str(data) if data else None,
                             scenario=scenario, scenario_file=str(scenario_file) if scenario_file else None,
                             episodes=episodes, steps=steps, seed=seed, distance_band=distance_band, out=str(out),
                             video=video, workers=workers)
        with ProgressReporter("track", "episodes") as progress:
            result = track(config, resume=resume, on_progress=progress)
    typer.echo(format_table(result))
    typer.echo(f"wrote {result.folder}/track.json, track.csv, trajectories.png")
