import numpy as np
import pytest

from invpend.params import PlantParams


@pytest.fixture
def params():
    return PlantParams()


@pytest.fixture
def rng():
    return np.random.default_rng(0)
