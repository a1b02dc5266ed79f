"""Plant parameters: Table 1 values, validation messages, YAML loading; oscillation figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slidercrank_interface.table import ParameterError, load_ros_params_yaml
from slidercrank_model import dynamics as dyn
from slidercrank_model import oscillation as osc
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PHYSICS_KEYS, PlantParams, parameter_specs

# The package's own file, beside this test in the source tree (colcon test runs it there).
PLANT_YAML = Path(__file__).resolve().parents[1] / "config" / "plant.yaml"


def test_defaults_are_table_1_in_si():
    p = PlantParams()
    assert (p.r, p.l, p.k, p.c) == (0.0221, 0.127, 760.0, 1.0)
    assert (p.m_r, p.m_l, p.m_p) == (0.017, 0.099, 0.72)
    assert (p.I_r, p.I_l, p.g, p.l_0) == (2.94e-6, 533e-6, 9.81, 0.050)
    assert p.inertia_convention == "paper"
    assert p.rod_tilt_inertia == p.I_l
    assert PlantParams(inertia_convention="consistent").rod_tilt_inertia == pytest.approx(
        533e-6 - 0.099 * 0.0635**2, rel=1e-12
    )
    # (d) F_s,max, blank in Table 1: k r, the "approximately 17 N" of section 3.
    assert p.max_static_spring_force == pytest.approx(16.796, rel=1e-12)


def test_spec_table_describes_every_field():
    specs = list(parameter_specs())
    assert {s.name for s in specs} == PHYSICS_KEYS
    assert len(specs) == 12
    for s in specs:
        assert s.description and s.read_only
        assert s.type in (float, str)
        if s.type is float:
            assert s.unit and s.min is not None and s.max is not None and s.min < s.max
    units = {s.name: s.unit for s in specs}
    assert units["k"] == "N/m" and units["I_l"] == "kg m^2" and units["g"] == "m/s^2"
    assert next(s for s in specs if s.name == "inertia_convention").choices == (
        "paper",
        "consistent",
    )


@pytest.mark.parametrize(
    ("kwargs", "fragments"),
    [
        ({"m_p": -0.5}, ["'m_p'", "-0.5", "greater than 0.0", "kg"]),
        ({"I_r": 0.0}, ["'I_r'", "0.0", "greater than 0.0"]),
        ({"k": -1.0}, ["'k'", "-1.0", "minimum 0.0"]),
        ({"c": -0.1}, ["'c'", "-0.1", "minimum 0.0"]),
        ({"g": -9.81}, ["'g'", "-9.81", "minimum 0.0"]),
        ({"k": math.nan}, ["'k'", "nan", "finite"]),
        ({"m_l": math.inf}, ["'m_l'", "inf", "finite"]),
        ({"r": 0.2}, ["'r'", "0.2", "'l' = 0.127"]),
        ({"inertia_convention": "centroid"}, ["'inertia_convention'", "'centroid'", "'paper'"]),
        (
            {"I_l": 1e-4, "inertia_convention": "consistent"},
            ["'I_l'", "0.0001", "0.00039919275", "centroidal"],
        ),
        ({"k": True}, ["'k'", "True", "bool"]),
        ({"g": "9.81"}, ["'g'", "'9.81'", "str"]),
    ],
)
def test_validation_names_parameter_value_and_limit(kwargs, fragments):
    with pytest.raises(ParameterError) as err:
        PlantParams(**kwargs)
    for fragment in fragments:
        assert fragment in str(err.value)
    assert isinstance(err.value, ValueError)


def test_from_mapping_checks_keys_and_types():
    p = PlantParams.from_mapping({"k": 500, "m_p": 0.5, "inertia_convention": "consistent"})
    assert p.k == 500.0 and isinstance(p.k, float) and p.inertia_convention == "consistent"
    with pytest.raises(ParameterError, match=r"unknown parameter 'kk' \(= 1\) for PlantParams"):
        PlantParams.from_mapping({"kk": 1})
    with pytest.raises(ParameterError, match=r"'m_p' = '0.7' has type str, expected a number"):
        PlantParams.from_mapping({"m_p": "0.7"})
    with pytest.raises(ParameterError, match=r"'c' = True has type bool"):
        PlantParams.from_mapping({"c": True})
    assert PlantParams.from_mapping({"rate_hz": 1000, "g": 0}, ignore_unknown={"rate_hz"}).g == 0.0
    assert PlantParams.from_mapping(PlantParams(k=3.0).to_mapping()) == PlantParams(k=3.0)


def test_shipped_yaml_is_table_1():
    assert PlantParams.from_ros_yaml(PLANT_YAML) == PlantParams()
    assert set(load_ros_params_yaml(PLANT_YAML, "slidercrank_plant")) >= PHYSICS_KEYS


def test_ros_yaml_sections_merge_and_node_keys_are_skipped(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    k: 700.0\n    g: 9.81\n    rate_hz: 1000.0\n"
        "/sim/slidercrank_plant:\n  ros__parameters:\n    g: 0.0\n"
        "other_node:\n  ros__parameters:\n    k: 1.0\n"
    )
    assert load_ros_params_yaml(f, "slidercrank_plant") == {"k": 700.0, "g": 0.0, "rate_hz": 1000.0}
    p = PlantParams.from_ros_yaml(f)
    assert (p.k, p.g) == (700.0, 0.0)
    with pytest.raises(ParameterError, match="'rate_hz'"):
        PlantParams.from_ros_yaml(f, ignore_unknown=frozenset())
    assert PlantParams.from_ros_yaml(f, ignore_unknown={"rate_hz"}).k == 700.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    m_p: -1.0\n")
    with pytest.raises(ParameterError, match=r"'m_p' = -1\.0 kg must be greater than 0\.0 kg"):
        PlantParams.from_ros_yaml(bad)
    none = tmp_path / "none.yaml"
    none.write_text("other:\n  ros__parameters:\n    k: 1.0\n")
    with pytest.raises(ParameterError, match="no '/\\*\\*' or 'slidercrank_plant' section"):
        PlantParams.from_ros_yaml(none)
    with pytest.raises(ParameterError, match="cannot read"):
        PlantParams.from_ros_yaml(tmp_path / "missing.yaml")


def test_rig_params_validation():
    assert ImperfectionParams().is_perfect
    with pytest.raises(ParameterError, match=r"'actuator_delay_steps' = 1\.5 has type float"):
        ImperfectionParams(actuator_delay_steps=1.5)
    with pytest.raises(ParameterError, match=r"'theta_noise_std' = -1\.0 rad is below the minimum"):
        ImperfectionParams(theta_noise_std=-1.0)


# ---- oscillation figures ---------------------------------------------------------------------


@pytest.mark.parametrize("g", [9.81, 0.0])
def test_rest_angle_is_the_equilibrium_near_85_degrees(g):
    p = PlantParams(g=g)
    th = osc.rest_angle(p)
    assert math.degrees(th) == pytest.approx(85.0, abs=0.5)  # the paper's "θ ≈ 85°"
    # Equilibrium condition V′ = 0 (scale of V′: k r², ~0.4 N m) and a minimum (V″ > 0).
    assert abs(float(dyn.potential_derivative(th, p))) < 1e-14
    assert float(dyn.potential_second_derivative(th, p)) > 0.0
    mirror = osc.rest_angle(p, near=1.5 * math.pi)
    assert math.degrees(mirror) == pytest.approx(275.0, abs=0.5)
    if g == 0.0:  # the spring alone: at rest at half stroke, x_p = 0, mirror-symmetric
        assert float(dyn.potential_energy(th, p)) < 1e-30
        assert mirror == pytest.approx(2 * math.pi - th, abs=1e-12)
    else:  # gravity pulls the crank pin down: the rest moves towards θ < 90° minus a little
        assert th < osc.rest_angle(PlantParams(g=0.0))


def test_small_amplitude_frequency_is_the_limit_of_eq5():
    p = PlantParams(c=0.0)
    th = osc.rest_angle(p)
    f0 = osc.small_amplitude_frequency(p)
    assert osc.oscillation_frequency(p, th + math.radians(0.05)) == pytest.approx(f0, rel=1e-6)
    assert 4.7 < f0 < 4.8


def test_eq5_quadrature_is_converged_and_turning_angles_balance_energy():
    p = PlantParams(c=0.0)
    for deg in (10.0, 84.0, 170.0):
        th0 = math.radians(deg)
        periods = [osc.oscillation_period(p, th0, nodes=n) for n in (32, 64, 256)]
        assert periods[0] == pytest.approx(periods[2], rel=1e-13)
        assert periods[1] == pytest.approx(periods[2], rel=1e-13)
        lo, rest, hi = osc.turning_angles(p, th0)
        assert lo < rest < hi and th0 in (lo, hi)
        v = [float(dyn.potential_energy(x, p)) for x in (lo, hi)]
        assert v[0] == pytest.approx(v[1], rel=1e-14)
    # Larger swings are slower (non-isochronous, Fig. 3), gravity lowers the frequency near
    # the dead centres.
    f = [osc.oscillation_frequency(p, math.radians(d)) for d in (10.0, 30.0, 60.0)]
    assert f[0] < f[1] < f[2]
    assert osc.oscillation_frequency(p, 0.3) < osc.oscillation_frequency(PlantParams(g=0.0), 0.3)


def test_eq5_refuses_releases_that_do_not_oscillate():
    p = PlantParams()
    with pytest.raises(ValueError, match="rotates"):
        # Barriers: V(1.65°) = 0.18578 J < V(177.65°) = 0.18585 J; from 177° the crank passes TDC.
        osc.turning_angles(p, math.radians(177.0))
    with pytest.raises(ValueError, match="rest angle"):
        osc.oscillation_period(p, osc.rest_angle(p))


def test_eq6_printed_value_and_what_it_computes():
    p = PlantParams()
    assert osc.EQ6_PRINTED_HZ == 5.1
    assert osc.eq6_frequency(p) == pytest.approx(4.848, abs=1e-3)  # k/(m_p + m_l)
    assert osc.eq6_piston_only_frequency(p) == pytest.approx(5.171, abs=1e-3)  # k/m_p
    assert abs(osc.eq6_frequency(p) - osc.EQ6_PRINTED_HZ) > 0.2


def test_eq7_equivalent_crank_mass():
    p = PlantParams()
    assert osc.equivalent_crank_mass(p, 0.5 * math.pi) == pytest.approx(p.I_r / p.r**2, rel=1e-12)
    assert osc.equivalent_crank_mass(p, 0.0) == math.inf
    m = osc.equivalent_crank_mass(p, np.radians([0.0, 10.0, 45.0, 90.0]))
    assert m[0] == math.inf and m[1] > m[2] > m[3]
