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
