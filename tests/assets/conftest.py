import pytest

from twin.assets import default_model_path, load_model


@pytest.fixture(scope="session")
def arm():
    """The bundled OpenMANIPULATOR-X, imported once."""
    return load_model()


@pytest.fixture(scope="session")
def arm_path():
    return default_model_path()
