import pytest

from toonstudio.render.renderer import Renderer


@pytest.fixture(scope="session")
def renderer():
    """One GL context for the whole session (created and used in the main thread)."""
    r = Renderer()
    yield r
    r.close()
