import pytest

from puma_ismc.disturbances import build_plant


@pytest.fixture(scope="session")
def plant():
    """The nominal locked plant, compiled once (episodes set timestep/integrator on it)."""
    return build_plant()


def pytest_collection_modifyitems(items):
    """Tests that start headless Chromium belong to the slow tier too (``-m "not slow"``)."""
    for item in items:
        if item.get_closest_marker("browser") is not None:
            item.add_marker(pytest.mark.slow)
