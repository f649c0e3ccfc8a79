"""What a result came from: package versions, git commit, machine. Kept next to every result."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from deeptrack_cli.version import __version__

DISTRIBUTION = "deeptrack-cli"  # this project on the package index (not "deeptrack", another project)
TRACKED_PACKAGES = (DISTRIBUTION, "torch", "pybullet", "numpy", "h5py", "opencv-python-headless", "typer", "dacite")


def package_versions() -> dict[str, str]:
    versions = {}
    for name in TRACKED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    versions["python"] = platform.python_version()
    return versions


def git_commit() -> str:
    """The commit of the deeptrack source in use, with '+dirty' for uncommitted changes."""
    source = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=source, capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=source,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def machine() -> dict[str, str | int]:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count() or 1,
    }


def provenance() -> dict:
    return {
        "deeptrack_version": __version__,
        "git_commit": git_commit(),
        "packages": package_versions(),
        "machine": machine(),
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
