"""PyBullet, imported once with its start-up banner silenced, so stdout and stderr stay clean.

pybullet prints "pybullet build time: ..." from C at import (to stderr in current builds, to
stdout in older ones). Both file descriptors point at /dev/null during the import, and C's
buffers are flushed before they are restored, or a buffered banner would come out at exit.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys


def _flush_c_stdio() -> None:
    with contextlib.suppress(OSError, AttributeError):  # no C library to reach: nothing buffered to flush
        ctypes.CDLL(None).fflush(None)


def _import_quietly():
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    quiet = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(quiet, fd)
        import pybullet
        _flush_c_stdio()
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(quiet)
    return pybullet


p = _import_quietly()
