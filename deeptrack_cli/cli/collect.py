"""`deeptrack collect` and `deeptrack info`: thin wrappers over deeptrack_cli.data."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.configs.collect import CollectConfig, parse_image_size, with_image_size
from deeptrack_cli.data.classes import load_class_file
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import check, open_pairs, summarize
from deeptrack_cli.viz.gallery import class_gallery, save_rgb

D = CollectConfig()
_camera = D.sim.camera


def collect_command(
    positions: int = typer.Option(D.positions, help="Relative placements of the target (at most 20 by default)."),
    pairs: int = typer.Option(D.pairs, help="Image pairs in all, split evenly over the positions."),
    out: Path = typer.Option(Path(D.out), help="HDF5 file to write."),
    seed: int = typer.Option(D.seed, help="Seed of every random draw."),
    workers: int = typer.Option(D.workers, help="Worker processes; 0 = one per CPU core."),
    step_seconds: float = typer.Option(D.step_seconds, help="Seconds each velocity is sent."),
    image_size: str = typer.Option(f"{_camera.width}x{_camera.height}", help="Rendered WIDTHxHEIGHT."),
    classes: Path | None = typer.Option(None, help="File of [v, w] classes (one 'v, w' a line, or JSON)."),
    sampling: str = typer.Option(D.sampling, help="'uniform': velocities from the ranges, labelled by "
                                 "the nearest class; 'classes': exact class velocities."),
    overwrite: bool = typer.Option(False, help="Replace an existing file made with another config."),
) -> None:
    """Collect image pairs with the paper's 4-step protocol into one HDF5 file."""
    with user_errors():
        width, height = parse_image_size(image_size)
        extra = {}
        if classes is not None:
            extra = {"classes": tuple(map(tuple, load_class_file(classes).tolist())), "classes_file": str(classes)}
        config = CollectConfig(
            positions=positions, pairs=pairs, out=str(out), seed=seed, workers=workers,
            step_seconds=step_seconds, sampling=sampling, overwrite=overwrite,
            sim=with_image_size(D.sim, width, height), **extra,
        )
        with ProgressReporter("collect", "pairs") as progress:
            result = collect(config, on_progress=progress)
    if result.pairs_collected == 0:
        typer.echo(f"{result.path} is already complete for this config; nothing to do")
    else:
        resumed = f" (kept {result.positions_resumed} finished positions)" if result.positions_resumed else ""
        typer.echo(f"wrote {result.path}: {config.pairs} pairs at {config.positions} positions{resumed}")


def info_command(
    file: Path = typer.Argument(..., help="A dataset made by `deeptrack collect`."),
    check_file: bool = typer.Option(False, "--check", help="Validate the file; exit 1 with the reasons."),
    gallery: Path | None = typer.Option(None, help="Write a PNG of sample pairs per class here."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a dataset: positions, pairs, class histogram, visibility, config."""
    with user_errors(), open_pairs(file) as handle:
        summary = summarize(handle)
        problems = check(handle) if check_file else []
        if gallery is not None:
            if not gallery.parent.is_dir():
                typer.echo(f"Error: folder {gallery.parent} does not exist; create it first", err=True)
                raise typer.Exit(2)
            save_rgb(gallery, class_gallery(handle))
    if as_json:
        payload = dataclasses.asdict(summary)
        typer.echo(json.dumps(payload, default=lambda a: a.tolist(), indent=2))
    else:
        typer.echo(format_summary(summary))
    if check_file:
        if problems:
            for problem in problems:
                typer.echo(f"check failed: {problem}", err=True)
            raise typer.Exit(1)
        typer.echo("check: ok")


def format_summary(s) -> str:
    lines = [
        f"file            {s.path}",
        f"fingerprint     {s.fingerprint}",
        f"positions       {s.positions}",
        f"pairs           {s.pairs}",
        f"image size      {s.image_size[0]}x{s.image_size[1]}",
        f"seed            {s.seed}",
        f"step seconds    {s.config.get('step_seconds')}",
        f"sampling        {s.config.get('sampling')}",
        f"visible         {100 * s.visible_fraction:.2f} % of pairs show the target in I2",
        "",
        "class  v (m/s)  w (rad/s)  pairs   share",
    ]
    for k, ((v, w), n) in enumerate(zip(s.classes, s.histogram, strict=True)):
        lines.append(f"{k:>5}  {v:>7.2f}  {w:>9.2f}  {n:>5}  {100 * n / max(s.pairs, 1):5.1f} %")
    lines += ["", "position  forward  lateral  " + " ".join(f"{k:>4}" for k in range(len(s.classes)))]
    for name, hist in s.per_position.items():
        f, lat = s.placements[name]
        lines.append(f"{name:>8}  {f:>7.2f}  {lat:>7.2f}  " + " ".join(f"{n:>4}" for n in hist))
    lines += ["", "config", json.dumps(s.config, indent=2)]
    return "\n".join(lines)
