import pytest

from pneumarm import description


@pytest.fixture(scope="session")
def desc():
    return description.load()
