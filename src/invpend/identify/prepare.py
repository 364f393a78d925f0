"""The logs ``invpend identify`` fits, read and checked: each read (:func:`~invpend.identify.log.read_log`), held
against the rig's facts, its conventions read or refused (:mod:`invpend.identify.conventions`), its pole's zero taken
off; all before any fit, each refusal one line."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import NamedTuple

from invpend.identify.conventions import check_senses, check_sensors, check_twice, unwrapped
from invpend.identify.log import RigLog, check_against, read_log, zeroed
from invpend.identify.parameters import with_command_limit
from invpend.rig.params import PlantParams

__all__ = ["Prepared", "prepared"]

LARGE = 10_000_000
"""Bytes of log from which its reading is announced (about 300,000 rows; a second or more to read): a smaller log
is read before a line could be printed, so that a refusal is the only line."""


class Prepared(NamedTuple):
    """The logs ready to fit."""

    logs: list[RigLog]
    offsets: list[float]
    """The pole's zero taken off each, in rad (:func:`~invpend.identify.log.pole_zero`)."""
    notes: list[str]
    """What was read from them and changed (an angle unwrapped), one line each."""


def prepared(paths: list[str], facts: PlantParams, command_gain: float | None, command_limit: float | None,
             command_unit: str = "N", progress: Callable[[str], None] | None = None) -> Prepared:
    """The logs at ``paths`` ready to fit: in the fit's conventions, checked against ``facts`` (the command in its
    ``command_unit``: newtons times ``command_gain``, None where the gain is to be fitted, up to ``command_limit`` in
    its unit where given)."""
    say = progress or (lambda line: None)
    logs: list[RigLog] = []
    offsets: list[float] = []
    notes: list[str] = []
    for path in paths:
        if os.path.getsize(path) >= LARGE if os.path.isfile(path) else False:
            say(f"reading {path} ({os.path.getsize(path) / 1e6:.0f} MB)")
        log = read_log(path)
        check_twice([*logs, log], [*paths[:len(logs)], path])
        if command_gain is not None:
            check_against(log.scaled(command_gain), with_command_limit(facts, command_gain, command_limit), path)
        else:
            check_against(log, facts, path, commands=command_limit is not None, unit=command_unit, limit=command_limit)
        check_sensors(log, facts, path)
        log, note = unwrapped(log, path)
        notes += [note] if note else []
        log, offset = zeroed(log, path)
        check_senses(log, facts, path)
        logs.append(log)
        offsets.append(offset)
    return Prepared(logs, offsets, notes)
