"""Runs saved before the agents owned their hyperparameters (a flat ``[agent_config]`` with every agent's
settings, written by 7f77597) read as the same configurations."""

import tomllib
from pathlib import Path

import pytest

from invpend.agents.config import AgentConfig
from invpend.runs.config_file import from_dict, load_toml, to_toml
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("agent", ["sac", "td3", "improved-ddpg"])
def test_a_config_of_the_flat_layout_reads_as_the_same_run(agent):
    """Each file is a fast-preset run of 2 episodes from seed 1; read now, it is that run's configuration, and the
    layout it is written in now (each agent's own settings only) reads back as the same."""
    cfg = load_toml(DATA / f"config-7f77597-{agent}.toml")
    fast = apply_preset(TrainConfig(agent=agent, agent_config=AgentConfig.for_agent(agent), seed=1, max_episodes=2,
                                    stop="none"), "fast")
    assert cfg == fast
    assert from_dict(tomllib.loads(to_toml(cfg))) == cfg


def test_another_agents_setting_in_an_old_file_is_still_refused_when_it_is_not_its_default(tmp_path):
    from invpend.errors import ConfigError

    text = (DATA / "config-7f77597-sac.toml").read_text().replace('noise = "ou"', 'noise = "gaussian"')
    (tmp_path / "c.toml").write_text(text)
    with pytest.raises(ConfigError, match="noise does not apply to agent sac"):
        load_toml(tmp_path / "c.toml")
