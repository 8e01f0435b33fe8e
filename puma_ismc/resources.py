"""Files shipped with the package (the MJCF plant, the Foxglove layout), found through
:mod:`importlib.resources`, so that they are found wherever the package is installed.

The source of these files is the repository's top-level ``assets/`` folder; the build puts it
into the wheel as ``puma_ismc/assets``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The top-level assets/ of a source checkout (used when the package runs from the checkout).
_CHECKOUT_ASSETS = Path(__file__).resolve().parent.parent / "assets"


def assets_dir() -> Path:
    """The folder that holds the packaged assets."""
    try:
        packaged = resources.files("puma_ismc").joinpath("assets")
        if packaged.is_dir():
            return Path(str(packaged))
    except (FileNotFoundError, NotADirectoryError):  # an editable install has no copy
        pass
    return _CHECKOUT_ASSETS


def asset_path(name: str) -> Path:
    """Path of the asset ``name`` (e.g. ``"puma560.xml"``, ``"foxglove_layout.json"``)."""
    return assets_dir() / name
