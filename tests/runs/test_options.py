"""The settings of a new run, declared once (:mod:`invpend.runs.options`): each names what it sets, the command line
takes each, and a run built from them is the one Python's make_config builds."""

import dataclasses

import pytest

from invpend.agents.config import SHARED, other_agents_names
from invpend.cli import build_parser
from invpend.runs.folders import make_config
from invpend.runs.options import LAYERS, TRAIN_OPTIONS, VALUES, run_config
from invpend.training.config import TrainConfig


def test_each_setting_names_a_field_of_the_layer_it_goes_to():
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    for option in TRAIN_OPTIONS:
        assert option.layer in LAYERS and option.value in VALUES, option
        if option.layer == "run":
            assert option.name in fields, option.name
        if option.layer == "agent":
            assert option.name in SHARED | other_agents_names(), option.name
    names = [o.name for o in TRAIN_OPTIONS]
    assert len(set(names)) == len(names)


def test_the_command_line_takes_every_setting_by_its_flag():
    parser = build_parser()
    args = parser.parse_args(["train", "--max-episodes", "7", "--validate-range", "cart_mass=0.9x:1.1x",
                              "--no-twin-critics", "--past-commands", "2", "--seeds", "1,2"])
    assert {o.name for o in TRAIN_OPTIONS} <= set(vars(args))
    assert (args.max_episodes, args.validate_ranges, args.twin_critics, args.seeds) == (
        7, ["cart_mass=0.9x:1.1x"], False, [1, 2])


@pytest.mark.parametrize("settings, python", [
    ({"agent": "td3", "preset": "fast", "max_episodes": 9, "randomize": ["cart_mass=0.9x:1.1x"]},
     {"agent": "td3", "preset": "fast", "max_episodes": 9, "randomize": ("cart_mass=0.9x:1.1x",)}),
    ({"seed": 4, "stop": "none", "seeds": [1, 2], "out": "somewhere"}, {"seed": 4, "stop": "none"}),
])
def test_a_run_from_the_settings_is_the_one_make_config_builds(settings, python):
    assert run_config(settings) == make_config(**python)


def test_the_agents_switches_reach_its_hyperparameters():
    cfg = run_config({"agent": "improved-ddpg", "small_pool": False, "past_commands": 3})
    assert not cfg.agent_config.small_pool and cfg.agent_config.past_commands == 3
    assert cfg.agent_config.twin_critics
