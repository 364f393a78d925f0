import numpy as np
import pytest

from invpend.params import PlantParams


@pytest.fixture
def params():
    return PlantParams()


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """Improved DDPG, fast preset, trained to its first behavioural success within its budget (the setup
    ``nominal`` of ``learning_setups.py``; about half a minute): ``(RunResult, TrainConfig)``. Shared by the
    learning and the export tests."""
    from learning_setups import SETUPS

    from invpend.runner import train

    cfg = SETUPS["nominal"].config()
    return train(cfg, tmp_path_factory.mktemp("trained") / "run"), cfg


@pytest.fixture
def float64():
    """JAX's float64 for tests of the building blocks (the plant, the episode, the pools), in the precision the
    trainer runs them in. invpend's entry points enter this scope themselves; nothing is set globally."""
    import jax

    with jax.enable_x64(True):
        yield
