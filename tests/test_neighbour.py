"""invpend is a guest in its user's process: using it leaves JAX's configuration (float32 by default) and
matplotlib's backend as the user had them, while its plant still runs in float64."""

import math
import subprocess
import sys

import numpy as np
import pytest
from rig.test_plant import reference_rhs


def _jax_default_float():
    import jax.numpy as jnp

    return jnp.zeros(1).dtype


@pytest.mark.slow
def test_using_invpend_leaves_jax_in_float32(tmp_path):
    import gymnasium as gym
    import jax

    import invpend
    from invpend.agents.config import AgentConfig
    from invpend.controllers.registry import make_controller
    from invpend.envs.task import TaskConfig
    from invpend.evaluation.robustness import parse_axis, robustness_map
    from invpend.evaluation.simulate import simulate
    from invpend.runs.runner import train
    from invpend.training.config import TrainConfig

    assert not jax.config.jax_enable_x64
    env = gym.make(invpend.ENV_ID)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    simulate(make_controller("energy-lqr"), duration=0.5)
    robustness_map("lqr", [parse_axis("pole_mass=0.5x:2x:2")], duration=0.5)
    cfg = TrainConfig(task=TaskConfig(duration=0.6), max_episodes=2, true_q0_every=1,
                      agent_config=AgentConfig.for_agent("improved-ddpg", replay_capacity=500, pool_capacity=100))
    train(cfg, tmp_path / "run")
    assert not jax.config.jax_enable_x64
    assert _jax_default_float() == np.float32


def test_importing_changes_no_global_state():
    code = ("import jax, matplotlib, importlib; import jax.numpy as jnp; backend = matplotlib.get_backend()\n"
            "for module in ('invpend', 'invpend.envs.gym_env', 'invpend.envs.vector_env', 'invpend.runs.runner',"
            " 'invpend.reproduction.plots', 'invpend.reproduction.report'):\n"
            "    importlib.import_module(module)\n"
            "    assert jnp.zeros(1).dtype == 'float32', (module, jnp.zeros(1).dtype)\n"
            "    assert matplotlib.get_backend() == backend, (module, backend, matplotlib.get_backend())")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr.strip().splitlines()[-1]


def test_the_plant_runs_in_float64_for_a_float32_user():
    """The entry points enter float64 themselves: the open-loop simulation agrees with scipy's DOP853 as the
    float64 plant does (float32 would miss by about 1e-5)."""
    from scipy.integrate import solve_ivp

    from invpend.controllers.base import OpenLoop
    from invpend.evaluation.simulate import simulate
    from invpend.rig.params import PlantParams

    params = PlantParams(pivot_friction=0.01)
    forces = np.random.default_rng(1).uniform(-15, 15, 100)
    s0 = np.array([0.0, 0.0, math.pi - 0.3, 0.0])
    ours = simulate(OpenLoop(forces), params, None, s0, duration=2.0).states[1:]
    s, ref = s0, []
    for f in forces:
        s = solve_ivp(reference_rhs(params, f), (0, 0.02), s, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        ref.append(s)
    assert np.max(np.abs(ours - np.array(ref))) < 1e-7
    assert _jax_default_float() == np.float32
