#!/usr/bin/env python3
"""Benchmark of the plant's physics core against scipy and MuJoCo on one free-oscillation problem.

The problem: the Table 1 mechanism released at rest at θ0 (default 10°, close to TDC, the
hardest case), C = 0, F = 0, for 60 s. Every peer reports

* speed: steps per wall second and simulated seconds per wall second,
* accuracy: the relative error of the measured oscillation frequency against the Eq. 5
  quadrature (:func:`slidercrank_model.oscillation.oscillation_period`) and the largest relative
  drift of the energy T + V (Eq. 1) over the run.

Peers: the project core (``PlantCore`` with samples and rod load, the bare compiled RK6 stepper
and its Python reference), scipy's ``solve_ivp`` DOP853 at tight tolerances, MuJoCo as a
multibody model of the same mechanism (crank hinge, rod hinge, piston slider, loop closed by a
``connect`` equality, the spring-damper as the slider's joint stiffness/damping) at fixed steps,
and batched variants (numpy batch stepper vs ``mujoco.rollout`` over many release angles).

MuJoCo is a benchmark-only dependency (PyPI ``mujoco``); without it the MuJoCo rows are skipped
with a message. Figures only: no assertion, nothing here is a test. Run from the repository::

    .venv/bin/python scripts/bench_plant.py            # or --quick for a short smoke run
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np

try:
    import slidercrank_model  # noqa: F401
except ImportError:  # not installed into this interpreter: use the source tree
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros_ws/src/slidercrank_model"))

from slidercrank_interface.cli_args import ArgumentParser, number
from slidercrank_model import dynamics as dyn
from slidercrank_model import kinematics as kin
from slidercrank_model import oscillation as osc
from slidercrank_model.integrator import (
    MAX_STEP_ANGLE,
    make_batch_stepper,
    make_reference_stepper,
    make_stepper,
)
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore


@dataclass(frozen=True)
class Result:
    """One benchmark row."""

    name: str
    dt: float  # fixed step [s]; nan for adaptive
    steps: int  # integration steps taken (per mechanism)
    wall: float  # wall time of the integration [s]
    duration: float  # simulated time per mechanism [s]
    freq_error: float  # max |f - f_Eq5| / f_Eq5 over the mechanisms
    energy_error: float  # max |E - E0| / E0 over the run and the mechanisms
    batch: int = 1  # mechanisms integrated together
    note: str = ""

    @property
    def steps_per_s(self) -> float:
        return self.steps * self.batch / self.wall

    @property
    def sim_per_wall(self) -> float:
        return self.duration * self.batch / self.wall


@dataclass(frozen=True)
class Problem:
    """The shared free-oscillation problem."""

    params: PlantParams
    theta0: float
    duration: float

    @property
    def period(self) -> float:
        return osc.oscillation_period(self.params, self.theta0)

    @property
    def direction(self) -> int:
        """θ̇ sign change to time: the release is a turning point, count the opposite ones."""
        lo, _, _ = osc.turning_angles(self.params, self.theta0)
        return -1 if self.theta0 == lo else 1


def _errors(
    problem: Problem,
    t: np.ndarray,
    theta: np.ndarray,
    theta_dot: np.ndarray,
    theta_ddot: np.ndarray | None = None,
) -> tuple[float, float]:
    """(relative frequency error vs Eq. 5, max relative energy drift) of one trajectory."""
    p = problem.params
    if theta_ddot is None:
        theta_ddot = np.asarray(dyn.acceleration(theta, theta_dot, 0.0, p))
    times = osc.turning_times(t, theta_dot, theta_ddot, direction=problem.direction)
    freq_error = abs(osc.mean_period(times) / problem.period - 1.0)
    e0 = float(dyn.energy(problem.theta0, 0.0, p))
    energy = dyn.energy(theta, theta_dot, p)
    return freq_error, float(np.max(np.abs(energy - e0)) / abs(e0))


# ---- the project core --------------------------------------------------------------------------


def bench_core(problem: Problem, dt: float = 1e-3) -> Result:
    """``PlantCore.step`` in a plain loop: integration, rod load and a Sample every step."""
    n = round(problem.duration / dt)
    plant = PlantCore(problem.params, problem.theta0, dt=dt)
    theta, theta_dot = np.empty(n + 1), np.empty(n + 1)
    theta[0], theta_dot[0] = problem.theta0, 0.0
    step = plant.step
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        s = step(0.0)
        theta[i] = s.theta
        theta_dot[i] = s.theta_dot
    wall = time.perf_counter() - t0
    t = np.arange(n + 1) * dt
    fe, ee = _errors(problem, t, theta, theta_dot)
    return Result(
        "core PlantCore.step (RK6)",
        dt,
        n,
        wall,
        problem.duration,
        fe,
        ee,
        note="sample + rod load every step",
    )


def bench_core_stepper(
    problem: Problem, dt: float = 1e-3, max_angle: float = MAX_STEP_ANGLE, reference: bool = False
) -> Result:
    """The bare RK6 stepper (compiled, what PlantCore calls), no Sample construction.

    ``max_angle`` large turns the substeps off (a plain fixed-step RK6 for the dt sweep);
    ``reference`` steps the readable Python the compiled step equals bit for bit.
    """
    n = round(problem.duration / dt)
    make = make_reference_stepper if reference else make_stepper
    step = make(problem.params, dt, max_angle)
    theta, theta_dot = np.empty(n + 1), np.empty(n + 1)
    th, w = problem.theta0, 0.0
    theta[0], theta_dot[0] = th, w
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        th, w, _ = step(th, w, 0.0)
        theta[i] = th
        theta_dot[i] = w
    wall = time.perf_counter() - t0
    fe, ee = _errors(problem, np.arange(n + 1) * dt, theta, theta_dot)
    note = "" if max_angle == MAX_STEP_ANGLE else "substeps off"
    name = "core RK6 stepper, Python reference" if reference else "core RK6 stepper (C)"
    return Result(name, dt, n, wall, problem.duration, fe, ee, note=note)


def batch_angles(p: PlantParams, count: int) -> np.ndarray:
    """``count`` release angles in 10°…170°, keeping 2° away from the rest angle."""
    rest = osc.rest_angle(p)
    angles = np.radians(np.linspace(10.0, 170.0, count + count // 10 + 2))
    return angles[np.abs(angles - rest) > math.radians(2.0)][:count]


def _batch_errors(
    p: PlantParams, angles: np.ndarray, t: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray
) -> tuple[float, float]:
    fe = ee = 0.0
    for j, th0 in enumerate(angles):
        f, e = _errors(Problem(p, float(th0), t[-1]), t, theta[:, j], theta_dot[:, j])
        fe, ee = max(fe, f), max(ee, e)
    return fe, ee


def bench_core_batch(p: PlantParams, angles: np.ndarray, duration: float, dt: float) -> Result:
    """numpy batch stepper over many release angles at once."""
    n = round(duration / dt)
    step = make_batch_stepper(p, dt)
    theta, theta_dot = np.empty((n + 1, angles.size)), np.empty((n + 1, angles.size))
    th, w = angles.astype(float).copy(), np.zeros(angles.size)
    theta[0], theta_dot[0] = th, w
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        th, w = step(th, w, 0.0)
        theta[i], theta_dot[i] = th, w
    wall = time.perf_counter() - t0
    fe, ee = _batch_errors(p, angles, np.arange(n + 1) * dt, theta, theta_dot)
    return Result("core batch RK6 (numpy)", dt, n, wall, duration, fe, ee, batch=angles.size)


# ---- scipy ---------------------------------------------------------------------------------------


def bench_scipy(problem: Problem, rtol: float = 1e-12, atol: float = 1e-12) -> Result:
    """scipy ``solve_ivp`` DOP853 (adaptive), turning points by its event location."""
    from scipy.integrate import solve_ivp

    p = problem.params

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        return [y[1], float(dyn.acceleration(y[0], y[1], 0.0, p))]

    def turning(_t: float, y: np.ndarray) -> float:
        return y[1]

    turning.direction = problem.direction  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    sol = solve_ivp(
        rhs,
        (0.0, problem.duration),
        [problem.theta0, 0.0],
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=turning,
        dense_output=False,
    )
    wall = time.perf_counter() - t0
    times = sol.t_events[0]
    times = times[times > 0.0]
    fe = abs(osc.mean_period(times) / problem.period - 1.0)
    e0 = float(dyn.energy(problem.theta0, 0.0, p))
    ee = float(np.max(np.abs(dyn.energy(sol.y[0], sol.y[1], p) - e0)) / abs(e0))
    steps = sol.t.size - 1
    return Result(
        f"scipy solve_ivp DOP853 rtol={rtol:g}",
        math.nan,
        steps,
        wall,
        problem.duration,
        fe,
        ee,
        note=f"adaptive, {sol.nfev} evaluations",
    )


# ---- MuJoCo --------------------------------------------------------------------------------------


def mujoco_xml(p: PlantParams, dt: float, integrator: str, solref: str, solimp: str) -> str:
    """MJCF of the mechanism: the same masses and inertias (rod per the inertia convention).

    Bodies in the x-y plane, gravity along −y (the paper's Eq. 1). Crank: hinge at the pivot,
    centre of mass at r/2, centroidal inertia I_r − m_r (r/2)² (Table 1's I_r is about the
    pivot). Rod: hinge at the crank pin, centre of mass at l/2, centroidal inertia as the
    selected convention has it. Piston: slide along x, spring −k x_p (springref at x_p = 0)
    and damper −C v_p as joint stiffness and damping. The loop is closed by a connect equality
    between the rod's end and the piston.
    """
    i_crank = p.I_r - p.m_r * (0.5 * p.r) ** 2
    i_rod = p.rod_tilt_inertia
    return f"""<mujoco model="slider_crank">
  <compiler angle="radian"/>
  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 {-p.g!r} 0"
          solver="Newton" iterations="50" tolerance="1e-12">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="crank">
      <joint name="crank" type="hinge" axis="0 0 1"/>
      <inertial pos="{0.5 * p.r!r} 0 0" mass="{p.m_r!r}"
                diaginertia="{i_crank!r} {i_crank!r} {i_crank!r}"/>
      <body name="rod" pos="{p.r!r} 0 0">
        <joint name="crank_pin" type="hinge" axis="0 0 1"/>
        <inertial pos="{0.5 * p.l!r} 0 0" mass="{p.m_l!r}"
                  diaginertia="{i_rod!r} {i_rod!r} {i_rod!r}"/>
      </body>
    </body>
    <body name="piston" pos="{p.r + p.l!r} 0 0">
      <joint name="slider" type="slide" axis="1 0 0" stiffness="{p.k!r}" springref="{-p.r!r}"
             damping="{p.c!r}"/>
      <inertial pos="0 0 0" mass="{p.m_p!r}" diaginertia="1e-6 1e-6 1e-6"/>
    </body>
  </worldbody>
  <equality>
    <connect body1="rod" body2="piston" anchor="{p.l!r} 0 0" solref="{solref}" solimp="{solimp}"/>
  </equality>
</mujoco>
"""


@dataclass(frozen=True)
class MujocoSetup:
    integrator: str
    dt: float
    solimp: str = "0.9999 0.9999 0.001"

    @property
    def solref(self) -> str:
        # 2·dt is MuJoCo's recommended stiffest time constant for a stable constraint.
        return f"{2.0 * self.dt!r} 1"


def _mujoco_initial_state(mujoco: Any, m: Any, d: Any, p: PlantParams, theta0: float) -> np.ndarray:
    """Full physics state of the model at rest at ``theta0``, the loop closed exactly."""
    phi = float(kin.phi(theta0, p))
    d.qpos[:] = [theta0, -phi - theta0, float(kin.piston_pin(theta0, p)) - p.r - p.l]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    return state


def bench_mujoco(problem: Problem, setup: MujocoSetup, mode: str = "rollout") -> Result:
    """MuJoCo fixed step: ``mode='loop'`` (mj_step from Python) or ``'rollout'`` (in C)."""
    import mujoco

    p = problem.params
    m = mujoco.MjModel.from_xml_string(
        mujoco_xml(p, setup.dt, setup.integrator, setup.solref, setup.solimp)
    )
    d = mujoco.MjData(m)
    n = round(problem.duration / setup.dt)
    state0 = _mujoco_initial_state(mujoco, m, d, p, problem.theta0)
    if mode == "rollout":
        from mujoco import rollout

        t0 = time.perf_counter()
        states, _ = rollout.rollout(m, d, state0[None, :], nstep=n)
        wall = time.perf_counter() - t0
        states = states[0]
        t, theta, theta_dot = states[:, 0], states[:, 1], states[:, 1 + m.nq]
    else:
        theta, theta_dot = np.empty(n), np.empty(n)
        qpos, qvel, step = d.qpos, d.qvel, mujoco.mj_step
        t0 = time.perf_counter()
        for i in range(n):
            step(m, d)
            theta[i] = qpos[0]
            theta_dot[i] = qvel[0]
        wall = time.perf_counter() - t0
        t = (np.arange(n) + 1) * setup.dt
    t = np.concatenate(([0.0], t))
    theta = np.concatenate(([problem.theta0], theta))
    theta_dot = np.concatenate(([0.0], theta_dot))
    if not np.all(np.isfinite(theta_dot)):
        return Result(
            f"MuJoCo {setup.integrator} {mode}",
            setup.dt,
            n,
            wall,
            problem.duration,
            math.inf,
            math.inf,
            note="unstable",
        )
    # MuJoCo's own qacc is not stored per step: differentiate the sampled θ̇ instead.
    fe, ee = _errors(problem, t, theta, theta_dot, np.gradient(theta_dot, t))
    return Result(
        f"MuJoCo {setup.integrator} {mode}",
        setup.dt,
        n,
        wall,
        problem.duration,
        fe,
        ee,
        note=f"solref {setup.solref}, solimp {setup.solimp}",
    )


def bench_mujoco_batch(
    p: PlantParams, angles: np.ndarray, duration: float, setup: MujocoSetup
) -> Result:
    """``mujoco.rollout`` over many release angles, one thread."""
    import mujoco
    from mujoco import rollout

    m = mujoco.MjModel.from_xml_string(
        mujoco_xml(p, setup.dt, setup.integrator, setup.solref, setup.solimp)
    )
    d = mujoco.MjData(m)
    n = round(duration / setup.dt)
    states0 = np.stack([_mujoco_initial_state(mujoco, m, d, p, float(a)) for a in angles])
    t0 = time.perf_counter()
    states, _ = rollout.rollout(m, d, states0, nstep=n)
    wall = time.perf_counter() - t0
    t = np.concatenate(([0.0], states[0, :, 0]))
    theta = np.concatenate((angles[None, :], states[:, :, 1].T))
    theta_dot = np.concatenate((np.zeros((1, angles.size)), states[:, :, 1 + m.nq].T))
    fe, ee = _batch_errors(p, angles, t, theta, theta_dot)
    return Result(
        f"MuJoCo {setup.integrator} rollout batch",
        setup.dt,
        n,
        wall,
        duration,
        fe,
        ee,
        batch=angles.size,
        note=f"solref {setup.solref}, 1 thread",
    )


# ---- report --------------------------------------------------------------------------------------


def print_table(title: str, rows: Sequence[Result]) -> None:
    """One table of results."""
    print(f"\n{title}")
    head = (
        f"{'peer':38s} {'dt [ms]':>8s} {'batch':>5s} {'steps/s':>10s} {'sim s/wall s':>12s} "
        f"{'freq err':>9s} {'energy err':>10s}  note"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        dt = "adapt." if math.isnan(r.dt) else f"{r.dt * 1e3:g}"
        print(
            f"{r.name:38s} {dt:>8s} {r.batch:5d} {r.steps_per_s:10.3g} {r.sim_per_wall:12.3g} "
            f"{r.freq_error:9.1e} {r.energy_error:10.1e}  {r.note}"
        )


def _try(fn: Callable[[], Result], rows: list[Result]) -> None:
    try:
        rows.append(fn())
    except Exception as exc:  # a peer failing must not hide the others' figures
        print(f"  [skipped] {fn.__name__ if hasattr(fn, '__name__') else fn}: {exc}")


def offline_benchmarks(args: argparse.Namespace) -> list[Result]:
    """The offline part: core, scipy and MuJoCo on the same problem; returns all rows."""
    p = PlantParams(c=0.0, inertia_convention=args.convention)
    problem = Problem(p, math.radians(args.theta0_deg), args.duration)
    print(
        f"problem: Table 1 ({args.convention} inertia convention), C = 0, F = 0, g = {p.g} m/s^2, "
        f"released at rest at {args.theta0_deg:g} deg for {args.duration:g} s; "
        f"Eq. 5 frequency {1.0 / problem.period:.9f} Hz"
    )
    rows: list[Result] = []
    _try(lambda: bench_core(problem), rows)
    _try(lambda: bench_core_stepper(problem), rows)
    _try(lambda: bench_core_stepper(problem, reference=True), rows)
    for dt in args.core_dt_sweep:
        _try(lambda dt=dt: bench_core_stepper(problem, dt, max_angle=10.0), rows)
    _try(lambda: bench_scipy(problem), rows)
    try:
        import mujoco

        print(f"mujoco {mujoco.__version__}")
        have_mujoco = True
    except ImportError as exc:
        print(f"MuJoCo not importable ({exc}): MuJoCo rows skipped (pip install mujoco)")
        have_mujoco = False
    if have_mujoco:
        for integrator, dt in args.mujoco_setups:
            setup = MujocoSetup(integrator, dt)
            _try(lambda s=setup: bench_mujoco(problem, s, "rollout"), rows)
        _try(lambda: bench_mujoco(problem, MujocoSetup("RK4", 1e-3), "loop"), rows)
        _try(lambda: bench_mujoco(problem, MujocoSetup("Euler", 1e-3), "loop"), rows)
    print_table(f"single mechanism, {args.duration:g} s free oscillation", rows)

    angles = batch_angles(p, args.batch)
    batch_rows: list[Result] = []
    _try(lambda: bench_core_batch(p, angles, args.batch_duration, 1e-3), batch_rows)
    if have_mujoco:
        _try(
            lambda: bench_mujoco_batch(p, angles, args.batch_duration, MujocoSetup("RK4", 1e-3)),
            batch_rows,
        )
    print_table(
        f"batch: {angles.size} release angles 10..170 deg, {args.batch_duration:g} s each",
        batch_rows,
    )
    return rows + batch_rows


def _setups(text: str) -> list[tuple[str, float]]:
    out = []
    for item in text.split(","):
        name, sep, dt = item.partition(":")
        try:
            step = float(dt)
        except ValueError:
            step = math.nan
        if not (sep and name and math.isfinite(step) and step > 0):
            raise argparse.ArgumentTypeError(
                f"{item!r} is not allowed: expected INTEGRATOR:DT_MS with DT_MS > 0"
            )
        out.append((name, step * 1e-3))
    return out


def _dt_list(text: str) -> list[float]:
    parse = number(0.0, 1.0e3, min_inclusive=False, unit="ms")
    return [parse(x) * 1e-3 for x in text.split(",") if x.strip()]


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Command line of the benchmark."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--theta0-deg",
        type=number(-1.0e6, 1.0e6, unit="deg"),
        default=10.0,
        help="release angle [deg]",
    )
    ap.add_argument(
        "--duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=60.0,
        help="simulated time [s]",
    )
    ap.add_argument("--convention", choices=("paper", "consistent"), default="paper")
    ap.add_argument(
        "--core-dt-sweep",
        type=_dt_list,
        default=[2e-3, 4e-3],
        help="extra core steps [ms], comma separated",
    )
    ap.add_argument(
        "--mujoco-setups",
        type=_setups,
        default=_setups("Euler:1,Euler:0.1,RK4:1,RK4:0.5,RK4:0.25,implicitfast:1"),
        help="MuJoCo integrator:dt_ms pairs, comma separated",
    )
    ap.add_argument(
        "--batch",
        type=number(1, 100000, integer=True),
        default=100,
        help="mechanisms in the batch runs",
    )
    ap.add_argument(
        "--batch-duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=5.0,
        help="batch simulated time [s]",
    )
    ap.add_argument("--quick", action="store_true", help="short smoke run (5 s, few setups)")
    ap.add_argument("--no-graph", action="store_true", help="skip the plant-node runs")
    ap.add_argument(
        "--realtime-seconds",
        type=number(0.0, 1.0e6, unit="s"),
        default=60.0,
        help="realtime plant-node run [s]",
    )
    ap.add_argument(
        "--lockstep-seconds",
        type=number(0.0, 1.0e6, unit="s"),
        default=20.0,
        help="lockstep plant-node run, mechanism time [s]",
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.duration, args.batch, args.batch_duration = 5.0, 20, 1.0
        args.realtime_seconds, args.lockstep_seconds = 5.0, 5.0
        args.core_dt_sweep, args.mujoco_setups = [], _setups("Euler:1,RK4:1")
    return args


def graph_run(clock: str, seconds: float) -> dict[str, float]:
    """Plant + controller as processes (the graph file's), ``seconds`` of mechanism time.

    The figures come from the plant's own PlantStatus windows (publish times on the plant's
    clock, 100 samples each): the achieved rate over the whole run, jitter p50 as the median of
    the window medians, p99 as the largest window p99 (an upper bound of the run's p99), max as
    the largest; deadline misses and command latency likewise.
    """
    import os
    import tempfile

    import rclpy
    from rclpy.node import Node

    from slidercrank_bringup.graph import Graph, load_graph
    from slidercrank_interface import contract_qos as itf
    from slidercrank_interface.ros_env import isolated_env
    from slidercrank_msgs.msg import PlantStatus

    env = isolated_env()
    os.environ.update(env)
    specs = load_graph()
    specs["plant"].parameters.update(clock_mode=clock, wait_for_subscribers=1)
    rclpy.init()
    node = Node("bench_probe", namespace=itf.DEFAULT_NAMESPACE)
    status: list[PlantStatus] = []
    node.create_subscription(PlantStatus, itf.TOPIC_PLANT_STATUS, status.append, itf.STATUS_QOS)
    graph = Graph(env, Path(tempfile.mkdtemp(prefix="bench-graph-")))
    try:
        graph.start(specs["controller"])
        graph.start(specs["plant"])
        wall0 = None
        while True:
            rclpy.spin_once(node, timeout_sec=0.05)
            if graph.failed() is not None:
                raise RuntimeError(f"{graph.failed().spec.key} died:\n{graph.failed().tail()}")
            if status and wall0 is None:
                wall0, n0 = time.monotonic(), status[-1].samples_published
            if status and status[-1].samples_published / status[-1].nominal_rate >= seconds:
                break
        wall = time.monotonic() - wall0
        last = status[-1]
        sim = (last.samples_published - n0) / last.nominal_rate
    finally:
        graph.stop(("plant", "controller"))
        node.destroy_node()
        rclpy.try_shutdown()
    windows = status[1:]  # the first window holds the start-up
    return {
        "mechanism_s": sim,
        "wall_s": wall,
        "sim_per_wall": sim / wall,
        "achieved_rate_hz": (last.samples_published - n0) / wall,
        "jitter_p50_ms": 1e3 * float(np.median([w.period_jitter_p50 for w in windows])),
        "jitter_p99_ms": 1e3 * max(w.period_jitter_p99 for w in windows),
        "jitter_max_ms": 1e3 * max(w.period_jitter_max for w in windows),
        "deadline_misses": float(last.deadline_misses),
        "latency_p50_ms": 1e3 * float(np.median([w.command_latency_p50 for w in windows])),
        "latency_p99_ms": 1e3 * max(w.command_latency_p99 for w in windows),
        "command_timeouts": float(last.command_timeouts),
    }


def graph_benchmarks(args: argparse.Namespace) -> None:
    """Realtime and lockstep runs of the plant node with the controller; print both."""
    rt = graph_run("realtime", args.realtime_seconds)
    print(f"\n## Plant node, realtime, {rt['mechanism_s']:.0f} s with the controller")
    print(
        f"achieved rate {rt['achieved_rate_hz']:.2f} Hz; deadline misses "
        f"{rt['deadline_misses']:.0f}; period jitter p50 {rt['jitter_p50_ms']:.3f} ms, "
        f"p99 <= {rt['jitter_p99_ms']:.3f} ms, max {rt['jitter_max_ms']:.3f} ms; "
        f"sample->command latency p50 {rt['latency_p50_ms']:.3f} ms, "
        f"p99 <= {rt['latency_p99_ms']:.3f} ms; watchdog trips {rt['command_timeouts']:.0f}"
    )
    ls = graph_run("lockstep", args.lockstep_seconds)
    print(f"\n## Plant node, lockstep, {ls['mechanism_s']:.0f} s with the controller")
    print(
        f"{ls['sim_per_wall']:.2f} simulated s per wall s ({ls['achieved_rate_hz']:.0f} "
        f"samples/s); round-trip latency p50 {ls['latency_p50_ms']:.3f} ms"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the offline benchmarks (and, unless --no-graph, the node ones) and print them."""
    args = parse_args(argv)
    offline_benchmarks(args)
    if not args.no_graph:
        graph_benchmarks(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
