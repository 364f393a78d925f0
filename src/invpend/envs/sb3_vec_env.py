"""The native vector environment as a Stable-Baselines3 ``VecEnv``: SB3's algorithms take it where they refuse a
Gymnasium ``VectorEnv``, and step every copy in one compiled, vmapped call instead of one Python env each.

    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecMonitor
    from invpend.envs.sb3_vec_env import SB3VecEnv

    model = SAC("MlpPolicy", VecMonitor(SB3VecEnv(8)), train_freq=1, gradient_steps=8)

Needs Stable-Baselines3 (the ``compare`` extra). The copies reset in the step that ends their episode, SB3's
convention: its ``infos`` carry ``terminal_observation`` and ``TimeLimit.truncated``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from invpend.envs.render import draw_cart_pole
from invpend.envs.vector_env import CartPoleSwingUpVectorEnv
from invpend.errors import InvalidValue

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """``num_envs`` copies of the swing-up task (:class:`~invpend.envs.vector_env.CartPoleSwingUpVectorEnv`, which
    takes the other arguments: ``params``, ``disturbance``, ``initial``, ``task``...) behind SB3's ``VecEnv``.

    ``seed(s)`` seeds the next reset, as SB3's own vector envs do (the copies draw from one generator, so the
    seed is the first copy's: ``s + i`` of SB3's convention is not needed).

    With ``render_mode="rgb_array"`` it renders each copy (:meth:`get_images`), which SB3's ``render`` tiles and its
    ``VecVideoRecorder`` records."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any):
        if render_mode not in (None, "rgb_array"):
            raise InvalidValue(f"unsupported render_mode {render_mode!r}; choose 'rgb_array' or None")
        self.env = CartPoleSwingUpVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        self.env.render_mode = render_mode  # SB3 reads it of its envs (get_attr) to know what it may render
        super().__init__(num_envs, self.env.single_observation_space, self.env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        dones = terminated | truncated
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def get_images(self) -> list[np.ndarray | None]:
        """Each copy's picture (:func:`invpend.envs.render.draw_cart_pole`), None without ``render_mode``."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [draw_cart_pole(state, params) for state, params in zip(self.env.state, self.env.params, strict=True)]

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.env, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.env, method_name)(*method_args, **method_kwargs)] * len(list(self._get_indices(indices)))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))
