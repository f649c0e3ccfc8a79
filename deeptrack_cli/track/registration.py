"""`deeptrack/Follow-v0` and `deeptrack/StopAndGo-v0`: made from `deeptrack track`'s own options.

Every option of `track` that shapes the world is a keyword of ``gymnasium.make``, checked by
the same config (``TrackConfig``) with the same one-line errors; ``data`` or ``model`` take
the scene a dataset was recorded in or a checkpoint was trained on, as `track` does.
gymnasium 1.x has no plugin entry point any more: import ``deeptrack_cli`` first, or name the
module in the id, ``gymnasium.make("deeptrack_cli:deeptrack/Follow-v0")``.
"""

from __future__ import annotations

import reprlib
import typing
from functools import partial
from typing import Any

import gymnasium as gym

from deeptrack_cli.configs.checks import kind_problem
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WorldSpec, fold_world
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO

FOLLOW_ID, STOP_AND_GO_ID = "deeptrack/Follow-v0", "deeptrack/StopAndGo-v0"
FOLLOW_OPTIONS = ("seed", "scenario", "scenario_file", "seconds", "camera_hz", "lost_seconds", "standoff",
                  "start_distance", "start_bearing_deg", "start_heading_deg", "hold_seconds", "v_range", "w_range",
                  "image_size", "physics_hz", "follower_v_range", "follower_w_max", "distance_band", "data", "model",
                  "world", "obstacles", "distractors", "distractor_look")
# the object options beside ``world`` override its counts
WORLD_HINTS = {key: typing.get_type_hints(WorldSpec)[key] for key in ("obstacles", "distractors", "distractor_look")}
STOP_AND_GO_OPTIONS = ("seed", "steps", "scenario", "scenario_file", "hold_min", "hold_max", "distance_band",
                       "data", "model")


def world_config(mode: str, known: tuple[str, ...], options: dict[str, Any]) -> TrackConfig:
    """`track`'s config of ``mode`` from keywords, every one checked as the command line checks it."""
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise UserInputError(f"unknown keyword {unknown[0]!r} for the {mode} environment; known: {', '.join(known)}")
    hints = {**typing.get_type_hints(TrackConfig), **WORLD_HINTS}
    for key, value in options.items():  # each of its kind first: TrackConfig's rules take its values as typed
        wanted = kind_problem(value, hints[key]) if key != "world" else _world_problem(value)
        if wanted:
            raise UserInputError(f"keyword {key}={reprlib.repr(value)} of the {mode} environment must be {wanted}"
                                 f"{' (or None)' if _optional(hints[key]) else ''}")
    values = {key: tuple(value) if isinstance(value, list) else value for key, value in options.items()}
    return TrackConfig(mode=mode, **fold_world(values))


def _world_problem(value: Any) -> str | None:
    """``world`` takes a name, a WorldSpec or its stored form (a dict of its fields)."""
    return None if isinstance(value, str | dict | WorldSpec) else "a string (a world's name), a WorldSpec or its dict"


def _optional(hint: Any) -> bool:
    return type(None) in typing.get_args(hint)


def make_env(mode: str, known: tuple[str, ...], render_mode: str | None = None, **options: Any) -> gym.Env:
    """The environment of ``mode`` from `track`'s keywords ``known`` to it, in the scene `track` would run it in."""
    # the world's modules (OpenCV, the simulator's, the readers') load when one is made, not on `import deeptrack_cli`
    from deeptrack_cli.track.modes import track_mode
    from deeptrack_cli.track.scene import scene_config

    config = world_config(mode, known, options)
    return track_mode(config, scene_config(config.data, config.model, config.mode)).environment(render_mode)


def register_envs() -> None:
    """Register both ids once (importing ``deeptrack_cli`` calls this)."""
    for env_id, mode, known in ((FOLLOW_ID, CONTINUOUS, FOLLOW_OPTIONS),
                                (STOP_AND_GO_ID, STOP_AND_GO, STOP_AND_GO_OPTIONS)):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=partial(make_env, mode, known))
