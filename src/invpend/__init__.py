"""invpend: swing-up and balance of the first-order inverted pendulum with reinforcement learning
and classical control, reproducing Hu et al., Appl. Sci. 2023, 13, 7594.

Importing this package registers the Gymnasium environments ``invpend/CartPoleSwingUp-v0`` and
``invpend/CartPoleRig-v0`` (a real rig over a link) and nothing more:
the public names below load their modules when first used, so ``import invpend`` imports no JAX.

- :class:`PlantParams`, :class:`TaskConfig`: the plant and rig effects; the reward and the episode
- :func:`make_controller`, :func:`simulate`, :func:`metrics`: a controller by name, a closed loop, its metrics
- :data:`ENV_ID`, :class:`TrackGuard`: the Gymnasium environment and the track guard as its wrapper;
  :data:`RIG_ENV_ID`: a real rig as one (``invpend.deploy``: the link, the supervisor, the real-time loop);
  :class:`CartPoleSwingUp`: the same task as a functional gymnax environment (the ``functional`` extra)
- :func:`train`, :func:`make_config`, :class:`TrainConfig`: train a run (a preset's configuration, or your own)
- :func:`load_policy`: a trained policy, with ``predict(obs)`` on one observation or a batch
- :class:`RigParams`: the closed loop's parameters

The package's folders are its layers, in the order the data flows: ``rig`` (parameters, plant, actuator,
sensors, the closed loop's step) -> ``envs`` (the task, the environments) -> ``agents``, ``controllers`` ->
``evaluation`` -> ``training`` -> ``runs`` -> ``deploy`` -> ``reproduction``, ``export`` -> ``cli``
(``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

ENV_ID = "invpend/CartPoleSwingUp-v0"
RIG_ENV_ID = "invpend/CartPoleRig-v0"
"""A real rig (or ``invpend emulate``'s) in real time: ``gym.make(RIG_ENV_ID, rig_file=..., link=...)``."""

_PUBLIC = {
    "PlantParams": "invpend.rig.params",
    "RigParams": "invpend.rig.step",
    "TaskConfig": "invpend.envs.task",
    "CartPoleSwingUpEnv": "invpend.envs.gym_env",
    "TrackGuard": "invpend.envs.gym_env",
    "CartPoleSwingUp": "invpend.envs.gymnax_env",
    "make_controller": "invpend.controllers.registry",
    "simulate": "invpend.evaluation.simulate",
    "metrics": "invpend.evaluation.metrics",
    "TrainConfig": "invpend.training.config",
    "train": "invpend.runs.runner",
    "make_config": "invpend.runs.folders",
    "load_policy": "invpend.controllers.policy",
}
"""Each public name and the module that defines it."""

__all__ = ["ENV_ID", "RIG_ENV_ID", "CartPoleSwingUp", "CartPoleSwingUpEnv", "PlantParams", "RigParams", "TaskConfig",
           "TrackGuard", "TrainConfig", "__version__", "load_policy", "make_config", "make_controller", "metrics",
           "simulate", "train"]

if TYPE_CHECKING:  # pragma: no cover - for type checkers and editors
    from invpend.controllers.policy import load_policy
    from invpend.controllers.registry import make_controller
    from invpend.envs.gym_env import CartPoleSwingUpEnv, TrackGuard
    from invpend.envs.gymnax_env import CartPoleSwingUp
    from invpend.envs.task import TaskConfig
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate
    from invpend.rig.params import PlantParams
    from invpend.rig.step import RigParams
    from invpend.runs.folders import make_config
    from invpend.runs.runner import train
    from invpend.training.config import TrainConfig


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'invpend' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        # no horizon in the spec: the environment truncates at the task's duration at its rig's period itself
        # (1250 steps at 20 ms, 5000 at 5 ms), and follows a horizon gym.make is given
        register(id=ENV_ID, entry_point="invpend.envs.gym_env:CartPoleSwingUpEnv",
                 vector_entry_point="invpend.envs.vector_env:CartPoleSwingUpVectorEnv")
    if RIG_ENV_ID not in registry:
        # a real rig (invpend.deploy.rig_env): it truncates at the task's duration at the rig's period itself, and
        # is not deterministic (time is real)
        register(id=RIG_ENV_ID, entry_point="invpend.deploy.rig_env:CartPoleRigEnv", nondeterministic=True)


_register()
