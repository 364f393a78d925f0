"""A rig file, ``RIG.toml``: one real rig's plant, as ``invpend identify`` fits it or as a user writes it.

    [plant]                 # any PlantParams field; what is not given is the paper's
    cart_mass = 0.94
    track_limit = 0.4
    [intervals]             # 95 % intervals of the fitted values (identify writes them)
    cart_mass = [0.91, 0.97]
    [identified]            # fitted and pinned down by the log (true), or fitted but not excited (false)
    cart_mass = true
    [facts]                 # given, not fitted: the datasheet's (identify records which)
    names = ["track_limit", "force_limit", "x_resolution", "theta_counts"]
    [command]               # what the rig is commanded in: its unit, newtons per unit (default: N, 1)
    unit = "duty"
    gain = 4.5

``--rig RIG.toml`` in ``train``, ``simulate``, ``robustness`` and ``animate``, and ``rig=`` in the Gymnasium
environment, make the rig's plant the nominal one. Training with ``--preset hardware`` draws each identified
parameter from its interval (:func:`randomisation`) rather than around the paper's plant.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import tomli_w

from invpend.errors import ConfigError, InvalidValue, shown, typed_value
from invpend.host.files import atomic_write, read_toml
from invpend.rig.params import ParameterError, PlantParams

__all__ = ["COMMAND_UNITS", "CommandScale", "RigFile", "load_rig", "randomisation", "write_rig"]

SECTIONS = ("plant", "intervals", "identified", "facts", "command", "fit")
COMMAND_UNITS = ("N", "V", "duty")
"""What a rig is commanded in: newtons, volts (a motor's amplifier), PWM duty (an H-bridge)."""


@dataclass(frozen=True)
class CommandScale:
    """What a rig is commanded in: a command of ``c`` units gives ``gain * c`` newtons, and the rig takes at most its
    plant's force limit over the gain (its full scale: 1 for a duty commanded in full)."""

    unit: str = "N"
    """:data:`COMMAND_UNITS`."""
    gain: float = 1.0
    """Newtons per unit of the command (1 for newtons)."""

    def __post_init__(self) -> None:
        if self.unit not in COMMAND_UNITS:
            raise InvalidValue(f"command unit must be one of {', '.join(COMMAND_UNITS)}, got {shown(self.unit)}")
        if isinstance(self.gain, bool) or not isinstance(self.gain, (int, float)) or not (
                math.isfinite(self.gain) and self.gain > 0):
            raise InvalidValue(f"command gain must be a positive number (N per unit), got {shown(self.gain)}")
        if self.unit == "N" and self.gain != 1.0:
            raise InvalidValue(f"a command in newtons has a gain of 1 N per N, got {self.gain:g}")
        object.__setattr__(self, "gain", float(self.gain))

    def limit(self, plant: PlantParams) -> float:
        """The largest command in the rig's unit: the plant's force limit over the gain."""
        return plant.max_force / self.gain

    def to_unit(self, force: float) -> float:
        """The command in the rig's unit of a force in N."""
        return force / self.gain

    def to_newtons(self, command: float) -> float:
        return command * self.gain


@dataclass(frozen=True)
class RigFile:
    """What a rig file holds."""

    plant: PlantParams
    """The rig's plant: fitted values, facts, and the paper's for the rest."""
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    """95 % intervals of the fitted parameters."""
    identified: dict[str, bool] = field(default_factory=dict)
    """For each fitted parameter: did the log pin it down (its interval narrow against what matters)?"""
    facts: tuple[str, ...] = ()
    """The parameters given, not fitted."""
    fit: dict = field(default_factory=dict)
    """How the fit went (the log, its seconds, the held-out error): a record, not read back."""
    command: CommandScale = field(default_factory=CommandScale)
    """What the rig is commanded in (its unit and gain): what ``invpend run`` sends it."""

    def unidentified(self, names: tuple[str, ...]) -> list[str]:
        """Those of ``names`` that the rig's log did not identify (``identified`` false) and that are not facts."""
        return [n for n in names if self.identified.get(n) is False and n not in self.facts]

    @property
    def source(self) -> str:
        return str(self.fit.get("log", "written by hand"))


def _sections(path: str | Path, table: dict) -> dict:
    """``table``, refused in one line if empty (the paper's plant would stand in for the rig, a 7 m rail) or holding
    a section that is not one of :data:`SECTIONS`, or not a table."""
    if not table:
        raise ConfigError(f"rig file {path} is empty: give at least its [plant] (the rail, track_limit, if nothing "
                          f"else), as invpend identify writes it")
    for section in table:
        if section not in SECTIONS:
            raise ConfigError(f"rig file {path}: unknown section [{section}]; known: {', '.join(SECTIONS)}")
        if not isinstance(table[section], dict):
            raise ConfigError(f"rig file {path}: {section} must be a table ([{section}])")
    return table


def load_rig(path: str | Path) -> RigFile:
    """The rig file at ``path``; :class:`~invpend.errors.ConfigError` in one line, naming the field, for a missing or
    malformed file, an unknown section or key, a value of the wrong type or an impossible plant."""
    table = _sections(path, read_toml(path, "rig"))
    names = {f.name for f in dataclasses.fields(PlantParams)}
    values = {}
    for key, value in table.get("plant", {}).items():
        if key not in names:
            raise ConfigError(f"rig file {path}: unknown plant parameter {key!r}")
        values[key] = typed_value(f"plant.{key}", value, getattr(PlantParams(), key))
    try:
        plant = PlantParams(**values)
    except InvalidValue as e:
        raise ConfigError(f"rig file {path}: {e}") from None
    intervals = _intervals(path, table.get("intervals", {}), plant, names)
    identified = {}
    for key, flag in table.get("identified", {}).items():
        if key not in names or not isinstance(flag, bool):
            raise ConfigError(f"rig file {path}: identified.{key} must be a plant parameter's true or false")
        identified[key] = flag
    facts = table.get("facts", {}).get("names", [])
    if not isinstance(facts, list) or not all(isinstance(n, str) and n in names for n in facts):
        raise ConfigError(f"rig file {path}: facts.names must be a list of plant parameters")
    command = table.get("command", {})
    unknown = set(command) - {"unit", "gain"}
    if unknown:
        raise ConfigError(f"rig file {path}: unknown key command.{sorted(unknown)[0]}; known: unit, gain")
    try:
        scale = CommandScale(**command)
    except InvalidValue as e:
        raise ConfigError(f"rig file {path}: {e}") from None
    return RigFile(plant, intervals, identified, tuple(facts), dict(table.get("fit", {})), scale)


def _intervals(path, table: dict, plant: PlantParams, names) -> dict[str, tuple[float, float]]:
    intervals = {}
    for key, bounds in table.items():
        ok = (isinstance(bounds, list) and len(bounds) == 2
              and all(isinstance(b, (int, float)) and not isinstance(b, bool) and math.isfinite(b) for b in bounds))
        if key not in names or not ok or bounds[0] > bounds[1]:
            raise ConfigError(f"rig file {path}: intervals.{key} must be a plant parameter's [low, high], "
                              f"got {shown(bounds)}")
        if not bounds[0] <= getattr(plant, key) <= bounds[1]:
            raise ConfigError(f"rig file {path}: intervals.{key} = {bounds} does not hold plant.{key}")
        intervals[key] = (float(bounds[0]), float(bounds[1]))
    return intervals


def write_rig(path: str | Path, rig: RigFile) -> None:
    """Write ``rig`` to ``path`` atomically (:func:`load_rig` reads it back as it was)."""
    default = PlantParams()
    kept = set(rig.intervals) | set(rig.facts)
    plant = {f.name: getattr(rig.plant, f.name) for f in dataclasses.fields(PlantParams)
             if getattr(rig.plant, f.name) != getattr(default, f.name) or f.name in kept}
    table: dict = {"plant": plant}
    if rig.intervals:
        table["intervals"] = {k: [float(lo), float(hi)] for k, (lo, hi) in rig.intervals.items()}
    if rig.identified:
        table["identified"] = dict(rig.identified)
    if rig.facts:
        table["facts"] = {"names": list(rig.facts)}
    if rig.command != CommandScale():
        table["command"] = {"unit": rig.command.unit, "gain": rig.command.gain}
    if rig.fit:
        table["fit"] = rig.fit
    text = tomli_w.dumps(table)
    atomic_write(Path(path), lambda f: f.write(text.encode()))


def randomisation(rig: RigFile, spread: float = 0.0) -> tuple[str, ...]:
    """``--randomize`` ranges (``NAME=LO:HI``) that draw each identified parameter from its interval, widened on
    each side by ``spread`` times the value: what training on this rig, rather than on one plant, draws."""
    ranges = []
    for name, (lo, hi) in rig.intervals.items():
        if not rig.identified.get(name, False):
            continue
        value = getattr(rig.plant, name)
        low, hi = max(lo - spread * abs(value), 0.0), hi + spread * abs(value)
        try:  # a parameter that must be positive (the dry friction's speed) keeps its interval's own lower end
            rig.plant.replace(**{name: low})
        except ParameterError:
            low = lo
        lo = low
        if hi > lo:
            ranges.append(f"{name}={lo:.6g}:{hi:.6g}")
    return tuple(ranges)
