"""The paper's figures as PNG files (matplotlib, Agg backend), with the paper's axes and units.

Model figures (no run needed):

* Fig. 2 — crank angle θ(t) of the free, damped mechanism (F_act = 0) released at rest from
  several angles θ_0, from :class:`slidercrank_model.plant.PlantCore` (Eq. 2);
* Fig. 3 — free-oscillation frequency against the release angle θ_0 from Eq. 5, with gravity
  and with g = 0 (:func:`slidercrank_model.oscillation.oscillation_frequency`).

Run figures (from a :class:`~slidercrank_analysis.analysis.RunData` and its
:class:`~slidercrank_analysis.analysis.Analysis`, i.e. from a bag):

* Fig. 6b — piston position at the turning points growing towards BDC/TDC (∓r);
* Fig. 7 — rod load (piston-pin joint) against time;
* Fig. 8 — actuator force against time;
* Fig. 10 — operating frequency against time;
* Fig. 11 — equivalent crank mass (Eq. 7) against time.

Sweep figure: Fig. 9 — steady rod load against operating frequency, from the rows of the
open-loop sweep (``scripts/sweep_open_loop.py`` writes them to ``sweep.json``).

Every function writes one PNG and returns its path.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never a display (must precede pyplot)
import matplotlib.pyplot as plt
import numpy as np

from slidercrank_analysis.analysis import Analysis, RunData
from slidercrank_model import oscillation
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

#: Release angles of Fig. 2 [°] (the paper does not list its own; these span both sides of the
#: ≈ 85° rest angle, from near TDC to near BDC).
FIG2_RELEASE_DEG: tuple[float, ...] = (10.0, 40.0, 130.0, 170.0)
DPI = 120
_SIZE = (8.0, 4.5)

#: File names of the figures, by key.
FILE_NAMES: dict[str, str] = {
    "fig2": "fig02_free_response.png",
    "fig3": "fig03_frequency_vs_release_angle.png",
    "fig6b": "fig06b_amplitude_growth.png",
    "fig7": "fig07_rod_load.png",
    "fig8": "fig08_actuator_force.png",
    "fig9": "fig09_rod_load_vs_frequency.png",
    "fig10": "fig10_operating_frequency.png",
    "fig11": "fig11_equivalent_crank_mass.png",
}


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _rotation_line(ax: Any, an: Analysis) -> None:
    if an.onset.reached:
        ax.axvline(
            an.onset.t_confirmed,
            color="tab:red",
            ls=":",
            lw=1.2,
            label=f"rotation ({an.onset.t_confirmed:.2f} s)",
        )


# ---- model figures ---------------------------------------------------------------------------


def fig2_free_response(
    path: Path,
    params: PlantParams | None = None,
    release_deg: Sequence[float] = FIG2_RELEASE_DEG,
    duration: float = 5.0,
    dt: float = 1e-3,
) -> Path:
    """Fig. 2: θ(t) [°] of the unforced mechanism released at rest from each θ_0 [°].

    The plant core integrates Eq. 2 with the damper (C of Table 1) and gravity, F_act = 0; the
    oscillation dies out at the resting angle (≈ 85°), with the lower frequency of the larger
    amplitudes (non-isochronous).
    """
    p = params or PlantParams()
    fig, ax = plt.subplots(figsize=_SIZE)
    steps = round(duration / dt)
    t = np.arange(steps + 1) * dt
    for th0 in release_deg:
        plant = PlantCore(p, math.radians(th0), dt=dt)
        theta = np.empty(steps + 1)
        theta[0] = plant.theta
        for k in range(1, steps + 1):
            theta[k] = plant.step(0.0).theta
        ax.plot(t, np.degrees(theta), lw=1.0, label=f"θ0 = {th0:g}°")
    rest = math.degrees(oscillation.rest_angle(p))
    ax.axhline(rest, color="grey", ls="--", lw=0.8, label=f"rest {rest:.1f}°")
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Crank angle θ [°]")
    ax.set_title("Fig. 2: free response, no actuation (Eq. 2)")
    ax.set_xlim(0.0, duration)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    return _save(fig, path)


def release_frequencies(
    params: PlantParams, release_deg: Sequence[float] | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 5 frequency [Hz] at each release angle [°], with gravity and with g = 0.

    NaN where the mechanism released there would not oscillate (at the rest angle itself, or
    beyond the potential barrier).
    """
    no_g = dataclasses.replace(params, g=0.0)
    out = np.full((2, len(release_deg)), np.nan)
    for row, p in enumerate((params, no_g)):
        for i, th in enumerate(release_deg):
            # No oscillation from there: left out of the curve (NaN).
            with contextlib.suppress(ValueError):
                out[row, i] = oscillation.oscillation_frequency(p, math.radians(th))
    return out[0], out[1]


def fig3_frequency_vs_release(
    path: Path,
    params: PlantParams | None = None,
    release_deg: Sequence[float] | None = None,
) -> Path:
    """Fig. 3: free-oscillation frequency [Hz] vs release angle θ_0 [°] (Eq. 5), g and g = 0."""
    p = params or PlantParams()
    if release_deg is None:
        # Finer near the dead centres, where gravity bends the curve (the paper's peaks).
        grid = (
            np.arange(0.25, 6.0, 0.25),
            np.arange(6.0, 175.0, 1.0),
            np.arange(175.0, 180.0, 0.25),
        )
        th = np.concatenate(grid)
    else:
        th = np.asarray(release_deg, dtype=float)
    f_g, f_0 = release_frequencies(p, th)
    fig, ax = plt.subplots(figsize=_SIZE)
    ax.plot(th, f_g, "-", color="tab:blue", label=f"g = {p.g:g} m/s²")
    ax.plot(th, f_0, "-", color="tab:orange", label="g = 0 m/s²")
    rest = math.degrees(oscillation.rest_angle(p))
    ax.axvline(rest, color="grey", ls="--", lw=0.8, label=f"rest angle {rest:.1f}°")
    ax.axhline(
        oscillation.eq6_frequency(p),
        color="grey",
        ls=":",
        lw=0.8,
        label=f"Eq. 6: {oscillation.eq6_frequency(p):.2f} Hz",
    )
    ax.set_xlabel("Release angle θ0 [°]")
    ax.set_ylabel("Oscillating frequency [Hz]")
    ax.set_title("Fig. 3: oscillating frequency vs release angle (Eq. 5)")
    ax.set_xlim(0.0, 180.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


# ---- run figures -----------------------------------------------------------------------------


def fig6b_amplitude_growth(path: Path, run: RunData, an: Analysis) -> Path:
    """Fig. 6b: x_p [mm] with the turning points growing to the dead centres ∓r."""
    s, a = run.samples, an.amplitude
    fig, ax = plt.subplots(figsize=_SIZE)
    ax.plot(s.t, s.x_p * 1e3, color="0.75", lw=0.6, label="x_p")
    ax.plot(a.t_bdc, a.x_bdc * 1e3, "v", ms=3, color="tab:blue", label="BDC-side turning points")
    ax.plot(a.t_tdc, a.x_tdc * 1e3, "^", ms=3, color="tab:orange", label="TDC-side turning points")
    for y, name in ((-a.r, "BDC −r"), (a.r, "TDC +r")):
        ax.axhline(y * 1e3, color="k", ls="--", lw=0.8)
        ax.annotate(name, (s.t[0], y * 1e3), xytext=(2, 2), textcoords="offset points", fontsize=8)
    _rotation_line(ax, an)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Piston position x_p [mm]")
    ax.set_title("Fig. 6b: oscillation amplitude growing to BDC & TDC")
    ax.set_ylim(-1.25 * a.r * 1e3, 1.25 * a.r * 1e3)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    return _save(fig, path)


def fig7_rod_load(path: Path, run: RunData, an: Analysis) -> Path:
    """Fig. 7: rod load [N] in the piston-pin joint vs time, with the turning-point values."""
    s, tp = run.samples, an.turning_points
    fig, ax = plt.subplots(figsize=_SIZE)
    ax.plot(s.t, s.rod_load, lw=0.6, color="tab:blue", label="|rod load|")
    ax.plot(tp.t, tp.rod_load, ".", ms=3, color="tab:green", label="at the turning points")
    ax.axhline(
        an.rod_load.nominal,
        color="grey",
        ls="--",
        lw=0.8,
        label=f"k r = {an.rod_load.nominal:.1f} N",
    )
    _rotation_line(ax, an)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Rod load [N]")
    ax.set_title("Fig. 7: rod load in the joint piston - connecting rod")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def fig8_actuator_force(path: Path, run: RunData, an: Analysis) -> Path:
    """Fig. 8: actuator force [N] on the slider vs time (the pulses of the act-and-wait law)."""
    s = run.samples
    fig, ax = plt.subplots(figsize=_SIZE)
    # force[k] acts over the step ending at t[k]: a step plot ending there.
    ax.step(s.t, s.force, where="pre", lw=0.6, color="tab:purple", label="F_act")
    ps = an.pulses
    ax.plot(ps.t_start, ps.height, ".", ms=2, color="k", label="pulse heights")
    _rotation_line(ax, an)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Actuation force [N]")
    ax.set_title("Fig. 8: actuation force")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def fig10_operating_frequency(path: Path, run: RunData, an: Analysis) -> Path:
    """Fig. 10: operating frequency [Hz] (1 / period of each cycle) vs time."""
    fr = an.frequency
    p = run.params
    fig, ax = plt.subplots(figsize=_SIZE)
    ax.plot(fr.t, fr.frequency, ".-", ms=3, lw=0.6, color="tab:blue", label="per cycle")
    ax.axhline(
        oscillation.eq6_frequency(p),
        color="grey",
        ls=":",
        lw=0.8,
        label=f"Eq. 6: {oscillation.eq6_frequency(p):.2f} Hz",
    )
    if math.isfinite(an.steady_frequency):
        ax.axhline(
            an.steady_frequency,
            color="tab:green",
            ls="--",
            lw=0.8,
            label=f"steady {an.steady_frequency:.2f} Hz",
        )
    _rotation_line(ax, an)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Frequency [Hz]")
    ax.set_title("Fig. 10: operating frequency during start-up")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def fig11_equivalent_mass(path: Path, run: RunData, an: Analysis) -> Path:
    """Fig. 11: equivalent crank mass m_r,eq = I_r θ̇²/v_p² [kg] (Eq. 7) vs time.

    Logarithmic axis: m_r,eq spans decades while the crank oscillates and is infinite at the
    dead centres, which the rotating crank passes every half cycle (drawn clipped at the top).
    The dots are the largest value of each half cycle (at the turning point while oscillating).
    """
    em = an.equivalent_mass
    fig, ax = plt.subplots(figsize=_SIZE)
    env = em.m_eq_cycle_max
    fin = np.isfinite(env)
    m_fin = em.m_eq[np.isfinite(em.m_eq)]
    ref = env[fin] if np.any(fin) else m_fin
    top = max(float(np.max(ref)) * 10.0 if ref.size else 1.0, 1e-3)
    ax.plot(em.t, np.minimum(em.m_eq, top), lw=0.5, color="0.6", label="m_r,eq")
    ax.plot(em.t_cycle[fin], env[fin], ".", ms=3, color="tab:red", label="max per half cycle")
    if np.any(~fin):
        ax.plot(
            em.t_cycle[~fin],
            np.full(np.count_nonzero(~fin), top),
            "^",
            ms=3,
            color="tab:red",
            mfc="none",
            label="∞ (dead centre passed)",
        )
    _rotation_line(ax, an)
    ax.set_yscale("log")
    bottom = max(float(np.min(m_fin)) * 0.5, 1e-9) if m_fin.size else 1e-6
    ax.set_ylim(bottom, top * 2.0)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Equivalent crank mass m_r,eq [kg]")
    ax.set_title("Fig. 11: equivalent crank mass (Eq. 7)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="center right")
    return _save(fig, path)


# ---- Fig. 9 from the open-loop sweep -----------------------------------------------------------


def load_sweep_rows(path: Path | str) -> list[dict[str, Any]]:
    """The rows of an open-loop sweep: ``sweep.json`` (or a directory holding it).

    The file is what ``scripts/sweep_open_loop.py`` writes: ``{"summary": ..., "rows": [...]}``
    with per row ``pulse_positive_N``, ``pulse_negative_N``, ``start``, ``rotating``,
    ``frequency``, ``tp_load_mean``, ``cycle_peak_mean`` ...

    :raises ValueError: the file holds no rows.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "sweep.json"
    doc = json.loads(path.read_text(encoding="utf-8"))
    rows = doc["rows"] if isinstance(doc, Mapping) else doc
    if not rows:
        raise ValueError(f"{path}: no sweep rows")
    return list(rows)


def sweep_problem(path: Path | str, arg: str = "--sweep") -> str | None:
    """Why ``path`` cannot be read as an open-loop sweep, or None (quick: read it first)."""
    try:
        load_sweep_rows(path)
    except FileNotFoundError:
        return f"{arg} '{path}': no such file (sweep.json, or the directory holding it)"
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"{arg} '{path}': not an open-loop sweep ({type(exc).__name__}: {exc})"
    return None


def fig9_rod_load_vs_frequency(
    path: Path, rows: Sequence[Mapping[str, Any]], run: Analysis | None = None
) -> Path:
    """Fig. 9: steady rod load [N] vs operating frequency [Hz] of the rotating open-loop runs.

    Both rod-load figures are shown: at the turning points (the paper's) and the cycle peak.
    With ``run``, the closed-loop run's steady point is added for comparison.
    """
    fig, ax = plt.subplots(figsize=_SIZE)
    for start, marker in (("rest", "o"), ("spin", "x")):
        pts = sorted(
            (r for r in rows if r.get("start", "rest") == start and r.get("rotating")),
            key=lambda r: r["frequency"],
        )
        if not pts:
            continue
        f = [r["frequency"] for r in pts]
        ax.plot(
            f,
            [r["tp_load_mean"] for r in pts],
            marker,
            ms=4,
            color="tab:blue",
            label=f"at the turning points (from {start})",
        )
        ax.plot(
            f,
            [r["cycle_peak_mean"] for r in pts],
            marker,
            ms=4,
            mfc="none",
            color="tab:orange",
            label=f"cycle peak (from {start})",
        )
    if run is not None and run.onset.reached and math.isfinite(run.steady_frequency):
        ax.plot(
            [run.steady_frequency],
            [run.rod_load.turning_points_mean],
            "*",
            ms=12,
            color="tab:red",
            label="this closed-loop run (turning points)",
        )
    ax.set_xlabel("Operating frequency [Hz]")
    ax.set_ylabel("Rod load [N]")
    ax.set_yscale("log")
    ax.set_title("Fig. 9: rod load vs operating frequency upon rotation (open loop)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


# ---- sets ------------------------------------------------------------------------------------


def model_figures(out_dir: Path, params: PlantParams | None = None) -> dict[str, Path]:
    """Figs. 2 and 3 into ``out_dir``; ``{key: path}``."""
    return {
        "fig2": fig2_free_response(out_dir / FILE_NAMES["fig2"], params),
        "fig3": fig3_frequency_vs_release(out_dir / FILE_NAMES["fig3"], params),
    }


def run_figures(out_dir: Path, run: RunData, an: Analysis) -> dict[str, Path]:
    """Figs. 6b, 7, 8, 10 and 11 of one run into ``out_dir``; ``{key: path}``."""
    makers = {
        "fig6b": fig6b_amplitude_growth,
        "fig7": fig7_rod_load,
        "fig8": fig8_actuator_force,
        "fig10": fig10_operating_frequency,
        "fig11": fig11_equivalent_mass,
    }
    return {k: fn(out_dir / FILE_NAMES[k], run, an) for k, fn in makers.items()}


__all__ = [
    "FILE_NAMES",
    "fig2_free_response",
    "fig3_frequency_vs_release",
    "fig6b_amplitude_growth",
    "fig7_rod_load",
    "fig8_actuator_force",
    "fig9_rod_load_vs_frequency",
    "fig10_operating_frequency",
    "fig11_equivalent_mass",
    "load_sweep_rows",
    "model_figures",
    "release_frequencies",
    "run_figures",
]
