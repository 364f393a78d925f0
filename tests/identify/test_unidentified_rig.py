"""A rig file whose log identified nothing of what a design needs is not silently used (issue 52): a controller
designed on the model is refused for it in one line, a policy's training says so, a controller that needs no model
runs."""

import pytest

from invpend.cli import main
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, write_rig


def _rig(path, **identified):
    write_rig(path, RigFile(PlantParams(track_limit=0.4), {}, identified, ("track_limit",), {"log": "log.csv"}))
    return str(path)


@pytest.mark.parametrize("argv", [
    ["simulate", "--controller", "lqr", "--duration", "1"],
    ["simulate", "--controller", "energy-lqrd", "--duration", "1"],
    ["export", "--controller", "energy-lqr", "--format", "c", "--out", "OUT/c.c"],
    ["robustness", "--controller", "lqr", "--grid", "pole_mass=0.1:0.2:2", "--out", "OUT/maps"],
])
def test_a_design_on_what_the_log_did_not_identify_is_refused(tmp_path, capsys, argv):
    rig = _rig(tmp_path / "rig.toml", cart_mass=True, pole_mass=True, pole_half_length=False)
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    assert main([*argv, "--rig", rig]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did not identify pole_half_length" in err, err
    assert not (tmp_path / "c.c").exists() and not (tmp_path / "maps").exists()


def test_a_controller_that_needs_no_model_runs_and_a_fact_counts_as_known(tmp_path, capsys):
    rig = _rig(tmp_path / "rig.toml", pole_half_length=False)
    assert main(["simulate", "--controller", "pid", "--duration", "1", "--rig", rig]) == 0
    write_rig(tmp_path / "given.toml", RigFile(PlantParams(track_limit=0.4), {}, {"pole_half_length": False},
                                               ("track_limit", "pole_half_length")))
    assert main(["simulate", "--controller", "lqr", "--duration", "1", "--rig", str(tmp_path / "given.toml")]) == 0
    # a cart's mass left wide (a motor's inertia on it, as the shared real rig's) is no bar to a design
    wide = _rig(tmp_path / "wide.toml", cart_mass=False, pole_mass=True, pole_half_length=True)
    assert main(["simulate", "--controller", "energy-lqr", "--duration", "1", "--rig", wide]) == 0


def test_training_on_such_a_rig_says_what_it_trains_on(tmp_path, capsys):
    rig = _rig(tmp_path / "rig.toml", pole_mass=False)
    main(["train", "--rig", rig, "--preset", "fast", "--max-episodes", "1", "--out", str(tmp_path / "run")])
    assert "did not identify pole_mass; the policy trains on the fit's guesses" in capsys.readouterr().err
