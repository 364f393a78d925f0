"""A trained actor taken out of Python: an ONNX graph (:mod:`~invpend.export.onnx_graph`) and a
dependency-free C99 file (:mod:`~invpend.export.c_source`). Both take the raw state
``[x, x_dot, theta, theta_dot]`` and give the force in newtons, the observation and the scaling inside; a
policy that observes its own last K commands also takes the last K forces it gave, and one trained on
velocities estimated from encoders takes the encoders' readings (now and at the last call) instead of the
state and estimates the velocities inside (:mod:`invpend.rig.sensing`)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from invpend.controllers.policy import PolicyController, load_policy
from invpend.errors import InvalidValue, InvpendError, PolicyError, UsageError
from invpend.export.c_source import write_c
from invpend.host.files import check_apart, seed_folders
from invpend.rig.params import CONTROL_PERIOD
from invpend.runs.config_file import load_toml
from invpend.training.presets import identify

FORMATS = ("onnx", "c")


def check_targets(out: Path, fmt: str) -> list[Path]:
    """The files an export to ``out`` writes (a C source's header beside it), checked writable first."""
    if out.is_dir() or not out.name:
        raise UsageError(f"cannot write {out}: it is a folder")
    if fmt == "c" and out.suffix == ".h":
        raise UsageError(f"cannot write the C source as {out}: its header {out.name} would overwrite it; name the "
                         f"source .c")
    targets = [out, out.with_suffix(".h")] if fmt == "c" else [out]
    for path in targets:
        if path.is_dir():
            raise UsageError(f"cannot write {path}: it is a folder")
        if not path.parent.is_dir():
            raise UsageError(f"cannot write {path}: folder {path.parent} does not exist")
        if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
            raise UsageError(f"cannot write {path}: permission denied")
    return targets


def check_suffix(out: Path, fmt: str) -> None:
    """A C source named ``.c``, an ONNX graph ``.onnx``: the other way round is a slip of the user's."""
    wanted = {"c": ".c", "onnx": ".onnx"}[fmt]
    if out.suffix.lower() != wanted:
        raise UsageError(f"cannot write {'the C source' if fmt == 'c' else 'the ONNX graph'} as {out}: name it "
                         f"{wanted} (--format {fmt})")


def export_controller(name: str, rig, rig_path: str | Path, fmt: str, out: str | Path) -> list[Path]:
    """Write the classical controller ``name``, designed for ``rig`` (a :class:`~invpend.rig.rigfile.RigFile` read
    from ``rig_path``), as C99 (:mod:`~invpend.export.controller_c`): ``out`` and its header beside it."""
    if fmt != "c":
        raise InvalidValue(f"a classical controller exports as C (--format c), not {fmt!r}: ONNX is for policies")
    out = Path(out)
    targets = check_targets(out, fmt)
    check_apart(dict(zip(("export", "export's header"), targets, strict=False)), {"rig file (--rig)": rig_path})
    check_suffix(out, fmt)
    from invpend.export.controller_c import write_controller_c

    return write_controller_c(name, rig, str(rig_path), out)


def policy_folder(run_dir: str | Path) -> Path:
    """The folder holding the policy of a run: the run itself, or for a run of several seeds the first
    ``seed-N`` folder that holds one (pass ``DIR/seed-N`` to pick another)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise PolicyError(f"{run_dir}: no such run folder")
    if (run_dir / "policy.npz").is_file():
        return run_dir
    seeds = [p for p in seed_folders(run_dir) if (p / "policy.npz").is_file()]
    if not seeds:
        raise PolicyError(f"no trained policy in {run_dir} (expected policy.npz, or seed-N folders holding one)")
    return seeds[0]


def export(run_dir: str | Path, fmt: str, out: str | Path, rig: Any = None, rig_path: str | Path | None = None
           ) -> list[Path]:
    """Write the policy of ``run_dir`` as ``fmt`` ('onnx': one file; 'c': ``out`` and its header beside it). The C
    holds ``invpend_policy`` and, around it, the controllers' API (``invpend_init``, ``invpend_step``,
    ``invpend_fault``: :func:`invpend.export.controller_c.api_for_policy`) in the units of ``rig`` (a
    :class:`~invpend.rig.rigfile.RigFile` read from ``rig_path``), by default of the run's own rig file, or of its plant
    commanded in newtons.

    :return: the files written
    """
    if fmt not in FORMATS:
        raise InvalidValue(f"unknown export format {fmt!r}; choose from {', '.join(FORMATS)}")
    out = Path(out)
    targets = check_targets(out, fmt)
    folder = policy_folder(run_dir)
    check_apart(dict(zip(("export", "export's header"), targets, strict=False)),
                {f"run's {p.name}": p for p in folder.iterdir() if p.is_file()})
    check_suffix(out, fmt)
    policy: PolicyController = load_policy(folder)
    meta = policy_metadata(folder)
    try:
        if fmt == "c":
            return write_c(policy, meta, out, _api(policy, folder, rig, rig_path))
        from invpend.export.onnx_graph import write_onnx  # onnx is an optional extra

        return write_onnx(policy, meta, out)
    except OSError as e:  # what the checks above cannot see ahead (a file system that refuses, /proc)
        raise UsageError(f"cannot write {out}: {e.strerror or e}") from None


def _api(policy: PolicyController, folder: Path, rig: Any, rig_path: str | Path | None) -> tuple[str, str] | None:
    """The controllers' API around a policy, for ``rig`` or the run's own (None for a policy out of its run)."""
    from invpend.export.controller_c import api_for_policy
    from invpend.rig.rigfile import RigFile, load_rig

    if rig is None:
        try:
            cfg = load_toml(folder / "config.toml")
        except InvpendError:
            return None
        rig_path = cfg.rig or "none (the run's plant, commanded in newtons)"
        rig = load_rig(cfg.rig) if cfg.rig else RigFile(cfg.plant)
    if abs(rig.plant.control_period - policy.control_period) > 1e-9:
        raise InvalidValue(f"the policy runs at {policy.control_period * 1000:g} ms, the rig file {rig_path} at "
                           f"{rig.plant.control_period * 1000:g} ms: export it for the rig it was trained for")
    return api_for_policy(policy, rig, str(rig_path))


def _guard_words(cfg) -> str:
    """Whether the track guard is part of the exported controller, in words."""
    if cfg.policy_guard:
        return "part of this controller, as in its training and its judging (the force limit toward the centre " \
               "where the cart could no longer stop)"
    if cfg.track_guard:
        return "trained with the track guard in its training episodes; not part of this controller, which was judged " \
               "without it"
    return "none in training, none here"


def judgement(judged: dict | None) -> str:
    """The validation suite's verdict on a policy, in words, from its ``policy.json``."""
    if not judged:
        return "not judged by the validation suite"
    verdict = "a controller" if judged.get("controller") else "not a controller"
    plants = judged.get("plants", 1)
    on = f" on {plants} plants (the nominal and {plants - 1} drawn)" if plants > 1 else ""
    return (f"{verdict}: held {judged['held']} of the validation suite's {judged['episodes']} starts and pushes{on} "
            f"(episode {judged['episode']})")


def policy_metadata(folder: Path) -> dict:
    """What the exported files record about where the policy came from."""
    meta = json.loads((folder / "policy.json").read_text())
    info = {"run": str(folder.resolve()), "agent": meta.get("agent", "?"), "force_limit": str(meta["force_limit"]),
            "control_period": str(meta.get("control_period", CONTROL_PERIOD)),
            "preset": "unknown", "plant": "unknown", "seed": "unknown", "rig": meta.get("rig", {}).get("file", "none"),
            "judged": judgement(meta.get("judged")), "track_guard": "unknown"}
    try:
        cfg = load_toml(folder / "config.toml")
    except InvpendError:
        return info  # a policy copied out of its run folder: what it is, not where it came from
    info.update(preset=identify(cfg), seed=str(cfg.seed), rig=cfg.rig or "none", track_guard=_guard_words(cfg),
                plant=", ".join(f"{k}={getattr(cfg.plant, k)}" for k in cfg.plant.__dataclass_fields__))
    return info
