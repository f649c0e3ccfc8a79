"""The modes of `track`: what differs between them, one class each that the session asks (base.py)."""

from __future__ import annotations

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.track.modes.base import TrackMode
from deeptrack_cli.track.modes.continuous import Continuous
from deeptrack_cli.track.modes.stop_and_go import StopAndGo

MODES: dict[str, type[TrackMode]] = {mode.name: mode for mode in (StopAndGo, Continuous)}


def track_mode(config: TrackConfig, collect: CollectConfig) -> TrackMode:
    """``config.mode`` in the scene of ``collect``: the one place `track` asks its mode."""
    return MODES[config.mode](config, collect)
