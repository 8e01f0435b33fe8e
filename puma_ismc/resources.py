"""Files shipped with the package (the MJCF plant, the Foxglove layout).

The source of these files is the repository's top-level ``assets/`` folder; the build puts it
into the wheel as ``puma_ismc/assets`` (``package-dir`` in pyproject.toml). An installed wheel
finds it there through :mod:`importlib.resources`; a source checkout, or an editable install
of one, has no such folder and uses the top-level ``assets/`` directly, so that
``python -m puma_ismc.mjcf`` rewrites the committed file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The top-level assets/ of a source checkout.
_CHECKOUT_ASSETS = Path(__file__).resolve().parent.parent / "assets"


def assets_dir() -> Path:
    """The folder that holds the assets: the wheel's ``puma_ismc/assets``, else the checkout's."""
    try:
        packaged = resources.files("puma_ismc").joinpath("assets")
    except NotADirectoryError:  # a namespace package whose path holds an editable install's hook
        packaged = None
    if packaged is not None and packaged.is_dir():
        return Path(str(packaged))
    return _CHECKOUT_ASSETS


def asset_path(name: str) -> Path:
    """Path of the asset ``name`` (e.g. ``"puma560.xml"``, ``"foxglove_layout.json"``)."""
    return assets_dir() / name
