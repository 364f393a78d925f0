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
    """Improved DDPG, fast preset, seed 0, trained to its first behavioural success (about a minute):
    ``(RunResult, TrainConfig)``. Shared by the learning and the export tests."""
    from invpend.agents.ddpg import AgentConfig
    from invpend.presets import apply_preset
    from invpend.runner import train
    from invpend.training import TrainConfig

    cfg = apply_preset(TrainConfig(agent="improved-ddpg", agent_config=AgentConfig.for_agent("improved-ddpg"),
                                   max_episodes=60, checkpoint_every=100), "fast")
    return train(cfg, tmp_path_factory.mktemp("trained") / "run"), cfg


@pytest.fixture
def float64():
    """JAX's float64 for tests of the building blocks (the plant, the episode, the pools), in the precision the
    trainer runs them in. invpend's entry points enter this scope themselves; nothing is set globally."""
    from invpend._jax import float64_scope

    with float64_scope():
        yield
