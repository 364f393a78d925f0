"""Bad input is answered in one line with exit code 2, checked before any work or output: nothing is written and no
folder is left behind. Each case here was answered with a traceback, in silence or after writing before."""

import math

import numpy as np
import pytest

from invpend.cli import main


def refused(capsys, argv, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("invpend: error: ") and needle in err, err


def test_a_plot_that_cannot_be_drawn_is_refused_before_the_trajectory_is_written(tmp_path, capsys):
    refused(capsys, ["simulate", "--out", str(tmp_path / "s.csv"), "--plot", str(tmp_path / "s.csv2")], ".csv2")
    refused(capsys, ["simulate", "--out", str(tmp_path / "s.png"), "--plot", str(tmp_path / "s.png")], "same file")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["simulate", "animate"])
def test_a_negative_seed_is_refused(tmp_path, capsys, command):
    refused(capsys, [command, "--scenario", "white-noise", "--seed", "-1", "--out", str(tmp_path / "a.gif")], ">= 0")


@pytest.mark.parametrize("table, needle", [
    ("[agent_config]\nhidden = [64]\n", "hidden must be two whole numbers"),
    ("[agent_config]\nhidden = [64, 64, 64]\n", "hidden must be two whole numbers"),
    ("[agent_config]\nhidden = [64, 0]\n", "hidden must be two whole numbers"),
    ("[agent_config]\ntau = 'fast'\n", "agent_config.tau must be float"),
    ("[plant]\ncart_mass = 'heavy'\n", "plant.cart_mass must be float"),
    ("[plant]\ntheta_counts = 0.5\n", "theta_counts must be positive and whole"),
])
def test_a_config_value_of_the_wrong_type_shape_or_range_names_its_field_and_leaves_no_folder(tmp_path, capsys, table,
                                                                                           needle):
    (tmp_path / "c.toml").write_text(table)
    refused(capsys, ["train", "--config", str(tmp_path / "c.toml"), "--out", str(tmp_path / "run")], needle)
    assert not (tmp_path / "run").exists()


def test_a_fractional_encoder_count_is_refused(capsys):
    refused(capsys, ["simulate", "--set", "theta_counts=0.5"], "theta_counts must be positive and whole")
    refused(capsys, ["simulate", "--set", "theta_counts=2048.5"], "theta_counts must be positive and whole")


def test_ranges_whose_corners_are_impossible_plants_are_refused_everywhere(tmp_path, capsys):
    """The dead zone must stay below the force limit: ``--set`` refused it, and now the grids and the randomisation
    ranges too, at the corner where it fails."""
    refused(capsys, ["simulate", "--set", "force_limit=1", "--set", "force_deadband=2"], "force_deadband")
    refused(capsys, ["robustness", "--controller", "lqr", "--grid", "force_limit=1:15:3", "--grid",
                     "force_deadband=0:2:3", "--out", str(tmp_path / "maps")], "force_deadband=2")
    refused(capsys, ["train", "--randomize", "force_limit=1:15", "--randomize", "force_deadband=0:2", "--out",
                     str(tmp_path / "run")], "force_limit=1")
    assert list(tmp_path.iterdir()) == []


def test_robustness_checks_its_controllers_and_its_folder_before_creating_it(tmp_path, capsys):
    refused(capsys, ["robustness", "--controller", "lqr", "--controller", f"policy:{tmp_path / 'none'}", "--grid",
                     "pole_mass=0.1:0.3:2", "--out", str(tmp_path / "maps")], "no trained policy")
    refused(capsys, ["robustness", "--controller", "open-loop", "--grid", "pole_mass=0.1:0.3:2", "--out",
                     str(tmp_path / "maps")], "open-loop")
    (tmp_path / "file").write_text("")
    refused(capsys, ["robustness", "--controller", "lqr", "--grid", "pole_mass=0.1:0.3:2", "--out",
                     str(tmp_path / "file")], "it is a file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_an_agent_flag_and_a_config_files_agent_that_disagree_are_refused(tmp_path, capsys):
    (tmp_path / "c.toml").write_text("agent = 'td3'\n")
    refused(capsys, ["train", "--agent", "sac", "--config", str(tmp_path / "c.toml"), "--out", str(tmp_path / "r")],
            "disagree")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("flag", [["--seed", "3"], ["--preset", "fast"], ["--agent", "sac"], ["--track-guard"],
                                  ["--eval-every", "2"], ["--out", "elsewhere"]])
def test_resume_refuses_every_flag_but_the_episode_budget(tmp_path, capsys, flag):
    (tmp_path / "config.toml").write_text("max_episodes = 5\n")
    refused(capsys, ["train", "--resume", str(tmp_path), *flag], f"drop {flag[0]}")


def test_resume_refuses_to_shorten_a_run(tmp_path, capsys):
    (tmp_path / "config.toml").write_text("max_episodes = 5\n")
    refused(capsys, ["train", "--resume", str(tmp_path), "--max-episodes", "3"], "below the run's budget of 5")


@pytest.mark.parametrize("action", [[math.nan], [math.inf], [-math.inf]])
def test_the_environments_refuse_a_non_finite_action(action):
    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.envs.vector_env import CartPoleSwingUpVectorEnv

    env = CartPoleSwingUpEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(action, np.float32))
    assert np.all(np.isfinite(env.state))  # the state is as it was
    envs = CartPoleSwingUpVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.array([[0.0], action], np.float32))


def test_the_gymnax_env_refuses_a_stack_of_rigs_passed_as_one():
    pytest.importorskip("gymnax")
    import jax

    from invpend.envs.gymnax_env import CartPoleSwingUp
    from invpend.errors import InvalidValue
    from invpend.rig.params import PlantParams
    from invpend.rig.step import stack
    from invpend.rig.variation import fixed

    env = CartPoleSwingUp()
    params = env.default_params.replace(rig=stack([fixed({}, PlantParams(pole_mass=m)) for m in (0.1, 0.2)]),
                                        max_steps_in_episode=np.full(2, 1250))
    key = jax.random.PRNGKey(0)
    with pytest.raises(InvalidValue, match=r"EnvParams.rig.cart_mass has shape \(2,\)"):
        env.reset(key, params)
    obs, state = env.reset(key)
    with pytest.raises(InvalidValue, match="not one rig's scalar"):
        env.step(key, state, 0.5, params.replace(max_steps_in_episode=1250))
    keys = jax.random.split(key, 2)
    obs, _ = jax.vmap(env.reset)(keys, params)  # the same stack, vmapped, is two rigs
    assert obs.shape == (2, 5)


def test_a_resume_removes_what_a_kill_mid_write_left(tmp_path):
    from invpend.host.files import atomic_write, remove_leftovers

    atomic_write(tmp_path / "progress.csv", lambda f: f.write(b"episode\n"))
    (tmp_path / ".checkpoint.npz.abc123.tmp").write_bytes(b"half")
    assert [p.name for p in remove_leftovers(tmp_path)] == [".checkpoint.npz.abc123.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["progress.csv"]


@pytest.mark.parametrize("user, expected", [
    ("", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"),
    ("--xla_cpu_max_isa=AVX",
     "--xla_cpu_max_isa=AVX --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"),
    ("--xla_cpu_multi_thread_eigen=true", "--xla_cpu_multi_thread_eigen=true intra_op_parallelism_threads=1"),
])
def test_workers_get_the_users_xla_flags_and_one_thread(user, expected):
    """Local processes and Ray tasks alike: a flag the user set is kept, never replaced, and the one-thread flags are
    added where the user did not set them."""
    from invpend.host.xla import worker_flags

    assert worker_flags(user) == expected
    assert worker_flags(worker_flags(user)) == expected
