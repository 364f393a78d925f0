"""invpend: swing-up and balance of the first-order inverted pendulum with reinforcement learning
and classical control, reproducing Hu et al., Appl. Sci. 2023, 13, 7594.

Importing this package only registers the Gymnasium environment ``invpend/CartPoleSwingUp-v0``;
JAX and everything else load when a submodule is used.
"""

__version__ = "0.1.0"

ENV_ID = "invpend/CartPoleSwingUp-v0"


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="invpend.env:CartPoleSwingUpEnv", max_episode_steps=None,
                 vector_entry_point="invpend.vector_env:CartPoleSwingUpVectorEnv")


_register()
