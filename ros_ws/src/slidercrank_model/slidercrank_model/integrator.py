"""Fixed-step integration of Eq. 2 with a zero-order hold on the actuator force.

Method: Butcher's explicit 7-stage, 6th-order Runge–Kutta method (J. C. Butcher, "On Runge-Kutta
processes of high order", J. Austral. Math. Soc. 4, 1964), one step per 1 ms sample (equal
substeps in fast rotation, see :data:`MAX_STEP_ANGLE`).

Why this method (measured on the Table 1 mechanism, 60 s free oscillation, C = 0, dt = 1 ms,
release at 10° / 170°, the hardest cases because the motion passes close to a dead centre):

========================  ================  =====================  ==========================
method                    evaluations/step  max |ΔE|/E over 60 s   verdict
========================  ================  =====================  ==========================
classical RK4             4 (3 + reuse)     2.3e-6 … 5.2e-6        fails the 1e-6 requirement
RK4, 2 substeps           8                 7e-8 … 1.7e-7          passes, 6x margin
Dormand–Prince 5 (fixed)  6 (FSAL)          4e-8 … 1.2e-7          passes, 10x margin
Butcher RK6 (this)        7 (6 + reuse)     3e-11 … 2.6e-10        passes, >3000x margin
========================  ================  =====================  ==========================

- One-step, self-starting: the force may jump at every 1 ms boundary (zero-order hold, a
  bang-bang controller), which breaks the history that multistep methods rely on.
- Explicit: a symplectic implicit Runge–Kutta (Gauss) would need a nonlinear solve per step,
  and the Hamiltonian in θ is not separable (M depends on θ), so Störmer–Verlet does not apply.
- 6th order buys four orders of magnitude in energy and phase error for one more evaluation
  than the 5th-order alternative, leaving margin for the fast rotation the controller reaches.
- The last evaluation of each step (θ̈ at the new state, needed anyway for the rod load) is the
  first stage of the next step. The force enters linearly, θ̈ = α(θ, θ̇) + F γ(θ) with
  γ = (dx_p/dθ)/M, so that evaluation is stored as (α, γ) and reused with the next step's force:
  7 evaluations of the mechanism per 1 ms sample, rod load included. Every stage is formed the
  same way (α + F γ), so reuse and recomputation give bit-identical results.
- Fast rotation (|θ̇| dt > :data:`MAX_STEP_ANGLE`) splits the 1 ms step into equal RK6
  substeps with the same held force, so the accuracy holds up to the node's speed range.
- One definition, two executions. The readable Python below (:func:`_make_split`,
  :func:`_make_rk6`, :func:`make_reference_stepper`, on :mod:`math` floats) is the reference;
  :func:`make_stepper` runs the same arithmetic compiled (``_fastcore.c``, built by
  scripts/setup.sh), term by term in the same order and without fused multiply-adds, so the two
  agree bit for bit (tests/core/test_fastcore.py). The plant node and every offline loop step
  through :class:`~slidercrank_model.plant.PlantCore`, i.e. the compiled step.
  :func:`make_batch_stepper` is the numpy variant for sweeps over many initial states.

Figures (speed of the reference and the compiled step, accuracy): docs/benchmarks-offline.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from slidercrank_interface.sample import Sample
from slidercrank_model import _fastcore
from slidercrank_model.physical_params import PlantParams

FloatArray = npt.NDArray[np.float64]

#: (θ, θ̇) → (α, γ): θ̈ = α + F γ [rad/s², rad/(s² N)].
SplitAcceleration = Callable[[float, float], tuple[float, float]]
#: (θ, θ̇, F) → (θ_new, θ̇_new, θ̈_new): one ZOH step; θ̈_new is at the new state with the same F.
Stepper = Callable[[float, float, float], tuple[float, float, float]]


class NonFiniteStateError(FloatingPointError):
    """The integrated state became NaN or infinite; the step was not taken."""


def make_split_acceleration(p: PlantParams) -> SplitAcceleration:
    """Fast scalar Eq. 2 split into the force-free part and the force gain.

    Returns ``f(θ, θ̇) -> (α, γ)`` with θ̈ = α + F_act γ. Same terms as
    :func:`slidercrank_model.dynamics.acceleration`, written with the θ-derivatives of the
    body positions (tested equal to it).
    """
    split: SplitAcceleration = _make_split(p, math.sin, math.cos, math.sqrt)
    return split


def _make_split(
    p: PlantParams, sin: Callable[[Any], Any], cos: Callable[[Any], Any], sqrt: Callable[[Any], Any]
) -> Callable[[Any, Any], tuple[Any, Any]]:
    """:func:`make_split_acceleration` with the given sin, cos and sqrt: :mod:`math`'s for the
    scalar stepper, numpy's for :func:`make_batch_stepper` (one formula, only operators
    otherwise, so it runs on floats and arrays alike)."""
    r, l = float(p.r), float(p.l)
    l2 = l * l
    I_r, I_t = float(p.I_r), float(p.rod_tilt_inertia)
    m_p, m_l, q_l = float(p.m_p), float(p.m_l), 0.25 * p.m_l
    grav = (p.m_r + p.m_l) * p.g * 0.5  # (m_r + m_l) g/2 [N]; × r cos θ: Eq. 2's gravity
    k, C = float(p.k), float(p.c)

    def split(th: Any, w: Any) -> tuple[Any, Any]:
        rs = r * sin(th)
        rc = r * cos(th)
        a = sqrt(l2 - rs * rs)  # Eq. 3
        ia = 1.0 / a
        a1 = -rs * rc * ia  # da/dθ, Eq. 3
        a2 = -(rc * rc - rs * rs + a1 * a1) * ia  # d²a/dθ²
        x1 = a1 - rs  # dx_p/dθ
        x2 = a2 - rc  # d²x_p/dθ²
        f1 = rc * ia  # dφ/dθ
        f2 = -(rs + f1 * a1) * ia  # d²φ/dθ²
        u1 = rs - 0.5 * a1  # −dx_G/dθ (rod COM; dy_G/dθ = rc/2)
        u2 = rc - 0.5 * a2  # −d²x_G/dθ² (d²y_G/dθ² = −rs/2)
        # M and ½M′ of Eq. 2, terms in the paper's order: crank, rod tilt, piston, rod COM.
        M = I_r + I_t * f1 * f1 + m_p * x1 * x1 + m_l * u1 * u1 + q_l * rc * rc
        hM1 = I_t * f1 * f2 + m_p * x1 * x2 + m_l * u1 * u2 - q_l * rc * rs
        iM = 1.0 / M
        # α = (Q_C − ½M′θ̇² − V′)/M with Q_C = −C x1² θ̇ (A.9), V′ = grav r cos θ + k x_p x1,
        # x_p = r cos θ + a − l; γ = x1/M.
        return (
            -(C * x1 * x1 * w + hM1 * w * w + grav * rc + k * (rc + a - l) * x1) * iM,
            x1 * iM,
        )

    return split


def make_acceleration(p: PlantParams) -> Callable[[float, float, float], float]:
    """Fast scalar θ̈(θ, θ̇, F_act) [rad/s²] (Eq. 2 with Q = Q_C + F_act dx_p/dθ)."""
    split = make_split_acceleration(p)

    def acceleration(th: float, w: float, force: float) -> float:
        alpha, gamma = split(th, w)
        return alpha + force * gamma

    return acceleration


# Butcher (1964) 7-stage 6th-order tableau; c = (0, 1/3, 2/3, 1/3, 1/2, 1/2, 1).
_A21 = 1.0 / 3.0
_A32 = 2.0 / 3.0
_A41, _A42, _A43 = 1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0
_A51, _A52, _A53, _A54 = -1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0
_A62, _A63, _A64, _A65 = 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 1.0 / 2.0
_A71, _A72, _A73, _A74, _A76 = 9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, -16.0 / 11.0
_B1, _B3, _B4, _B5, _B7 = 11.0 / 120.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, 11.0 / 120.0


#: Largest crank rotation per RK6 (sub)step [rad] at moderate speed. Passing a dead centre at
#: speed, M(θ) changes by a factor of 12 within about ±20°, which the steps must resolve; a fixed
#: 1 ms step is accurate for the paper's motion (free oscillation peaks near 30 rad/s, rotation
#: near 5 Hz near 35–40 rad/s) but not for fast rotation: from TDC without substeps the energy
#: drifts 3e-9 in 10 s at 40 rad/s, 2e-6 at 80 rad/s and 2e-3 at 150 rad/s. So a step is split
#: into equal substeps once |θ̇| dt exceeds this angle, and above :data:`SUBSTEP_SPEED` the
#: substep angle shrinks as (SUBSTEP_SPEED/|θ̇|)^¾ (the error per angle grows with speed).
#: Measured relative energy drift per simulated second with this rule, both conventions:
#: ≤ 1e-9 at 30 rad/s (1 step), ≤ 9e-9 at 50–100 rad/s (2–5 substeps), ≤ 1.6e-8 at 200–500 rad/s
#: (17–64 substeps, 50–170 µs per 1 ms step).
MAX_STEP_ANGLE = 0.04
#: Speed [rad/s] above which the substep angle shrinks (see :data:`MAX_STEP_ANGLE`).
SUBSTEP_SPEED = 40.0
#: Upper bound on substeps per step, so a runaway state cannot stall a 1 kHz loop (reached near
#: 470 rad/s at 1 ms; beyond it accuracy degrades gracefully instead).
MAX_SUBSTEPS = 64


def _make_rk6(
    split: Callable[[Any, Any], tuple[Any, Any]], h: float
) -> Callable[[Any, Any, Any, Any, Any], tuple[Any, Any, Any, Any]]:
    """One RK6 step of length ``h`` from (θ, θ̇) whose split acceleration (α, γ) is known.

    Returns ``rk6(θ, θ̇, α, γ, F) -> (θ_new, θ̇_new, α_new, γ_new)``: on floats for
    :func:`make_stepper`, on numpy arrays (F broadcasting) for :func:`make_batch_stepper`.
    """
    # The tableau scaled by h, as closure locals (cheaper to read than module globals).
    a21, a32 = h * _A21, h * _A32
    a41, a42, a43 = h * _A41, h * _A42, h * _A43
    a51, a52, a53, a54 = h * _A51, h * _A52, h * _A53, h * _A54
    a62, a63, a64, a65 = h * _A62, h * _A63, h * _A64, h * _A65
    a71, a72, a73, a74, a76 = h * _A71, h * _A72, h * _A73, h * _A74, h * _A76
    b1, b3, b4, b5, b7 = h * _B1, h * _B3, h * _B4, h * _B5, h * _B7

    def rk6(th: Any, w: Any, al: Any, ga: Any, force: Any) -> tuple[Any, Any, Any, Any]:
        k1 = al + force * ga
        w1 = w
        w2 = w + a21 * k1
        al, ga = split(th + a21 * w1, w2)
        k2 = al + force * ga
        w3 = w + a32 * k2
        al, ga = split(th + a32 * w2, w3)
        k3 = al + force * ga
        w4 = w + (a41 * k1 + a42 * k2 + a43 * k3)
        al, ga = split(th + (a41 * w1 + a42 * w2 + a43 * w3), w4)
        k4 = al + force * ga
        w5 = w + (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4)
        al, ga = split(th + (a51 * w1 + a52 * w2 + a53 * w3 + a54 * w4), w5)
        k5 = al + force * ga
        w6 = w + (a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5)
        al, ga = split(th + (a62 * w2 + a63 * w3 + a64 * w4 + a65 * w5), w6)
        k6 = al + force * ga
        w7 = w + (a71 * k1 + a72 * k2 + a73 * k3 + a74 * k4 + a76 * k6)
        al, ga = split(th + (a71 * w1 + a72 * w2 + a73 * w3 + a74 * w4 + a76 * w6), w7)
        k7 = al + force * ga
        thn = th + (b1 * w1 + b3 * w3 + b4 * w4 + b5 * (w5 + w6) + b7 * w7)
        wn = w + (b1 * k1 + b3 * k3 + b4 * k4 + b5 * (k5 + k6) + b7 * k7)
        al, ga = split(thn, wn)
        return thn, wn, al, ga

    return rk6


def substeps_for(theta_dot: float, dt: float, max_angle: float = MAX_STEP_ANGLE) -> int:
    """Number of equal RK6 substeps for a step of ``dt`` [s] starting at ``theta_dot`` [rad/s].

    1 while |θ̇| dt ≤ ``max_angle`` [rad]; else the crank turns at most
    ``max_angle`` · min(1, (SUBSTEP_SPEED/|θ̇|)^¾) per substep. A deterministic function of the
    state (so stepping stays bit-for-bit reproducible).
    """
    speed = abs(theta_dot)
    if speed * dt <= max_angle:
        return 1
    angle = max_angle * min(1.0, (SUBSTEP_SPEED / speed) ** 0.75)
    return min(MAX_SUBSTEPS, math.ceil(speed * dt / angle))


def _check_step(dt: float, max_angle: float) -> None:
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r} s must be a positive finite number")
    if not (math.isfinite(max_angle) and max_angle > 0.0):
        raise ValueError(f"max_angle = {max_angle!r} rad must be a positive finite number")


def make_compiled_stepper(
    p: PlantParams, dt: float = 1e-3, max_angle: float = MAX_STEP_ANGLE
) -> _fastcore.Stepper:
    """The compiled step object of :func:`make_stepper` for one mechanism.

    Its ``step(θ, θ̇, F)`` is :func:`make_stepper`'s step; ``advance(θ, θ̇, F) -> (θ_new,
    θ̇_new, x_p, v_p, R_x, R_y)`` adds the piston state and rod load at the new state
    (:func:`slidercrank_model.rod_load.make_pin_state`) in the same call, and
    ``advance_sample(θ, θ̇, F, t)`` returns them as the :class:`Sample` at ``t``;
    ``sample(t, θ, θ̇, x_p, v_p, R_x, R_y, F)`` is ``Sample(...)`` (built without the frozen
    dataclass's ``__init__``); ``split(θ, θ̇)`` is :func:`make_split_acceleration`,
    ``pin_state(θ, θ̇, θ̈, F)`` is ``make_pin_state``. The constants are computed here exactly
    as the Python reference computes them.

    :raises NonFiniteStateError: from ``step``/``advance`` if the new state is not finite.
    """
    _check_step(dt, max_angle)
    mechanism = (
        float(p.r),
        float(p.l),
        float(p.I_r),
        float(p.rod_tilt_inertia),
        float(p.m_p),
        float(p.m_l),
        0.25 * p.m_l,  # q_l, as _make_split
        (p.m_r + p.m_l) * p.g * 0.5,  # grav, as _make_split
        float(p.k),
        float(p.c),
        0.5 * p.m_l * p.g,  # half_mlg, as rod_load.make_pin_state
    )
    # The compiled Sample constructor fills the slots and skips __init__: nothing may run there.
    assert not hasattr(Sample, "__post_init__")
    return _fastcore.Stepper(
        mechanism,
        float(dt),
        float(max_angle),
        SUBSTEP_SPEED,
        MAX_SUBSTEPS,
        NonFiniteStateError,
        Sample,
    )


def make_stepper(p: PlantParams, dt: float = 1e-3, max_angle: float = MAX_STEP_ANGLE) -> Stepper:
    """One fixed step of length ``dt`` [s] with the force held constant (zero-order hold).

    The compiled execution of :func:`make_reference_stepper` (bit-for-bit equal to it).

    Returns ``step(θ, θ̇, F) -> (θ_new, θ̇_new, θ̈_new)``.

    :raises NonFiniteStateError: from ``step`` if the new state is not finite.
    """
    step: Stepper = make_compiled_stepper(p, dt, max_angle).step
    return step


def make_reference_stepper(
    p: PlantParams, dt: float = 1e-3, max_angle: float = MAX_STEP_ANGLE
) -> Stepper:
    """The readable Python step, reference of the compiled :func:`make_stepper`.

    One fixed step of length ``dt`` [s] with the force held constant (zero-order hold).

    The step is one RK6 step, or :func:`substeps_for` equal RK6 substeps when the crank turns
    more than ``max_angle`` [rad] in ``dt`` (fast rotation); the force is the same throughout.

    Returns ``step(θ, θ̇, F) -> (θ_new, θ̇_new, θ̈_new)``; θ̈_new is evaluated at the new state
    with the same F (the acceleration at the end of the held interval, for the rod load).

    :raises NonFiniteStateError: from ``step`` if the new state is not finite.
    """
    _check_step(dt, max_angle)
    split = make_split_acceleration(p)
    h = float(dt)
    rk6 = _make_rk6(split, h)
    sub_rk6: dict[int, Callable[[float, float, float, float, float], tuple[float, ...]]] = {}
    isfinite = math.isfinite
    limit = max_angle / h  # |θ̇| [rad/s] up to which one step suffices
    # Cache of the last end-of-step evaluation: the next step starting there reuses it.
    cache = [math.nan, math.nan, 0.0, 0.0]

    def step(th: float, w: float, force: float) -> tuple[float, float, float]:
        try:
            if th == cache[0] and w == cache[1]:
                al, ga = cache[2], cache[3]
            else:
                al, ga = split(th, w)
            if -limit <= w <= limit:
                thn, wn, al, ga = rk6(th, w, al, ga, force)
            else:
                n = substeps_for(w, h, max_angle)
                sub = sub_rk6.get(n)
                if sub is None:
                    sub = sub_rk6[n] = _make_rk6(split, h / n)
                thn, wn = th, w
                for _ in range(n):
                    thn, wn, al, ga = sub(thn, wn, al, ga, force)
            if not (isfinite(thn) and isfinite(wn)):
                raise ValueError("non-finite result")
        except (ValueError, OverflowError) as exc:  # math.sin(inf), math.sqrt(nan) … raise
            raise NonFiniteStateError(
                f"state became non-finite ({exc}) stepping from theta={th!r} rad, "
                f"theta_dot={w!r} rad/s with force={force!r} N, dt={h!r} s"
            ) from exc
        cache[0], cache[1], cache[2], cache[3] = thn, wn, al, ga
        return thn, wn, al + force * ga

    return step


def make_batch_stepper(
    p: PlantParams, dt: float = 1e-3
) -> Callable[[FloatArray, FloatArray, FloatArray | float], tuple[FloatArray, FloatArray]]:
    """Vectorised RK6 step for many states of the same mechanism (sweeps).

    Returns ``step(θ, θ̇, F) -> (θ_new, θ̇_new)`` on numpy arrays (F broadcasts). The same
    split acceleration and RK6 stages as :func:`make_stepper` (one definition, on arrays) and its
    substep rule (the batch takes the substeps of its fastest member); results agree to the
    rounding of numpy's sin/cos against :mod:`math`'s, not bit for bit.

    :raises NonFiniteStateError: from ``step`` if any new state is not finite.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r} s must be a positive finite number")
    split = _make_split(p, np.sin, np.cos, np.sqrt)
    h = float(dt)
    rk6s: dict[int, Callable[[Any, Any, Any, Any, Any], tuple[Any, Any, Any, Any]]] = {}

    def step(
        th: FloatArray, w: FloatArray, force: FloatArray | float
    ) -> tuple[FloatArray, FloatArray]:
        th = np.asarray(th, dtype=np.float64)
        w = np.asarray(w, dtype=np.float64)
        # The whole batch takes the substeps its fastest member needs (see substeps_for).
        fastest = float(np.max(np.abs(w))) if w.size else 0.0
        n = substeps_for(fastest, h) if math.isfinite(fastest) else 1
        rk6 = rk6s.get(n)
        if rk6 is None:
            rk6 = rk6s[n] = _make_rk6(split, h / n)
        # Overflow is reported once, as NonFiniteStateError below, not as numpy warnings.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            al, ga = split(th, w)
            for _ in range(n):
                th, w, al, ga = rk6(th, w, al, ga, force)
        bad = ~(np.isfinite(th) & np.isfinite(w))
        if bad.any():
            idx = np.flatnonzero(bad)
            raise NonFiniteStateError(
                f"{idx.size} state(s) became non-finite, first indices {idx[:5].tolist()}"
            )
        return th, w

    return step
