import pytest

from toonstudio.render.renderer import Renderer


@pytest.fixture(scope="session")
def renderer():
    """One GL context for the whole session (created and used in the main thread)."""
    r = Renderer()
    yield r
    r.close()


@pytest.fixture(scope="session")
def model_renderer(renderer):
    """The CLI's and GUI's renderer (ModelRenderer) on the session's GL context."""
    from toonstudio.render.model_views import ModelRenderer

    return ModelRenderer(renderer)


@pytest.fixture(scope="session")
def bruno():
    """The bundled sample, reconstructed once per session: pipeline.Reconstruction (model, silhouettes)."""
    from toonstudio import pipeline
    from toonstudio.io.project import load_project
    from toonstudio.resources import sample_project

    project = load_project(sample_project())
    return pipeline.run(pipeline.RebuildRequest(project, project.settings))
