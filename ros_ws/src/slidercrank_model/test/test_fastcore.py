"""The compiled plant step (_fastcore.c) equals the readable Python reference bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from slidercrank_interface.sample import Sample
from slidercrank_model import _fastcore
from slidercrank_model.imperfection import Imperfection, ImperfectionParams
from slidercrank_model.integrator import (
    NonFiniteStateError,
    make_compiled_stepper,
    make_reference_stepper,
    make_split_acceleration,
    make_stepper,
)
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_model.rod_load import make_pin_state

MECHANISMS = [
    PlantParams(),
    PlantParams(inertia_convention="consistent"),
    PlantParams(c=0.7, k=1.1 * PlantParams().k, m_p=0.93 * PlantParams().m_p, g=0.0),
]


def _states(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    # Angles over several turns, speeds from rest to the substep cap (≈ 470 rad/s).
    th = rng.uniform(-20.0, 20.0, n)
    w = np.concatenate([rng.normal(0.0, 10.0, n // 2), rng.uniform(-600.0, 600.0, n - n // 2)])
    return [(float(a), float(b)) for a, b in zip(th, w, strict=True)]


@pytest.mark.parametrize("p", MECHANISMS)
def test_split_and_pin_state_equal_the_reference_bit_for_bit(p):
    core = make_compiled_stepper(p)
    split, pin = make_split_acceleration(p), make_pin_state(p)
    rng = np.random.default_rng(28)
    for th, w in _states(rng, 2000):
        assert core.split(th, w) == split(th, w)
        wd, force = float(rng.normal(0.0, 500.0)), float(rng.normal(0.0, 3.0))
        assert core.pin_state(th, w, wd, force) == pin(th, w, wd, force)


@pytest.mark.parametrize("dt", [1e-3, 4e-3])
@pytest.mark.parametrize("p", MECHANISMS)
def test_step_equals_the_reference_bit_for_bit(p, dt):
    compiled, reference = make_stepper(p, dt), make_reference_stepper(p, dt)
    rng = np.random.default_rng(7)
    # Isolated steps from arbitrary states (no cache, 1 … 64 substeps) ...
    for th, w in _states(rng, 1000):
        force = float(rng.normal(0.0, 2.0))
        assert compiled(th, w, force) == reference(th, w, force)
    # ... and trajectories (cache reuse), bang-bang force, from rest and from fast rotation.
    for th0, w0 in [(1.0, 0.0), (0.05, 0.0), (3.0, 120.0), (-2.0, -450.0)]:
        a = b = (th0, w0)
        for k in range(3000):
            force = (1.5, 0.0, -1.2, 0.0)[(k // 97) % 4]
            a, b = compiled(a[0], a[1], force), reference(b[0], b[1], force)
            assert a == b


def test_plant_core_equals_the_reference_loop_bit_for_bit():
    """PlantCore (compiled advance) against the pre-compiled algorithm: reference step + pin."""
    p = PlantParams(c=0.3)
    imp = ImperfectionParams(
        seed=5,
        theta_noise_std=1e-3,
        rod_load_noise_std=0.1,
        actuator_time_constant=0.004,
        actuator_delay_steps=2,
        theta_resolution=2 * math.pi / 4096,
    )
    plant = PlantCore(p, 0.4, 1.0, imperfection=imp)
    step, pin = make_reference_stepper(p), make_pin_state(p)
    split = make_split_acceleration(p)
    model = Imperfection(imp, 1e-3)
    th, w = 0.4, 1.0
    al, ga = split(th, w)
    expected = model.measure(Sample(0.0, th, w, *pin(th, w, al + 0.0 * ga, 0.0), 0.0))
    assert plant.sample() == expected
    for k in range(1, 20001):
        command = 2.0 * math.sin(0.003 * k) + (0.8 if k % 300 < 40 else 0.0)
        applied = model.actuate(command)
        th, w, wd = step(th, w, applied)
        expected = model.measure(Sample(k * 1e-3, th, w, *pin(th, w, wd, applied), applied))
        assert plant.step(command) == expected
    assert (plant.theta, plant.theta_dot) == (th, w)


def test_non_finite_step_raises_and_leaves_the_cache():
    p = PlantParams()
    core = make_compiled_stepper(p)
    reference = make_reference_stepper(p)
    good = core.step(1.0, 0.0, 0.5)
    assert good == reference(1.0, 0.0, 0.5)
    for bad in [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (good[0], good[1], 1e308)]:
        with pytest.raises(NonFiniteStateError, match="non-finite"):
            core.step(*bad)
        with pytest.raises(NonFiniteStateError, match="non-finite"):
            core.advance(*bad)
    # The failed steps changed nothing: the next step from the good state is still the reference.
    assert core.step(good[0], good[1], 0.5) == reference(good[0], good[1], 0.5)
    with pytest.raises(TypeError):
        core.step(1.0, 0.0)  # type: ignore[call-arg]


def test_compiled_sample_is_a_sample():
    core = make_compiled_stepper(PlantParams())
    values = (0.25, 1.0, -2.0, 0.01, -0.02, 3.0, -4.0, 1.5)
    fast, plain = core.sample(*values), Sample(*values)
    assert type(fast) is Sample and fast == plain and hash(fast) == hash(plain)
    assert repr(fast) == repr(plain) and fast.rod_load == plain.rod_load
    with pytest.raises(AttributeError):
        fast.t = 1.0  # type: ignore[misc]  # still frozen
    th, w, *pin = core.advance(1.0, 0.5, 0.3)
    core2 = make_compiled_stepper(PlantParams())
    assert core2.advance_sample(1.0, 0.5, 0.3, 0.001) == Sample(0.001, th, w, *pin, 0.3)


def test_imperfection_normals_equal_one_draw_of_four_per_sample():
    """The block draw gives the values of the former ``standard_normal(4)`` per sample."""
    imp = ImperfectionParams(
        seed=11, theta_noise_std=1e-3, x_p_noise_std=2e-5, rod_load_noise_std=0.2
    )
    model = Imperfection(imp, 1e-3)
    for _ in range(2):  # a reset repeats the sequence
        model.reset()
        rng = np.random.Generator(np.random.PCG64(11))
        for k in range(2500):  # across block boundaries
            true = Sample(k * 1e-3, 0.1 * k, 1.0, 0.001, 0.0, 1.0, -1.0, 0.5)
            n = rng.standard_normal(4)
            assert model.measure(true) == Sample(
                true.t,
                true.theta + 1e-3 * float(n[0]),
                1.0,
                0.001 + 2e-5 * float(n[1]),
                0.0,
                1.0 + 0.2 * float(n[2]),
                -1.0 + 0.2 * float(n[3]),
                0.5,
            )


def test_step_ns_stamps_samples_as_the_graph_does():
    """With ``step_ns`` a sample's t is the stamp's time, k·step_ns ns / 1e9 as int/int."""
    p = PlantParams()
    plain, stamped = PlantCore(p, 1.0), PlantCore(p, 1.0, step_ns=1_000_000)
    for k in range(1, 5001):
        a, b = plain.step(0.4), stamped.step(0.4)
        assert b.t == (k * 1_000_000) / 1_000_000_000 == stamped.t
        assert a.t == k * 1e-3 == plain.t
        assert dataclasses.replace(a, t=b.t) == b
    # The same conversion far into a run (days of 1 kHz steps), and at an odd rate.
    for k in (10**6 + 7, 2**31 + 3, 86_400_000 * 30 + 11):
        for ns in (1_000_000, 333_333, 2_500_000):
            assert (k * ns) / 1e9 == (k * ns) / 1_000_000_000
    with pytest.raises(ValueError, match="step_ns"):
        PlantCore(p, 1.0, step_ns=0)


def test_uninitialised_stepper_refuses():
    core = _fastcore.Stepper.__new__(_fastcore.Stepper)
    with pytest.raises(RuntimeError, match="not initialised"):
        core.step(1.0, 0.0, 0.0)
