"""The held-out check predicts in numpy what the fit simulates in JAX: the same model, to rounding."""

import numpy as np
import pytest

from invpend.identify import fit
from invpend.identify.parameters import FITTED, OF_THE_LOG
from invpend.rig.params import PlantParams


@pytest.mark.parametrize("lagged", [False, True])
def test_the_numpy_predictions_are_the_fits_own_simulation(float64, lagged):
    import jax

    facts = PlantParams(track_limit=0.4, control_period=0.02)
    values = {**{name: getattr(facts, name) for name in FITTED}, "coulomb_friction": 0.2, "pivot_friction": 1e-3}
    if lagged:  # the actuator's stages in the graph, not the ideal actuator's short cut
        values.update(actuator_lag=0.012, force_deadband=0.05)
    rng = np.random.default_rng(3)
    z = np.array([values[name] for name in FITTED] + [4.5, 0.1, 0.007]) / fit.SCALE
    assert len(z) == len(FITTED) + len(OF_THE_LOG)
    wiring = fit.log_wiring(facts, 0.02)
    local = np.column_stack([rng.normal(0, 0.05, 3), rng.normal(0, 0.2, 3), np.pi + rng.normal(0, 0.5, 3),
                             rng.normal(0, 1.0, 3), rng.normal(0, 0.5, 3)])
    commands = rng.uniform(-1, 1, (3, 60 + fit.HISTORY))
    unfitted = fit._unfitted(facts)
    jax_runs = jax.vmap(lambda s, u: fit._simulate(z, s, u, unfitted, wiring))(local, commands)
    numpy_runs = fit._simulated_in_numpy(z, local, commands, unfitted, wiring)
    assert numpy_runs.shape == jax_runs.shape == (3, 61, 2)
    assert np.abs(numpy_runs - np.asarray(jax_runs)).max() < 1e-9
    assert np.ptp(numpy_runs[:, :, 1]) > 0.5  # the pole swings: the comparison is not of states at rest
