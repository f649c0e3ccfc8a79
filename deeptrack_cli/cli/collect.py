"""`deeptrack collect`, `info` and `relabel`: thin wrappers over deeptrack_cli.data."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.collect import CollectConfig, parse_image_size
from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.configs.relabel import RelabelConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.data.relabel import relabel
from deeptrack_cli.domain.classes import load_class_file, shipped_tables
from deeptrack_cli.errors import damaged_file
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.ray_head import start_early
from deeptrack_cli.train.kinds import dataset_kind
from deeptrack_cli.viz.gallery import save_rgb

# the stages are imported inside the commands (torch, pybullet: some 2 s), so that `--help` is
# quick and a Ray instance a collection asks for starts while they import

OPTIONS = field_options(CollectConfig, skip=("classes", "classes_file")) + field_options(
    EpisodeSettings, prefix=("continuous",)) + field_options(WorldSpec, prefix=("world",))


@config_command(CollectConfig, "collect", OPTIONS)
def collect_command(
    source: ConfigSource,
    image_size: str | None = typer.Option(None, help="Rendered WIDTHxHEIGHT [default: 640x480]."),
    classes: str | None = typer.Option(None, help=f"A shipped class table ({', '.join(shipped_tables())}) or a "
                                       "file of [v, w] classes (one 'v, w' a line, or JSON) [default: the paper's 8]."),
) -> None:
    """Collect image pairs with the paper's 4-step protocol into one HDF5 file.

    With --mode continuous: episodes of the continuous world instead, the follower driven by
    the perturbed expert, every frame with the target's relative pose and velocity. --world
    records either in a drawn room with obstacles and other robots (docs/worlds.md).
    """
    with user_errors():
        changes: dict = {}
        if classes is not None:
            changes.update(classes=load_class_file(classes).tolist(), classes_file=classes)
        if image_size is not None:
            changes["sim"] = {"camera": dict(zip(("width", "height"), parse_image_size(image_size), strict=True))}
        config = source.build(**changes)
        start_early(config.backend, config.ray_address, config.workers)
        # torch, pybullet: after Ray's start, so that the two overlap (and --help is quick)
        from deeptrack_cli.data.collect import collect, recording

        kind = recording(config.mode)
        if image_size is None and "sim" not in source.from_file and kind.camera_size:  # the mode's own camera
            changes["sim"] = {"camera": dict(zip(("width", "height"), kind.camera_size, strict=True))}
            config = source.build(**changes)
        with ProgressReporter("collect", kind.unit) as progress:
            result = collect(config, on_progress=progress)
    typer.echo(result.describe(config))


@config_command(RelabelConfig, "relabel", field_options(RelabelConfig))
def relabel_command(source: ConfigSource) -> None:
    """Write a copy of a stop-and-go dataset labelled for another class table.

    Every label becomes the nearest class of the pair's stored velocity; the images are copied
    as they are. The copy's class table and collect config name the new table, so its
    fingerprint differs and training, cv and info read the new classes.
    """
    with user_errors():
        config = source.build()
        with ProgressReporter("relabel", "positions") as progress:
            result = relabel(config, on_progress=progress)
    empty = int((result.histogram == 0).sum())
    unused = f", {empty} of them without pairs" if empty else ""
    typer.echo(f"wrote {result.path}: {result.pairs} pairs in the {len(result.histogram)} classes of "
               f"{config.classes}{unused}; fingerprint {result.fingerprint}")


def info_command(
    file: Path = typer.Argument(..., help="A dataset made by `deeptrack collect`."),
    check_file: bool = typer.Option(False, "--check", help="Validate the file; exit 1 with the reasons."),
    gallery: Path | None = typer.Option(None, help="Write a PNG of sample pairs per class here."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a dataset: positions, pairs, class histogram, visibility, config.

    A continuous dataset (`collect --mode continuous`): episodes, frames, the spread of the
    target's relative pose and velocity, scenarios, how episodes ended.
    """
    with user_errors():
        check_outputs({"--gallery": gallery}, {"the dataset info reads": file}, images=("--gallery",))
    kind = dataset_kind(file)
    with user_errors(), kind.open_to_inspect(file) as handle, damaged_file(file, kind.repair):
        summary = kind.summarize(handle)
        problems = kind.check(handle) if check_file else []
        if gallery is not None:
            save_rgb(gallery, kind.gallery(handle))
    if as_json:
        typer.echo(json.dumps(dataclasses.asdict(summary), default=lambda a: a.tolist(), indent=2))
    else:
        typer.echo(kind.format_summary(summary))
    _report_check(check_file, problems)


def _report_check(check_file: bool, problems: list[str]) -> None:
    if check_file:
        if problems:
            for problem in problems:
                typer.echo(f"check failed: {problem}", err=True)
            raise typer.Exit(1)
        typer.echo("check: ok")
