"""deeptrack: reproduce and extend Deep-Track, camera-only robot following with a two-stream CNN."""

from deeptrack_cli.track.registration import register_envs as _register_envs
from deeptrack_cli.version import __version__

__all__ = ["Follower", "__version__"]


def __getattr__(name: str):
    """``from deeptrack_cli import Follower`` without importing torch for every command."""
    if name == "Follower":
        from deeptrack_cli.follower import Follower  # torch: only where a follower is asked for

        return Follower
    raise AttributeError(f"module 'deeptrack_cli' has no attribute {name!r}")


_register_envs()  # deeptrack/Follow-v0 and deeptrack/StopAndGo-v0 for gymnasium.make
