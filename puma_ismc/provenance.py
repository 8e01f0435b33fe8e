"""What produced a run: library versions and the git revision, recorded with every episode."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

_HERE = Path(__file__).resolve()


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(_HERE.parent), *args],
        capture_output=True, text=True, timeout=5, check=True,
    ).stdout.strip()  # fmt: skip


@functools.cache
def git_revision() -> str:
    """Revision of the git checkout this package runs from (``-dirty`` with uncommitted changes
    to tracked files), or "unknown": git missing, no checkout (an installed wheel), or this
    package's files are not tracked by the repository around them (e.g. a virtualenv inside
    another checkout), whose revision would say nothing about this code."""
    try:
        _git("ls-files", "--error-unmatch", "--", _HERE.name)  # fails unless this file is tracked
        rev = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("-dirty" if dirty else "")


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


@functools.cache
def versions() -> dict[str, str]:
    """Versions of Python and of the libraries whose numbers a run depends on."""
    return {
        "python": platform.python_version(),
        "puma_ismc": _version("puma-ismc"),
        "mujoco": _version("mujoco"),
        "numpy": _version("numpy"),
        "foxglove-sdk": _version("foxglove-sdk"),
        "mcap": _version("mcap"),
        "machine": platform.machine(),
        "git": git_revision(),
    }
