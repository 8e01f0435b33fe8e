import pytest

from puma_ismc.disturbances import build_plant


@pytest.fixture(scope="session")
def plant():
    """The nominal locked plant, compiled once (episodes set timestep/integrator on it)."""
    return build_plant()
