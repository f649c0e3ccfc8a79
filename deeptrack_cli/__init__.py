"""deeptrack: reproduce and extend Deep-Track, camera-only robot following with a two-stream CNN."""

__version__ = "0.1.0"
