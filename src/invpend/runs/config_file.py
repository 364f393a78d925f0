"""Reading and writing a run's whole configuration as TOML. Unknown keys are an error, except the table
``[provenance]`` that a run's ``config.toml`` ends with (:mod:`invpend.host.provenance`): a record, not a setting."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from invpend.agents import AGENTS
from invpend.agents.config import (
    SECTIONS as AGENT_SECTIONS,
)
from invpend.agents.config import (
    SHARED,
    AgentConfig,
    carried_to,
    default_of,
    hyperparameters,
    other_agents_names,
    own_table,
)
from invpend.envs.task import TaskConfig
from invpend.errors import ConfigError, InvalidValue, UsageError, shown, typed_value
from invpend.host.files import read_toml
from invpend.rig.params import PlantParams
from invpend.training.config import LEGACY_STOP, TrainConfig
from invpend.training.presets import apply_preset

SECTIONS = {"agent_config": AgentConfig, "task": TaskConfig, "plant": PlantParams}
PROVENANCE = "provenance"

__all__ = ["ConfigError", "PROVENANCE", "SECTIONS", "from_dict", "load_toml", "provenance_toml", "read_toml", "resolve",
           "same_config", "to_toml"]


def _plain(value):
    return list(value) if isinstance(value, tuple) else value


def provenance_toml() -> str:
    """The ``[provenance]`` table of this process (:func:`invpend.host.provenance.record`), for a run's
    ``config.toml``."""
    from invpend.host.provenance import record

    return tomli_w.dumps({PROVENANCE: record()})


def to_toml(cfg: TrainConfig) -> str:
    top = {"agent": cfg.agent} | {f.name: _plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
                                  if f.name not in SECTIONS}
    if not cfg.rig:
        del top["rig"]  # a run without a rig file writes the file it always has
    for name in SECTIONS:
        section = getattr(cfg, name)
        values = section.tables() if isinstance(section, AgentConfig) else {
            f.name: getattr(section, f.name) for f in dataclasses.fields(section)}
        top[name] = {k: ({kk: _plain(vv) for kk, vv in v.items()} if isinstance(v, dict) else _plain(v))
                     for k, v in values.items()}
    return tomli_w.dumps(top)


def _check_keys(table: dict, cls, where: str) -> None:
    known = SHARED | other_agents_names() if cls is AgentConfig else {f.name for f in dataclasses.fields(cls)}
    for key in table:
        if key not in known:
            raise ConfigError(f"unknown key {key!r} in {where}; known: {', '.join(sorted(known))}")


def _build(cls, table: dict, base, where: str, also: dict | None = None):
    """``base`` with the values of ``table`` (checked against ``cls``'s fields and their types) and ``also``."""
    _check_keys(table, cls, where)
    if cls is AgentConfig:
        table = _applying(table, base)
    values = dict(also or {})
    settable = base.flat() if cls is AgentConfig else None
    for key, v in table.items():
        if settable is not None and key not in settable:
            values[key] = v  # another agent's: refused below, naming who reads it
            continue
        name = key if where == "the configuration" else f"{where}.{key}"
        values[key] = typed_value(name, v, settable[key] if settable is not None else getattr(base, key))
    try:
        return base.replace(**values) if cls is AgentConfig else dataclasses.replace(base, **values)
    except (InvalidValue, TypeError) as e:
        raise ConfigError(f"{where}: {e}") from None


def _flattened(table: dict, agent: str) -> dict:
    """The ``[agent_config]`` table by hyperparameter name: its sections' tables (``[agent_config.pool]``, ...) and
    the agent's own (``[agent_config.ddpg]``, named by its module) opened, each key checked against the table that
    holds it. A file written before the sections (every name in ``[agent_config]``) reads as it is."""
    own_class = hyperparameters(agent)
    tables = {**AGENT_SECTIONS, own_table(own_class): own_class}
    others = {own_table(hyperparameters(a)): a for a in AGENTS}
    flat: dict = {}
    for key, value in table.items():
        if not isinstance(value, dict):
            flat[key] = value
            continue
        if key not in tables:
            if key in others:
                raise ConfigError(f"agent_config.{key} holds agent {others[key]}'s own hyperparameters; this run's "
                                  f"agent is {agent} (its own table is agent_config.{own_table(own_class)})")
            raise ConfigError(f"unknown table agent_config.{key}; known: {', '.join(sorted(tables))}")
        known = {f.name for f in dataclasses.fields(tables[key])}
        for name, v in value.items():
            if name not in known:
                raise ConfigError(f"unknown key {name!r} in agent_config.{key}; known: {', '.join(sorted(known))}")
            flat[name] = v
    return flat


def _applying(table: dict, base: AgentConfig) -> dict:
    """``table`` without another agent's hyperparameters at their defaults: a ``config.toml`` written when every
    agent's settings stood in one table records them all. Set to anything else, they are refused."""
    mine = base.flat()
    return {k: v for k, v in table.items() if k in mine or v != default_of(k)}


def _with_new_stop_name(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with a stop rule's old name (:data:`~invpend.training.config.LEGACY_STOP`) as its new one."""
    stop = values.get("stop")
    return {**values, "stop": LEGACY_STOP.get(stop, stop)} if isinstance(stop, str) else values


def from_dict(data: dict[str, Any], base: TrainConfig | None = None) -> TrainConfig:
    """A :class:`TrainConfig` from nested tables (as TOML gives), on top of ``base``.

    With a new ``agent`` its dataclass's defaults replace the old agent's where the two differ (its switches, its
    noise), the other values the new agent reads carry over, unless the tables set them. A stop rule's old name
    (:data:`~invpend.training.config.LEGACY_STOP`) reads as its new one.
    """
    base = base or TrainConfig()
    top = {k: v for k, v in data.items() if k not in SECTIONS and k not in (PROVENANCE, "agent")}
    _check_keys(top, TrainConfig, "the configuration")
    for name in SECTIONS:
        if name in data and not isinstance(data[name], dict):
            raise ConfigError(f"{name} must be a table")
    agent = data.get("agent", base.agent)
    if not isinstance(agent, str):
        raise ConfigError(f"agent must be a string, got {shown(agent)}")
    try:
        agent_base = carried_to(agent, base.agent_config)
    except InvalidValue as e:
        raise ConfigError(str(e)) from None
    top = _with_new_stop_name(top)
    plant = _build(PlantParams, data.get("plant", {}), base.plant, "plant")
    sections = {
        "agent_config": _build(AgentConfig, _flattened(data.get("agent_config", {}), agent), agent_base,
                               "agent_config"),
        "task": _build(TaskConfig, _task_table(data.get("task", {}), plant), base.task, "task"),
        "plant": plant,
    }
    return _build(TrainConfig, top, base, "the configuration", also=sections)


def _task_table(table: dict, plant: PlantParams) -> dict:
    """``table`` with an episode's length in steps (``max_steps``, as files wrote it before the control period was
    the rig's) as its duration in seconds at the plant's period."""
    if "max_steps" not in table:
        return table
    if "duration" in table:
        raise ConfigError("task gives both max_steps and duration; give the duration in seconds")
    steps = table["max_steps"]
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ConfigError(f"task.max_steps must be a whole number >= 1, got {shown(steps)}")
    rest = {k: v for k, v in table.items() if k != "max_steps"}
    return {**rest, "duration": steps * plant.control_period}


def same_config(text_a: str, text_b: str, but: tuple[str, ...] = ()) -> bool:
    """Whether two configuration texts describe the same run: equal after parsing, so that a file written
    before a field was added (its default then applies) still matches; ``but`` names top-level values that
    may differ (a resumed run's episode budget)."""
    if text_a == text_b:
        return True
    try:
        a, b = from_dict(tomllib.loads(text_a)), from_dict(tomllib.loads(text_b))
    except (tomllib.TOMLDecodeError, ConfigError):
        return False
    return a.replace(**{k: getattr(b, k) for k in but}) == b


def load_toml(path: str | Path, base: TrainConfig | None = None) -> TrainConfig:
    return from_dict(read_toml(path), base)


def agent_of(agent: str | None, config_file: str | Path | None) -> str:
    """The agent a new run trains: ``agent`` (``--agent``), else its config file's ``agent``, else improved DDPG.
    The two given and different are refused, rather than one beating the other in silence."""
    in_file = read_toml(config_file).get("agent") if config_file else None
    if agent and in_file is not None and in_file != agent:
        raise UsageError(f"--agent {agent} and the config file's agent = {in_file!r} disagree; give one")
    return agent or (in_file if isinstance(in_file, str) else None) or "improved-ddpg"


def resolve(agent: str, preset: str = "paper", config_file: str | Path | None = None, switches: dict | None = None,
            rig: str | Path | None = None, **top: Any) -> TrainConfig:
    """A run's whole configuration, layered: the agent's defaults, then the preset, then ``config_file``, then
    ``rig`` (a rig file: :func:`on_rig`), then the agent's ``switches`` (:data:`~invpend.agents.IMPROVEMENTS`,
    ``past_commands``), then ``top``-level values such as ``max_episodes`` (a numpy integer as Python's, a stop rule's
    old name as its new one); a value of None leaves the layer below it."""
    cfg = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent)), preset)
    data = read_toml(config_file) if config_file else {}
    if config_file:
        cfg = from_dict(data, cfg)
    if rig:
        if config_file and data.get("plant"):
            _check_one_plant(cfg.plant, config_file, rig)
        cfg = on_rig(cfg, rig)
    switches = {k: v for k, v in (switches or {}).items() if v is not None}
    if switches:
        cfg = cfg.replace(agent_config=cfg.agent_config.replace(**switches))
    values = _with_new_stop_name({k: v.item() if isinstance(v, np.integer) else v for k, v in top.items()
                                  if v is not None})
    if values.get("track_guard") is False and "policy_guard" not in values:
        values["policy_guard"] = False  # no guard in training, none in the policy
    if values.get("validate_on") == "nominal" and "validate_ranges" not in values:
        values["validate_ranges"] = ()  # the nominal plant alone, a rig file's intervals not drawn
    if "stop" in values and values["stop"] != cfg.stop and "patience" not in values:
        values["patience"] = 0  # a preset's patience belongs to its own stop rule; another drops it
    return cfg.replace(**values)


def _check_one_plant(plant: PlantParams, config_file: str | Path, rig: str | Path) -> None:
    """Refuse a configuration file's ``[plant]`` that a rig file's plant would replace: the plant given twice,
    differently."""
    from invpend.rig.rigfile import load_rig

    theirs = load_rig(rig).plant
    differ = [f.name for f in dataclasses.fields(PlantParams) if getattr(plant, f.name) != getattr(theirs, f.name)]
    if differ:
        name = differ[0]
        raise ConfigError(f"config file {config_file} sets [plant] and rig file {rig} gives the plant, and they "
                          f"differ ({name}: {getattr(plant, name):g} against {getattr(theirs, name):g}): give the "
                          f"plant once (drop --rig, or the config file's [plant])")


RIG_SPREAD = 0.05
"""Training on a rig file draws each identified parameter from its interval widened by this share of its value on
each side: an interval from 20 s of log is the estimate's uncertainty, narrower than the rig's own drift (warm
motors, worn belts) and the model's error."""


def on_rig(cfg: TrainConfig, path: str | Path) -> TrainConfig:
    """``cfg`` for the rig in the rig file at ``path``: its plant as the nominal one, and where ``cfg`` draws plants
    (``randomize``, as ``--preset hardware`` does), each identified parameter drawn from its interval (widened by
    :data:`RIG_SPREAD`), the rig's facts (its encoders, say) not drawn at all, and the other ranges as they were
    (relative ones, such as ``0.5x:2x``, now around the rig's values); where it trains behind the track guard, the
    guard is part of its policy (``policy_guard``). Where ``cfg`` validates on the nominal plant alone, the validation
    suite also runs on plants drawn from the intervals themselves (``validate_ranges``): the policy kept is a
    controller of every rig the fit allows, not of its one best guess."""
    from invpend.rig.rigfile import load_rig, randomisation

    rig = load_rig(path)
    ranges = randomisation(rig, spread=RIG_SPREAD)
    replaced = {r.split("=", 1)[0] for r in ranges} | set(rig.facts)
    randomize = cfg.randomize
    if randomize:
        randomize = tuple(r for r in randomize if r.split("=", 1)[0] not in replaced) + ranges
    validation = {}
    if cfg.validate_on == "nominal" and (intervals := randomisation(rig)):
        validation = {"validate_on": "randomised", "validate_ranges": intervals}
    try:
        # a controller for a real rig keeps the guard it trained behind, as the rig's software limit
        return cfg.replace(plant=rig.plant, randomize=randomize, rig=str(path), policy_guard=cfg.track_guard,
                           **validation)
    except InvalidValue as e:
        raise ConfigError(f"rig file {path}: {e}") from None
