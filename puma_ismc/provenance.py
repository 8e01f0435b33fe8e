"""What produced a run: library versions and the git revision, recorded with every episode."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


@functools.cache
def git_revision() -> str:
    """``git describe``-like revision of the checkout (with ``-dirty``), or "unknown"."""
    try:
        rev = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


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
