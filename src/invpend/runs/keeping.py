"""The policies a run keeps: the best one on the validation suite, the last and the first successful one, and what
their files record of the rig."""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from pathlib import Path
from typing import Any

from invpend._jax import jax
from invpend.controllers.policy import POLICY, save_policy
from invpend.runs import checkpoint
from invpend.training import validation
from invpend.training.config import TrainConfig
from invpend.training.episode import policy_params

__all__ = ["KEPT", "KeptPolicies", "compiled", "rig_record"]

KEPT = {"best": POLICY, "first_success": "first-success-policy"}
"""The policies a scored run keeps besides its last (``last-policy``), and their file names."""


def compiled(function: Any, *example: Any) -> Any:
    """``function`` compiled now for arguments shaped like ``example``: a run pays for compiling what it calls
    only every few episodes at its start, not in the middle of its episodes."""
    return jax.jit(function).lower(*example).compile()


class KeptPolicies:
    """Which policies a run keeps and writes. Without ``eval_every``: the last. With it, each policy scored
    on the validation suite that beats every earlier score becomes the best (``policy``); the last and the
    first successful one are written beside it. The kept ones live in the checkpoint, so a resumed run
    keeps the same."""

    def __init__(self, cfg: TrainConfig, out: Path, rows: list[dict], kept: dict):
        self.cfg, self.out, self.rows, self.kept = cfg, out, rows, kept
        self.suite = compiled(validation.make_validation(cfg), kept["best"]) if cfg.eval_every else None
        self.track_limits = validation.track_limits(cfg)

    def best_score(self) -> float | None:
        return max((r["eval_score"] for r in self.rows if r.get("eval_score") is not None), default=None)

    def after_episode(self, episode: int, actor: Any, first_success: bool) -> dict:
        """Score ``actor`` if it is due (every ``eval_every`` episodes and at the first success) and keep it
        as it deserves; the row's ``eval_score`` and ``eval_held``."""
        result: dict[str, float | int | None] = {"eval_score": None, "eval_held": None}
        if self.suite is not None and (episode % self.cfg.eval_every == 0 or first_success):
            previous = self.best_score()
            score, held = validation.score(self.suite(actor), self.track_limits, self.cfg.plant.control_period)
            if previous is None or score > previous:
                self.kept["best"] = actor
            result = {"eval_score": score, "eval_held": held}
        if first_success:
            self.kept["first_success"] = actor
        return result

    def save(self, carry: Any, config_text: str) -> None:
        cfg, scored = self.cfg, self.suite is not None
        checkpoint.save(self.out / "checkpoint.npz", carry, {"config": config_text, "rows": self.rows},
                        self.kept if scored else None)
        last = jax.device_get(policy_params(cfg, carry))
        write = partial(save_policy, self.out, cfg.agent, cfg.plant.max_force,
                        past_commands=cfg.agent_config.past_commands,
                        estimates_velocities=cfg.estimates_velocities, rig=rig_record(cfg),
                        control_period=cfg.plant.control_period)
        if not scored:
            write(last)
            return
        write(last, name="last-policy")
        if any(r["success"] for r in self.rows):
            write(jax.device_get(self.kept["first_success"]), name=KEPT["first_success"])
        write(jax.device_get(self.kept["best"]) if self.best_score() is not None else last)


def rig_record(cfg: TrainConfig) -> dict | None:
    """What a policy file records of the rig it was trained for: the rig file and its plant (None without one)."""
    if not cfg.rig:
        return None
    return {"file": cfg.rig, "plant": {k: v for k, v in dataclasses.asdict(cfg.plant).items()
                                       if not (isinstance(v, float) and math.isinf(v))}}
