"""deeptrack: reproduce and extend Deep-Track, camera-only robot following with a two-stream CNN."""

from deeptrack_cli.version import __version__

__all__ = ["Follower", "__version__"]


def __getattr__(name: str):
    """``from deeptrack_cli import Follower`` without importing torch for every command."""
    if name == "Follower":
        from deeptrack_cli.follower import Follower

        return Follower
    raise AttributeError(f"module 'deeptrack_cli' has no attribute {name!r}")


def _register_environments() -> None:
    from deeptrack_cli.envs.registration import register_envs

    register_envs()


_register_environments()
