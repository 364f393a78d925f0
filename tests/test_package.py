"""The package's face: its public names, loaded lazily, and its folders by layer."""

import subprocess
import sys
from pathlib import Path

import invpend

PACKAGE = Path(invpend.__file__).parent


def test_import_invpend_loads_no_jax_and_its_public_names_load_on_use():
    code = ("import sys, invpend\n"
            "assert 'jax' not in sys.modules, 'import invpend loaded JAX'\n"
            "p = invpend.PlantParams(pole_mass=0.3)\n"
            "assert 'jax' not in sys.modules, 'PlantParams loaded JAX'\n"
            "for name in invpend.__all__:\n"
            "    getattr(invpend, name)\n"
            "print(p.pole_mass)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "0.3"


def test_each_public_name_is_the_object_its_module_defines():
    from invpend.envs.gym_env import TrackGuard
    from invpend.evaluation.simulate import simulate
    from invpend.rig.params import PlantParams

    assert invpend.PlantParams is PlantParams and invpend.simulate is simulate and invpend.TrackGuard is TrackGuard
    assert set(invpend.__all__) >= set(invpend._PUBLIC)


def test_an_unknown_name_is_an_attribute_error():
    try:
        invpend.no_such_name  # noqa: B018
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("invpend.no_such_name did not raise")


def test_at_most_six_modules_stay_at_the_top_of_the_package():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 6, top


def test_no_function_of_the_package_is_longer_than_fifty_lines():
    """The habit ``docs/architecture.md`` states: a function that grows past 50 lines is split."""
    import ast

    long = [f"{path.relative_to(PACKAGE)}:{node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for path in sorted(PACKAGE.rglob("*.py"))
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 50]
    assert not long, long


def test_a_run_configuration_is_built_without_jax():
    """The agents' hyperparameters live below the agents' modules: a run's whole configuration (every agent and
    preset) is built, checked and written without importing an agent or JAX, so a bad setting is refused at once."""
    code = ("import sys\n"
            "from invpend.runs.config_file import resolve, to_toml\n"
            "for agent in ('ddpg', 'improved-ddpg', 'td3', 'sac'):\n"
            "    for preset in ('paper', 'fast', 'efficient', 'hardware'):\n"
            "        to_toml(resolve(agent, preset))\n"
            "assert 'jax' not in sys.modules, 'building a configuration loaded JAX'\n")
    subprocess.run([sys.executable, "-c", code], check=True)
