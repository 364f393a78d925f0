import numpy as np
import pytest

from invpend.rig.disturbances import NoDisturbance, Pulse, Sum, WhiteNoise, pulse_onsets, scenario


def test_white_noise_is_held_and_has_the_block_variance():
    w = WhiteNoise()
    f = w.forces(500, 0.02)
    assert np.all(f.reshape(-1, 5) == f.reshape(-1, 5)[:, :1]), "each sample held for 0.1 s = 5 steps"
    long = WhiteNoise(seed=3).forces(200_000, 0.02)[::5]
    assert np.std(long) == pytest.approx(1.0, rel=0.02)  # sqrt(0.1 / 0.1)
    assert abs(np.mean(long)) < 0.02


def test_white_noise_seeded_and_rng_draws():
    assert np.array_equal(WhiteNoise().forces(100, 0.02), WhiteNoise(seed=23341).forces(100, 0.02))
    assert not np.array_equal(WhiteNoise(seed=1).forces(100, 0.02), WhiteNoise(seed=2).forces(100, 0.02))
    w = WhiteNoise(seed=None)
    a = w.forces(100, 0.02, np.random.default_rng(5))
    b = w.forces(100, 0.02, np.random.default_rng(5))
    assert np.array_equal(a, b)


def test_pulse_matches_simulink_pulse_generator():
    p = Pulse()
    t = np.arange(600) * 0.02
    f = p.forces(600, 0.02)
    assert np.all(f[t < 5.0 - 1e-9] == 0)
    on = (t >= 5.0 - 1e-9) & (np.mod(t - 5.0 + 1e-9, 2.0) < 0.4 - 1e-9)
    assert np.array_equal(f == 1.0, on)
    assert f[250] == 1.0 and f[269] == 1.0 and f[270] == 0.0 and f[350] == 1.0
    assert np.sum(f[250:350]) == 20  # 0.4 s of each 2 s period
    np.testing.assert_allclose(p.onsets(10.0), [5.0, 7.0, 9.0])


def test_none_and_sums():
    assert np.all(NoDisturbance().forces(10, 0.02) == 0)
    s = WhiteNoise() + Pulse()
    assert isinstance(s, Sum)
    np.testing.assert_allclose(s.forces(600, 0.02), WhiteNoise().forces(600, 0.02) + Pulse().forces(600, 0.02))
    np.testing.assert_allclose(pulse_onsets(s, 10.0), [5.0, 7.0, 9.0])


def test_scenarios_and_bad_values():
    assert isinstance(scenario("white-noise", 7), WhiteNoise) and scenario("white-noise", 7).seed == 7
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario("earthquake")
    with pytest.raises(ValueError):
        WhiteNoise(power=-1)
    with pytest.raises(ValueError):
        Pulse(period=0)
