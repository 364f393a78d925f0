"""Runs saved before the agents owned their hyperparameters (a flat ``[agent_config]`` with every agent's
settings, written by 7f77597) read as the same configurations."""

import tomllib
from pathlib import Path

import pytest

from invpend.agents.config import AgentConfig
from invpend.runs.config_file import from_dict, load_toml, to_toml
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset

DATA = Path(__file__).parents[1] / "data"


@pytest.mark.parametrize("agent", ["sac", "td3", "improved-ddpg"])
def test_a_config_of_the_flat_layout_reads_as_the_same_run(agent):
    """Each file is a fast-preset run of 2 episodes from seed 1; read now, it is that run's configuration, and the
    layout it is written in now (each agent's own settings only) reads back as the same."""
    cfg = load_toml(DATA / f"config-7f77597-{agent}.toml")
    fast = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent), seed=1, max_episodes=2,
                                    stop="none"), "fast")
    assert cfg == fast
    assert from_dict(tomllib.loads(to_toml(cfg))) == cfg


def test_another_agents_setting_in_an_old_file_is_still_refused_when_it_is_not_its_default(tmp_path):
    from invpend.errors import ConfigError

    text = (DATA / "config-7f77597-sac.toml").read_text().replace('noise = "ou"', 'noise = "gaussian"')
    (tmp_path / "c.toml").write_text(text)
    with pytest.raises(ConfigError, match="noise does not apply to agent sac"):
        load_toml(tmp_path / "c.toml")


@pytest.mark.parametrize("agent", ["ddpg", "td3", "sac"])
def test_a_config_file_names_the_agents_own_table_and_its_sections(agent):
    """``[agent_config]`` holds the shared hyperparameters; the small pool, n-step returns and the learned model each
    a table of their own, and the agent's own are in the table of its module (``[agent_config.ddpg]``); the layout
    of the stops before them (every name in ``[agent_config]``) reads as the same run."""
    from invpend.agents.config import own_table

    cfg = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent, n_step=3)), "efficient")
    tables = tomllib.loads(to_toml(cfg))["agent_config"]
    own = own_table(type(cfg.agent_config))
    assert set(tables) - set(cfg.agent_config.flat()) == {"pool", "returns", "model", own}
    assert tables["returns"] == {"n_step": 3} and "noise" not in tables and "n_step" not in tables
    flat_layout = {**tomllib.loads(to_toml(cfg)), "agent_config": cfg.agent_config.flat()}
    assert from_dict(flat_layout) == from_dict(tomllib.loads(to_toml(cfg))) == cfg


def test_another_agents_table_or_a_key_outside_its_table_is_refused():
    from invpend.errors import ConfigError

    with pytest.raises(ConfigError, match="agent_config.sac holds agent sac's own hyperparameters; this run's agent "
                                          "is ddpg"):
        from_dict({"agent": "ddpg", "agent_config": {"sac": {"target_entropy": -1.0}}})
    with pytest.raises(ConfigError, match="unknown key 'tau' in agent_config.pool"):
        from_dict({"agent_config": {"pool": {"tau": 0.1}}})
    with pytest.raises(ConfigError, match="unknown table agent_config.pools"):
        from_dict({"agent_config": {"pools": {"pool_fraction": 0.1}}})
    assert from_dict({"agent": "td3", "agent_config": {"td3": {"policy_delay": 3}}}).agent_config.policy_delay == 3
