"""A run's folder and configuration, without the trainer (nor JAX): a new run's configuration as ``invpend train``
builds it (:func:`make_config`), a new folder checked, a resumed run's configuration and seeds read from its folder.
:mod:`invpend.runs.runner` trains in them."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from invpend.errors import CheckpointError, UsageError
from invpend.host.files import check_folder, seed_folders
from invpend.runs.config_file import load_toml, resolve
from invpend.training.config import TrainConfig

__all__ = ["find_runs", "free_run_folder", "load_run_config", "make_config", "new_run_folder", "resumed_run"]


def make_config(agent: str = "improved-ddpg", preset: str = "paper", rig: str | Path | None = None,
                **values: Any) -> TrainConfig:
    """A run's configuration as ``invpend train`` builds it: the agent's defaults, then the preset, then the rig file
    (its plant nominal, and with ``randomize`` its identified intervals drawn), then ``values``, the configuration's
    own fields (``max_episodes=50``, ``seed=3``); :meth:`TrainConfig.replace` changes it further.

    :param agent: ddpg, improved-ddpg, td3 or sac (:data:`invpend.agents.AGENTS`)
    :param preset: paper, fast, efficient or hardware (:data:`invpend.training.presets.PRESETS`)
    """
    unknown = sorted(set(values) - {f.name for f in dataclasses.fields(TrainConfig)})
    if unknown:
        raise UsageError(f"TrainConfig has no field {unknown[0]!r}")
    return resolve(agent, preset, rig=rig, **values)


def free_run_folder(parent: Path, stem: str) -> Path:
    """A new run folder ``parent/STEM-N``, the first N from 1 not yet taken."""
    n = 1
    while (Path(parent) / f"{stem}-{n}").exists():
        n += 1
    return new_run_folder(Path(parent) / f"{stem}-{n}")


def resumed_run(folder: Path, max_episodes: int | None = None, given: list[str] | tuple[str, ...] = ()
                ) -> tuple[TrainConfig, list[int] | None]:
    """The configuration and seeds a resumed run continues with (:func:`find_runs`): its own ``config.toml``, whose
    episode budget ``max_episodes`` may extend but not shorten. ``given``: the other settings the caller was given
    (their flags), refused, for the run's folder holds its configuration."""
    if given:
        raise UsageError(f"--resume DIR continues the run in DIR with its own config.toml; drop {given[0]} "
                         f"(only --max-episodes extends it)")
    cfg, seeds = find_runs(Path(folder))
    if max_episodes is not None:
        if max_episodes < cfg.max_episodes:
            raise UsageError(f"--max-episodes {max_episodes} is below the run's budget of {cfg.max_episodes}: "
                             f"--resume extends a run, it does not shorten it")
        cfg = cfg.replace(max_episodes=max_episodes)
    return cfg, seeds


def load_run_config(run_dir: Path) -> TrainConfig:
    path = Path(run_dir) / "config.toml"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} has no config.toml: not a training run folder")
    return load_toml(path)


def find_runs(folder: Path) -> tuple[TrainConfig, list[int] | None]:
    """The configuration of the run in ``folder`` and its seeds: the ``seed-N`` folders of a run of several
    seeds, or None for a single run (its seed is in the configuration)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UsageError(f"{folder}: no such run folder")
    seed_dirs = seed_folders(folder)
    if seed_dirs:
        return load_run_config(seed_dirs[0]), [int(p.name.split("-", 1)[1]) for p in seed_dirs]
    return load_run_config(folder), None


def new_run_folder(folder: Path) -> Path:
    """``folder`` checked for a new run: it must not hold anything yet, and it can be made (:func:`train` makes it
    with its configuration at once)."""
    folder = check_folder(folder, "the run")
    if folder.exists() and any(folder.iterdir()):
        raise UsageError(f"{folder} is not empty: use --resume {folder} to continue it, or another --out")
    return folder
