"""TrainConfig: built once from what it is given, its agent named by its hyperparameters' dataclass."""

import dataclasses

import numpy as np
import pytest

from invpend.agents import AGENTS, IMPROVEMENTS
from invpend.agents.config import AgentConfig, DDPGConfig, ImprovedDDPGConfig, SACConfig, TD3Config, carried_to
from invpend.envs.task import TaskConfig
from invpend.errors import InvalidValue
from invpend.training.config import TrainConfig


def test_a_configuration_holds_the_very_values_it_was_given():
    given = {"agent_config": TD3Config(minibatch=32), "seed": 5, "max_episodes": 7, "stop": "first-success",
             "randomize": ("cart_mass=0.9x:1.1x",), "task": TaskConfig(duration=3.0)}
    cfg = TrainConfig(**given)
    assert all(getattr(cfg, name) is value for name, value in given.items())
    for f in dataclasses.fields(TrainConfig):
        if f.name not in given:
            assert getattr(cfg, f.name) == f.default, f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.seed = 6  # type: ignore[misc]


@pytest.mark.parametrize("agent, dataclass", [("ddpg", DDPGConfig), ("improved-ddpg", ImprovedDDPGConfig),
                                              ("td3", TD3Config), ("sac", SACConfig)])
def test_the_agent_is_the_one_its_hyperparameters_dataclass_belongs_to(agent, dataclass):
    cfg = TrainConfig(agent_config=dataclass())
    assert cfg.agent == agent == cfg.agent_config.agent
    assert type(AgentConfig.for_agent(agent)) is dataclass
    assert dataclass() == AgentConfig.for_agent(agent)  # an agent's defaults are its dataclass's, one place


def test_the_default_is_the_improved_ddpg_with_its_three_changes_and_ddpg_has_none():
    assert TrainConfig().agent == "improved-ddpg"
    assert all(getattr(TrainConfig().agent_config, name) for name in IMPROVEMENTS)
    assert not any(getattr(DDPGConfig(), name) for name in IMPROVEMENTS)
    assert (TD3Config().noise, SACConfig().twin_critics, DDPGConfig().noise) == ("gaussian", True, "ou")


def test_the_shared_hyperparameters_alone_name_no_agent():
    with pytest.raises(InvalidValue, match="AgentConfig is no agent's configuration"):
        TrainConfig(agent_config=AgentConfig())
    with pytest.raises(InvalidValue, match="agent_config must be a AgentConfig"):
        TrainConfig(agent_config="td3")  # type: ignore[arg-type]


def test_a_numpy_integer_is_refused_in_python_and_read_as_an_int_at_the_doors():
    from invpend import make_config

    with pytest.raises(InvalidValue, match=r"seed must be a Python int, got int64 np.int64\(3\): give int\(value\)"):
        TrainConfig(seed=np.int64(3))
    assert type(make_config("td3", "efficient", seed=np.int64(3)).seed) is int


def test_another_agent_carries_the_values_both_read_unless_their_defaults_differ():
    tuned = DDPGConfig(minibatch=32, gaussian_sigma=0.3)
    td3 = carried_to("td3", tuned)
    assert (td3.minibatch, td3.gaussian_sigma) == (32, 0.3)  # read by both, the same default
    assert (td3.noise, td3.twin_critics) == ("gaussian", True)  # TD3's own defaults, not DDPG's
    assert carried_to("td3", ImprovedDDPGConfig(twin_critics=False)).twin_critics is False  # both default to twins
    assert carried_to("ddpg", tuned) is tuned
    assert set(AGENTS) == {carried_to(a, tuned).agent for a in AGENTS}
