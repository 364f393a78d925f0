import math

import pytest

from invpend.rig.params import ParameterError, PlantParams, field_names


def test_defaults_are_table_1():
    p = PlantParams()
    assert (p.pole_mass, p.cart_mass, p.pole_half_length, p.cart_friction, p.gravity) == (0.2, 0.46, 0.25, 0.08, 9.81)
    assert (p.force_limit, p.track_limit, p.pole_inertia, p.substeps, p.pivot_friction) == (15.0, 3.5, "rod", 10, 0.0)


def test_field_names_are_the_documented_ones():
    assert set(field_names()) == {
        "cart_mass", "pole_mass", "pole_half_length", "cart_friction", "pivot_friction",
        "gravity", "force_limit", "track_limit", "pole_inertia", "substeps", "control_period",
        "coulomb_friction", "coulomb_speed", "actuator_lag", "force_deadband", "x_resolution", "theta_counts",
        "motor_torque_constant", "motor_resistance", "motor_gear_ratio", "motor_pinion_radius", "motor_voltage_limit",
    }


def test_the_effects_of_real_rigs_are_off_by_default():
    p = PlantParams()
    assert (p.coulomb_friction, p.actuator_lag, p.force_deadband) == (0.0, 0.0, 0.0) and not p.has_motor


def test_rod_and_point_inertia():
    assert PlantParams().pole_centroid_inertia == pytest.approx(0.2 * 0.25**2 / 3)
    assert PlantParams(pole_inertia="point").pole_centroid_inertia == 0.0


@pytest.mark.parametrize(
    "field,value",
    [
        ("cart_mass", -1.0), ("pole_mass", 0.0), ("pole_half_length", -0.1), ("gravity", 0.0),
        ("cart_friction", -0.01), ("pivot_friction", -1.0), ("force_limit", 0.0), ("track_limit", -3.0),
        ("cart_mass", math.nan), ("pole_mass", math.inf), ("substeps", 0), ("substeps", 2.5),
        ("pole_inertia", "disc"), ("gravity", "heavy"),
        ("actuator_lag", -0.01), ("coulomb_friction", -0.5), ("force_deadband", -1.0), ("force_deadband", 15.0),
        ("coulomb_speed", 0.0), ("coulomb_speed", -0.01),
    ],
)
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        PlantParams(**{field: value})


def test_assignments_parse_by_type():
    p = PlantParams().with_assignments(["cart_mass=1.5", "substeps=4", "pole_inertia=point"])
    assert (p.cart_mass, p.substeps, p.pole_inertia) == (1.5, 4, "point")


@pytest.mark.parametrize("text,match", [
    ("cart_mass", "NAME=VALUE"), ("wheel_mass=1", "unknown"), ("cart_mass=heavy", "cart_mass"),
    ("cart_mass=nan", "cart_mass"), ("substeps=1.5", "substeps"),
])
def test_bad_assignments(text, match):
    with pytest.raises(ParameterError, match=match):
        PlantParams().with_assignments([text])
