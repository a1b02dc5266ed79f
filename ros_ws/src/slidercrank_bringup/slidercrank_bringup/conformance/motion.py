"""Judgements of the sensors' and the actuator's directions from the mechanism's own motion
(contract §2, §6; no rclpy): which way a known force pulse moves the piston, whether the four
joint values agree with each other in sign and rate, and whether the rod load behaves like the
force of a rod on the piston. They use the geometry (r, l) and the sign conventions only, never
the emulator's masses or spring, so that a real rig with its own inertia, friction and sensor
noise is judged by the same rules (the tolerances are in contract.yaml, docs/contract.md says
why).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from slidercrank_bringup.conformance.records import NS, Geometry, JointArrays, Verdict
from slidercrank_bringup.conformance.registry import BlockedError
from slidercrank_model import kinematics


def _towards(sign: float) -> str:
    return "towards TDC (+x)" if sign > 0 else "towards BDC (-x)"


def _slope(y: np.ndarray, x: np.ndarray) -> float:
    """Least-squares slope of y = b x through the origin."""
    den = float(np.dot(x, x))
    return float(np.dot(x, y) / den) if den > 0 else float("nan")


def _rate_before(t: np.ndarray, y: np.ndarray, i: int, n: int) -> float:
    """Slope of a line fitted to y over the ``n`` samples up to index ``i`` (0: too few)."""
    lo = max(0, i - n + 1)
    if i - lo < 2:
        return 0.0
    return float(np.polyfit(t[lo : i + 1] - t[i], y[lo : i + 1], 1)[0])


def pulse_response(
    a: JointArrays, force: float, before: int, last: int, geometry: Geometry, fit: int = 20
) -> dict[str, float]:
    """What one pulse did over the samples (before, last]: the piston's displacement and
    velocity change and the crank speed's change *beyond the free motion*, i.e. beyond what the
    velocity and acceleration at the start (a line fitted over the ``fit`` samples before it)
    would have given; and dx_p/dθ at the start (how the crank speed maps to the piston's)."""
    t_all = a.stamp_ns.astype(np.float64) / NS
    t = float(t_all[last] - t_all[before])
    acc = _rate_before(t_all, a.v_p, before, fit)
    alpha = _rate_before(t_all, a.theta_dot, before, fit)
    free_dx = a.v_p[before] * t + 0.5 * acc * t * t
    return {
        "force_n": force,
        "duration_s": t,
        "dx_m": float(a.x_p[last] - a.x_p[before] - free_dx),
        "dv_m_s": float(a.v_p[last] - a.v_p[before] - acc * t),
        "dtheta_dot_rad_s": float(a.theta_dot[last] - a.theta_dot[before] - alpha * t),
        "dx_dtheta_m": float(kinematics.dx_p_dtheta(a.theta[before], geometry)),
    }


def actuation_direction(
    responses: Sequence[dict[str, float]],
    min_displacement_m: float,
    r: float,
    max_duration_s: float = float("inf"),
) -> Verdict:
    """ACT-DIRECTION: each pulse moved the piston along its force (+F towards TDC), and the crank
    speed changed the way the kinematics (v_p = (dx_p/dθ) θ̇) say that motion turns the crank.

    A pulse under which the piston moved less than ``min_displacement_m`` judges nothing (a
    rig's friction may hold it), nor one held longer than ``max_duration_s`` (a suite late with
    its next answer: the spring may have turned the piston back); when no pulse is judged the
    clause is blocked, never passed.

    :raises BlockedError: no pulse moved the piston enough to judge.
    """
    problems: list[str] = []
    judged = []
    for p in responses:
        f, dx, dv = p["force_n"], p["dx_m"], p["dv_m_s"]
        if abs(dx) < min_displacement_m or p["duration_s"] > max_duration_s:
            continue
        judged.append(p)
        ms = p["duration_s"] * 1e3
        if np.sign(dx) != np.sign(f) or np.sign(dv) != np.sign(f):
            problems.append(
                f"{f:+g} N commanded ({_towards(f)}) for {ms:.0f} ms: the piston moved "
                f"{dx * 1e3:+.2f} mm beyond its free drift and v_p changed by {dv:+.3g} m/s, "
                f"{_towards(dx)} - the actuator pushes the wrong way (force sign flipped "
                "between the command and the drive?)"
            )
            continue
        slope = p["dx_dtheta_m"]
        if abs(slope) >= 0.2 * r:  # near a dead centre the crank speed says little
            moved = p["dtheta_dot_rad_s"] * slope  # the piston velocity change θ̇ implies
            if np.sign(moved) != np.sign(f):
                problems.append(
                    f"{f:+g} N: theta_dot changed by {p['dtheta_dot_rad_s']:+.3g} rad/s, which "
                    f"with dx_p/dtheta = {slope:+.3g} m/rad moves the piston {_towards(moved)}, "
                    f"against x_p's response {_towards(dx)} (theta / theta_dot counting the "
                    "wrong way: counter-clockwise is positive)"
                )
    values: dict[str, object] = {"pulses": list(responses), "min_displacement": min_displacement_m}
    if not judged:
        seen = ", ".join(
            f"{p['force_n']:+g} N: {p['dx_m'] * 1e3:+.3f} mm in {p['duration_s'] * 1e3:.0f} ms"
            for p in responses
        )
        raise BlockedError(
            f"no pulse moved the piston by {min_displacement_m * 1e3:g} mm or more beyond its "
            f"free drift within {max_duration_s * 1e3:.0f} ms ({seen or 'no pulse applied'}): "
            "too little motion to judge the direction (friction? a longer "
            "ACT-DIRECTION.pulse_s), or pulses held too long by a late suite"
        )
    if problems:
        return Verdict(False, "; ".join(problems), values)
    shown = ", ".join(
        f"{p['force_n']:+g} N -> {p['dx_m'] * 1e3:+.2f} mm, {p['dv_m_s']:+.3g} m/s" for p in judged
    )
    return Verdict(True, f"piston and crank moved along the force: {shown}", values)


def _differences(
    t: np.ndarray, pos: np.ndarray, vel: np.ndarray, span: int
) -> tuple[np.ndarray, np.ndarray]:
    """(finite-difference velocity over ``span`` samples, the measured velocity at its middle)."""
    fd = (pos[span:] - pos[:-span]) / (t[span:] - t[:-span])
    mid = 0.5 * (vel[span:] + vel[:-span])
    ok = np.isfinite(fd) & np.isfinite(mid)
    return fd[ok], mid[ok]


def encoder_consistency(
    a: JointArrays,
    geometry: Geometry,
    span_s: float,
    min_motion_rad: float,
    rate_rel: float,
) -> Verdict:
    """ENC-CONSISTENCY: θ, θ̇, x_p, v_p agree in sign and rate over the observed motion.

    dθ/dt (finite differences over ``span_s``) against θ̇ and dx_p/dt against v_p: the
    least-squares factor between them must be 1 within ``rate_rel`` (negative: one of the pair
    counts backwards); x_p against r cos θ + a − l (the kinematics): the factor must be
    positive (negative: the piston's position counts towards BDC). The reset service is not
    used, so a rig that refuses resets is judged too.

    :raises BlockedError: the crank moved less than ``min_motion_rad`` (nothing to compare).
    """
    t = a.stamp_ns.astype(np.float64) / NS
    if len(t) < 3:
        raise BlockedError(f"only {len(t)} samples of motion")
    motion = float(np.ptp(a.theta))
    values: dict[str, float] = {"theta_span_rad": motion, "samples": float(len(t))}
    if not motion >= min_motion_rad:
        raise BlockedError(
            f"the crank moved only {motion:.3g} rad over {len(t)} samples (need "
            f"{min_motion_rad:g}): too little motion to compare the encoders"
        )
    period = float(np.median(np.diff(t))) or 1e-3
    span = max(1, round(span_s / period))
    problems: list[str] = []
    pairs = (
        ("theta", "theta_dot", "rad/s", a.theta, a.theta_dot, "the crank encoder"),
        ("x_p", "v_p", "m/s", a.x_p, a.v_p, "the piston position"),
    )
    for pos_name, vel_name, unit, pos, vel, what in pairs:
        fd, mid = _differences(t, pos, vel, span)
        k = _slope(fd, mid)
        values[f"d{pos_name}_dt_over_{vel_name}"] = k
        if not np.isfinite(k):
            problems.append(f"{vel_name} is 0 throughout while {pos_name} changes")
        elif k < 0:
            problems.append(
                f"{pos_name} runs against {vel_name}: d{pos_name}/dt = {k:+.3g} x {vel_name} over "
                f"{len(fd)} samples ({what} counts backwards, or {vel_name}'s sign is flipped)"
            )
        elif abs(k - 1.0) > rate_rel:
            problems.append(
                f"d{pos_name}/dt = {k:.3g} x {vel_name} (want 1 +- {rate_rel:g}): {vel_name} is "
                f"not the rate of {pos_name} in {unit}"
            )
    geo = kinematics.x_p(a.theta, geometry)
    k_x = _slope(a.x_p - np.mean(a.x_p), geo - np.mean(geo))
    values["x_p_over_kinematics"] = k_x
    if k_x < 0:
        problems.append(
            f"x_p moves against r cos(theta) + a - l (factor {k_x:+.3g}): the piston position "
            "counts positive towards BDC, or theta runs the wrong way"
        )
    if problems:
        return Verdict(False, "; ".join(problems), values)
    return Verdict(
        True,
        f"over {motion:.3g} rad of motion: dtheta/dt = {values['dtheta_dt_over_theta_dot']:.3f} "
        f"theta_dot, dx_p/dt = {values['dx_p_dt_over_v_p']:.3f} v_p, x_p along the kinematics",
        values,
    )


def turning_points(x: np.ndarray, v: np.ndarray, min_excursion_m: float) -> list[int]:
    """Indices where v_p changes sign and x_p has come at least ``min_excursion_m`` from the
    previous turning point (sensor noise at rest makes no turning point)."""
    s = np.sign(v)
    idx = np.nonzero((s[1:] * s[:-1]) < 0)[0] + 1
    out: list[int] = []
    ref = float(x[0]) if len(x) else 0.0
    for i in idx:
        if abs(float(x[i]) - ref) >= min_excursion_m:
            out.append(int(i))
            ref = float(x[i])
    return out


def rod_load_sensor(
    a: JointArrays,
    rod_x: np.ndarray,
    geometry: Geometry,
    min_variation_n: float,
    min_excursion_m: float,
    min_accel_m_s2: float,
    min_turning_points: int,
    agree_fraction: float,
) -> Verdict:
    """ROD-LOAD-SENSOR: the rod load varies with the motion and, at the piston's oscillation ends
    (turning points away from the dead centres), opposes the piston's acceleration.

    Why that sign: at a turning point v_p = 0, so θ̇ = 0, and the piston is dragging the crank
    and rod into motion; their inertia pushes back on it through the rod, so the force of the
    rod ON the piston (the contract's rod load) points against the piston's acceleration. A
    load cell read with the opposite sign, or one that reads the rod's force on the crank, fails;
    a constant or zero signal fails for not varying.

    :raises BlockedError: the piston did not move, or made too few turning points.
    """
    ok = np.isfinite(rod_x)
    x_span = float(np.ptp(a.x_p)) if len(a.x_p) else 0.0
    if x_span < 2 * min_excursion_m or np.count_nonzero(ok) < 10:
        raise BlockedError(
            f"the piston moved {x_span * 1e3:.3g} mm over {int(np.count_nonzero(ok))} samples "
            "with a rod load: too little motion to judge the load cell"
        )
    spread = float(np.std(rod_x[ok]))
    values: dict[str, object] = {"rod_load_x_std_n": spread, "x_p_span_m": x_span}
    if spread < min_variation_n:
        return Verdict(
            False,
            f"rod load x constant at {float(np.mean(rod_x[ok])):.3g} N (std {spread:.2g} N < "
            f"{min_variation_n:g} N) while the piston moved {x_span * 1e3:.2f} mm: a dead or "
            "unconnected load cell",
            values,
        )
    t = a.stamp_ns.astype(np.float64) / NS
    half = 5
    judged, against = 0, 0
    worst = ""
    for i in turning_points(a.x_p, a.v_p, min_excursion_m):
        lo, hi = max(0, i - half), min(len(t), i + half + 1)
        if hi - lo < 3 or not np.all(ok[lo:hi]):
            continue
        if abs(float(kinematics.dx_p_dtheta(a.theta[i], geometry))) < 0.5 * geometry.r:
            continue  # a dead centre: the rod there provides the reversal, no sign to ask
        acc = float(np.polyfit(t[lo:hi] - t[i], a.v_p[lo:hi], 1)[0])
        if abs(acc) < min_accel_m_s2:
            continue
        load = float(np.mean(rod_x[lo:hi]))
        judged += 1
        if np.sign(load) == -np.sign(acc):
            against += 1
        elif not worst:
            worst = f"rod load x {load:+.3g} N with the piston accelerating {acc:+.3g} m/s^2"
    values.update(turning_points=judged, against_acceleration=against)
    if judged < min_turning_points:
        raise BlockedError(
            f"only {judged} oscillation turning points with |a_p| >= {min_accel_m_s2:g} m/s^2 "
            f"(need {min_turning_points}): the load cell's sign cannot be judged"
        )
    if against < agree_fraction * judged:
        return Verdict(
            False,
            f"at {judged - against} of {judged} oscillation turning points the rod load pointed "
            f"along the piston's acceleration (e.g. {worst}): the force of the rod ON the piston "
            "holds the piston back there - the load cell's sign is flipped (compression read as "
            "tension)",
            values,
        )
    return Verdict(
        True,
        f"varies (std {spread:.3g} N); against the piston's acceleration at {against} of "
        f"{judged} oscillation turning points",
        values,
    )
