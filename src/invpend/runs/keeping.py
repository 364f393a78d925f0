"""The policies a run keeps: the best one on the validation suite (the controller it stops at), the last and the first
successful one, and what their files record of the rig and of the suite's verdict."""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from pathlib import Path
from typing import Any

from invpend._jax import jax
from invpend.controllers.policy import POLICY, save_policy
from invpend.envs.guard import guard_record
from invpend.runs import checkpoint
from invpend.runs.stopping import rank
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
    """Which policies a run keeps and writes. Unless it is judged (:attr:`TrainConfig.judged`): the last. Judged, each
    policy scored on the validation suite that ranks above every earlier one (:func:`~invpend.runs.stopping.rank`:
    more episodes held, then a better score) becomes the best (``policy``), and so does the controller a run stops
    at; the last and the first successful one are written beside it. The kept ones live in the checkpoint, so a
    resumed run keeps the same."""

    def __init__(self, cfg: TrainConfig, out: Path, rows: list[dict], kept: dict):
        self.cfg, self.out, self.rows, self.kept = cfg, out, rows, kept
        self.suite = compiled(validation.make_validation(cfg), kept["best"]) if cfg.judged else None
        self.track_limits = validation.track_limits(cfg)

    def best_rank(self) -> tuple[int, float] | None:
        return max((r for r in map(rank, self.rows) if r is not None), default=None)

    @property
    def _stops_at_controller(self) -> bool:
        """The run stops at its first controller, which it keeps (with patience it keeps the best-ranked)."""
        return self.cfg.stop == "controller" and not self.cfg.patience

    def _due(self, episode: int, success: bool, first_success: bool) -> bool:
        every = self.cfg.eval_every
        return bool(every and episode % every == 0) or first_success or success

    def after_episode(self, episode: int, actor: Any, success: bool, first_success: bool) -> dict:
        """Score ``actor`` if it is due (every ``eval_every`` episodes, and after every episode whose success check
        passed: the episodes to a controller are counted exactly) and keep it as it deserves; the row's
        ``eval_score``, ``eval_held`` and ``controller``."""
        result: dict[str, float | int | bool | None] = {"eval_score": None, "eval_held": None, "controller": None}
        if self.suite is not None and self._due(episode, success, first_success):
            previous = self.best_rank()
            score, held = validation.score(self.suite(actor), self.track_limits, self.cfg.plant.control_period)
            controller = validation.is_controller(held, len(self.track_limits), self.cfg.controller_share)
            if previous is None or (held, score) > previous or (controller and self._stops_at_controller):
                self.kept["best"] = actor
            result = {"eval_score": score, "eval_held": held, "controller": controller}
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
                        control_period=cfg.plant.control_period,
                        guard=guard_record(cfg.plant) if cfg.policy_guard else None)
        if not scored:
            write(last)
            return
        write(last, name="last-policy", judged=self._judged(self.rows[-1] if self.rows else None))
        first = next((r for r in self.rows if r["success"]), None)
        if first is not None:
            write(jax.device_get(self.kept["first_success"]), name=KEPT["first_success"], judged=self._judged(first))
        if self.best_rank() is None:
            write(last)
            return
        chosen = next((r for r in self.rows if r.get("controller")), None) if self._stops_at_controller else None
        best = chosen or max((r for r in self.rows if rank(r) is not None), key=lambda r: rank(r) or (0, -math.inf))
        write(jax.device_get(self.kept["best"]), judged=self._judged(best))

    def _judged(self, row: dict | None) -> dict | None:
        """What a policy file records of the suite's verdict on the policy of ``row`` (None where not scored)."""
        if row is None or row.get("eval_held") is None:
            return None
        return {"episode": row["episode"], "held": row["eval_held"], "episodes": len(self.track_limits),
                "plants": len(self.track_limits) // validation.EPISODES, "controller": bool(row.get("controller")),
                "score": row["eval_score"]}


def rig_record(cfg: TrainConfig) -> dict | None:
    """What a policy file records of the rig it was trained for: the rig file and its plant (None without one)."""
    if not cfg.rig:
        return None
    return {"file": cfg.rig, "plant": {k: v for k, v in dataclasses.asdict(cfg.plant).items()
                                       if not (isinstance(v, float) and math.isinf(v))}}
