"""The run report: ``report.md`` and ``summary.json`` (and the figures) of one recorded run.

:func:`write_report` reads the bag (:func:`slidercrank_analysis.analysis.run_data_from_bag`),
computes the figures of merit (:func:`slidercrank_analysis.analysis.analyse`), draws the paper's
figures (:mod:`slidercrank_analysis.figures`) into ``<out_dir>/figures/`` and writes

* ``summary.json`` — machine-readable: ``rotation_reached``, ``time_to_rotation_s``,
  ``steady_frequency_hz``, ``rod_load_turning_points_n``, ``rod_load_cycle_peak_n``,
  ``startup_peak_rod_load_n``, ``pulse_heights_n``, ``peak_force_n``, ``energy_j``,
  ``topics`` (per topic ``recorded``/``published``/``lost``/``gaps``), ``timing`` and
  ``figures`` (relative paths). Unknown values are ``null`` (never NaN, which is not JSON);
* ``report.md`` — the same as tables, next to the paper's values, with the figures embedded as
  relative links (the directory can be moved or zipped as a whole).

Used by the main job (``slidercrank-run main``) after every run and by ``scripts/report.py``.
"""

from __future__ import annotations

import datetime
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from slidercrank_analysis import merit, optimum
from slidercrank_analysis.analysis import Analysis, RunData, analyse, run_data_from_bag
from slidercrank_bag.recover import RECOVERED_KEY
from slidercrank_interface.names import (
    DEFAULT_NAMESPACE,
    PLANT_NODE_NAME,
    TOPIC_JOINT_STATES,
    TOPIC_ROD_LOAD,
)

#: The paper's numbers the report compares with (section 3, Figs. 7-10).
PAPER = {
    "time_to_rotation_s": "≈ 25–27 s",
    "steady_frequency_hz": "≈ 5 Hz",
    "rod_load_turning_points_n": "1.5 N (< 10 % of ≈ 17 N)",
    "startup_peak_rod_load_n": "≈ 17 N (the nominal load, once)",
    "pulse_heights_at_rotation_n": "+1.02 / −1.1 N",
}

FIGURE_DIR = "figures"

#: The files of a report in its folder (beside ``figures/``).
REPORT_FILES = ("report.md", "summary.json")


class ReportExistsError(FileExistsError):
    """The output folder holds an earlier report (``write_report(..., replace=True)`` replaces
    it)."""


Progress = Callable[[str], None]


def _stderr(line: str) -> None:
    print(f"[report] {line}", file=sys.stderr, flush=True)


def _num(x: Any) -> Any:
    """JSON-safe number: NaN and inf become None; numpy scalars become Python ones."""
    if x is None or isinstance(x, bool | str):
        return x
    try:
        f = float(x)
    except (TypeError, ValueError):
        return x
    if not math.isfinite(f):
        return None
    return int(f) if isinstance(x, int) or (hasattr(x, "dtype") and x.dtype.kind in "iu") else f


def _clean(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return _num(obj)


def summary_dict(
    run: RunData, an: Analysis, figures: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """The machine-readable summary of a run (see the module docstring for the keys)."""
    tm = an.timing
    topics: dict[str, dict[str, Any]] = {
        name: {
            "recorded": c.recorded,
            "published": c.published,
            "lost": c.lost,
            "gaps": c.gaps,
            "recorded_until_counter": c.recorded_until,
            "counter_stamp_s": c.counted_until_s,
            "not_recorded_at_start": c.not_recorded_at_start,
            "counter": c.counter,
        }
        for name, c in an.topics.items()
    }
    sensor = [f"{run.namespace.rstrip('/')}/{t}" for t in (TOPIC_JOINT_STATES, TOPIC_ROD_LOAD)]
    # A counter that trails the bag (its last status came before the last messages) gives a
    # negative difference: no loss, and it must not hide another topic's loss in the total.
    lost_known = [max(0, int(v["lost"])) for v in topics.values() if v["lost"] is not None]
    late = {t: v["not_recorded_at_start"] for t, v in topics.items() if v["not_recorded_at_start"]}
    out: dict[str, Any] = {
        "generated": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "clock_mode": tm.clock_mode,
        "duration_s": an.duration,
        "samples": an.samples,
        "turning_points": len(an.turning_points),
        "turning_point_source": an.turning_points.source,
        "steady_cycles": an.cycles,
        **merit.figures(an),
        "topics": topics,
        "sensor_topics_lossless": all(topics.get(t, {}).get("lost") == 0 for t in sensor)
        and all(topics.get(t, {}).get("gaps") in (0, None) for t in sensor),
        "messages_lost_total": sum(lost_known) if lost_known else None,
        # Sent before the bag's first message of their topic (a recorder started late): no loss.
        "not_recorded_at_start": late,
        "time_origin": run.time_origin,
        "first_sample_in_bag_s": float(run.samples.t[0]) if len(run.samples) else None,
        "topics_over_counted": sorted(
            t
            for t, c in topics.items()
            if c["published"] is not None
            and c["recorded_until_counter"] is not None
            and c["recorded_until_counter"] + (c["not_recorded_at_start"] or 0) > c["published"]
        ),
        "recovered": run.custom_data.get(RECOVERED_KEY) or None,
        "timing": asdict(tm),
        "parameters": {
            "r_m": run.params.r,
            "l_m": run.params.l,
            "k_n_per_m": run.params.k,
            "c_ns_per_m": run.params.c,
            "I_r_kg_m2": run.params.I_r,
            "g_m_per_s2": run.params.g,
        },
        "figures": dict(figures or {}),
        "open_loop_optimum": optimum.report_entry(merit.figures(an), run.params),
    }
    if run.recorder_summary is not None:
        out["recorder"] = run.recorder_summary.get("totals", {})
    for key in ("slidercrank.git_revision", "slidercrank.created", "job", "duration_s"):
        if key in run.custom_data:
            out.setdefault("bag_info", {})[key] = run.custom_data[key]
    return _clean(out)


# ---- markdown --------------------------------------------------------------------------------


def _f(x: Any, fmt: str = ".3f", unit: str = "") -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x}{unit}"
    if isinstance(x, float):
        return f"{x:{fmt}}{unit}" if math.isfinite(x) else "–"
    return str(x)


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


_FIGURE_TITLES = {
    "fig2": "Fig. 2 — free response θ(t) for several release angles (model, F_act = 0)",
    "fig3": "Fig. 3 — oscillating frequency vs release angle (Eq. 5), with and without gravity",
    "fig6b": "Fig. 6b — oscillation amplitude growth to BDC & TDC (x_p at the turning points)",
    "fig7": "Fig. 7 — rod load in the piston-pin joint",
    "fig8": "Fig. 8 — actuation force",
    "fig9": "Fig. 9 — rod load vs operating frequency (open-loop sweep)",
    "fig10": "Fig. 10 — operating frequency vs time",
    "fig11": "Fig. 11 — equivalent crank mass (Eq. 7)",
}


def markdown(summary: Mapping[str, Any], bag_dir: Path) -> str:
    """``report.md`` text of a summary (:func:`summary_dict`)."""
    s = summary
    ph = s["pulse_heights_n"]
    e = s["energy_j"]
    still = (
        f" (still rotating at the end: {_f(s['rotating_at_end'])})" if s["rotation_reached"] else ""
    )
    lines = [
        "# slidercrank run report",
        "",
        f"Bag: `{bag_dir}` — clock: {s['clock_mode'] or 'unknown'} — "
        f"{_f(s['duration_s'], '.3f', ' s')} of mechanism time, {s['samples']} samples, "
        f"{s['turning_points']} turning points (from {s['turning_point_source']}). "
        f"Generated {s['generated']}.",
        "",
        f"**Rotation reached: {_f(s['rotation_reached'])}**{still}",
        "",
        *_warnings(s),
        "## Figures of merit",
        "",
        f"Steady state = the last {s['steady_cycles']} cycles. Rod load *at the turning points* "
        "and the *cycle peak* (largest |rod load| within each cycle) are different figures.",
        "",
    ]
    rows = [
        ["time to rotation (second dead centre passed)", _f(s["time_to_rotation_s"], ".3f", " s"),
         PAPER["time_to_rotation_s"]],
        ["first dead-centre passage", _f(s["rotation_onset_s"], ".3f", " s"), ""],
        ["controller reports rotating (first turning point)",
         _f(s["time_to_rotation_controller_s"], ".3f", " s"), ""],
        ["steady frequency", _f(s["steady_frequency_hz"], ".3f", " Hz"),
         PAPER["steady_frequency_hz"]],
        ["rod load at the turning points, steady mean / max",
         f"{_f(s['rod_load_turning_points_n'])} / {_f(s['rod_load_turning_points_max_n'])} N",
         PAPER["rod_load_turning_points_n"]],
        ["  as a fraction of k r", _f(s["steady_load_fraction_of_nominal"], ".1%"), "< 10 %"],
        ["cycle-peak rod load, steady mean / max",
         f"{_f(s['rod_load_cycle_peak_n'])} / {_f(s['rod_load_cycle_peak_max_n'])} N", ""],
        ["start-up peak rod load (at)",
         f"{_f(s['startup_peak_rod_load_n'])} N ({_f(s['startup_peak_time_s'], '.3f', ' s')})",
         PAPER["startup_peak_rod_load_n"]],
        ["nominal load k r", _f(s["nominal_rod_load_n"], ".2f", " N"), "≈ 17 N"],
        ["pulse heights, first (+ / −)",
         f"{_f(ph['first']['positive'])} / {_f(ph['first']['negative'])} N", ""],
        ["pulse heights at rotation (+ / −)",
         f"{_f(ph['at_rotation']['positive'])} / {_f(ph['at_rotation']['negative'])} N",
         PAPER["pulse_heights_at_rotation_n"]],
        ["pulse heights, final (+ / −)",
         f"{_f(ph['final']['positive'])} / {_f(ph['final']['negative'])} N", ""],
        ["pulse heights, extreme (+ / −)",
         f"{_f(ph['extreme']['positive'])} / {_f(ph['extreme']['negative'])} N", ""],
        ["peak actuator force (applied / commanded)",
         f"{_f(s['peak_force_n'])} / {_f(s['peak_command_n'])} N", ""],
        ["actuator work ∫F·v_p dt / ∫|F·v_p| dt",
         f"{_f(e['net'])} / {_f(e['absolute'])} J", ""],
        ["  of which during start-up (∫|F·v_p| dt)", _f(e["startup_absolute"], ".3f", " J"), ""],
        ["revolutions", _f(s["revolutions"], ".1f"), ""],
    ]  # fmt: skip
    lines += _table(["figure", "this run", "paper"], rows)
    lines += optimum.markdown_lines(s.get("open_loop_optimum"))
    lines += ["", "## Samples and losses per topic", ""]
    lines += [
        "`published` is the publisher's own counter in its last status message "
        "(plant: `samples_published`; controller: `commands_sent`, `turning_points`); "
        "`lost` compares it with the messages in the bag stamped up to that status; `gaps` "
        "counts holes in the recorded sequence (sample stamps, command sequence numbers).",
        "",
    ]
    late = s.get("not_recorded_at_start") or {}
    header = ["topic", "recorded", "published", "lost", "gaps"]
    if late:
        header.insert(3, "not recorded (started late)")
    trows = []
    for name, c in sorted(s["topics"].items()):
        row = [f"`{name}`", _f(c["recorded"]), _f(c["published"]), _f(c["lost"]), _f(c["gaps"])]
        if late:
            row.insert(3, _f(c.get("not_recorded_at_start")))
        trows.append(row)
    lines += _table(header, trows)
    if "recorder" in s:
        r = s["recorder"]
        lines += [
            "",
            f"Recorder's own totals: received {_f(r.get('received'))}, written "
            f"{_f(r.get('written'))}, dropped {_f(r.get('dropped'))}, gaps {_f(r.get('gaps'))}, "
            f"missed at start {_f(r.get('missed_at_start'))}.",
        ]
    t = s["timing"]
    lines += ["", "## Loop timing (plant_status)", ""]
    if t["clock_mode"] == "lockstep":
        lines += [
            "Lockstep: the plant waits for each command, so rate and jitter are wall-clock "
            "figures of the whole graph, not of a deadline.",
            "",
        ]
    ms = 1e3
    rows = [
        ["status windows", _f(t["windows"])],
        ["nominal / achieved rate (mean, min)",
         f"{_f(t['nominal_rate'], '.0f')} / {_f(t['achieved_rate_mean'], '.1f')}, "
         f"{_f(t['achieved_rate_min'], '.1f')} Hz"],
        ["period jitter p50 / p99 / max",
         f"{_f(_ms(t['jitter_p50'], ms), '.3f')} / {_f(_ms(t['jitter_p99'], ms), '.3f')} / "
         f"{_f(_ms(t['jitter_max'], ms), '.3f')} ms"],
        ["deadline misses", _f(t["deadline_misses"])],
        ["sample→command latency p50 / p99 / max",
         f"{_f(_ms(t['latency_p50'], ms), '.3f')} / {_f(_ms(t['latency_p99'], ms), '.3f')} / "
         f"{_f(_ms(t['latency_max'], ms), '.3f')} ms"],
        ["commands received / rejected / clamped",
         f"{_f(t['commands_received'])} / {_f(t['commands_rejected'])} / "
         f"{_f(t['commands_clamped'])}"],
        ["command timeouts (watchdog)", _f(t["command_timeouts"])],
        ["status windows with a latched fault", _f(t["faults"])],
        ["first fault (at)",
         f"{t['first_fault'] or 'none'} ({_f(t['first_fault_s'], '.3f', ' s')})"],
        ["fault latched at the end", t["fault_at_end"] or "none"],
        ["samples dropped by the controller", _f(t["samples_dropped_by_controller"])],
        ["samples skipped by the controller (a newer one answered)",
         _f(t.get("samples_skipped_by_controller", -1))],
        ["command publishers, most at once (1: one commander)",
         _f(t.get("command_publishers_max", -1))],
    ]  # fmt: skip
    lines += _table(["", "value"], rows)
    lines += ["", "## Figures", ""]
    for key, rel in s["figures"].items():
        lines += [f"### {_FIGURE_TITLES.get(key, key)}", "", f"![{key}]({rel})", ""]
    p = s["parameters"]
    lines += [
        "## Mechanism",
        "",
        f"r = {p['r_m'] * 1e3:g} mm, l = {p['l_m'] * 1e3:g} mm, k = {p['k_n_per_m']:g} N/m, "
        f"C = {p['c_ns_per_m']:g} N s/m, I_r = {p['I_r_kg_m2'] * 1e6:g} kg mm², "
        f"g = {p['g_m_per_s2']:g} m/s².",
        "",
    ]
    return "\n".join(lines)


def _warnings(s: Mapping[str, Any]) -> list[str]:
    """Lines that must catch the eye: faults, lost messages, an unfinished rotation."""
    out = []
    t = s["timing"]
    if t["faults"]:
        out.append(
            f"> **Warning:** the plant latched a fault ({t['first_fault']}) at "
            f"{_f(t['first_fault_s'], '.3f', ' s')}; actuation stays at 0 N while it is latched"
            + (f" (still latched at the end: {t['fault_at_end']})." if t["fault_at_end"] else ".")
        )
    if t.get("command_publishers_max", -1) > 1:
        out.append(
            f"> **Warning:** {t['command_publishers_max']} nodes published on the command topic at "
            "once (a second commander?): see the plant's faults and docs/contract.md."
        )
    if s.get("recovered"):
        out.append(
            "> **Note:** this bag was recovered after its recorder stopped without finishing it "
            f"(slidercrank-bag-recover): {s['recovered']}. It ends at the last complete chunk; "
            "the counts cover what was kept."
        )
    for topic in s.get("topics_over_counted", []):
        c = s["topics"][topic]
        out.append(
            f"> **Warning:** `{topic}`: the bag holds {c['recorded_until_counter']} messages up "
            f"to the publisher's last status, which counted {c['published']}: more than one "
            "publisher (two plants?) or a restarted one; no loss figure for it."
        )
    late = s.get("not_recorded_at_start") or {}
    if late:
        sensor = [v for t, v in late.items() if t.endswith(f"/{TOPIC_JOINT_STATES}")]
        what = f"{sensor[0]} samples" if sensor else "messages"
        out.append(
            f"> **Note:** the recording started after the plant: its first {what} were sent "
            "before the bag's first message and are not recorded (started late) — not a loss "
            "(the topic table counts them apart). Times count from "
            f"{s['time_origin']}; the bag's first complete sample is at "
            f"{_f(s['first_sample_in_bag_s'], '.3f', ' s')}."
        )
    if s["messages_lost_total"]:
        out.append(
            f"> **Warning:** {s['messages_lost_total']} messages lost (see the topic table)."
        )
    if t["deadline_misses"]:
        out.append(
            f"> **Note:** {t['deadline_misses']} realtime deadlines missed (loop timing below)."
        )
    if s["rotation_reached"] and not s["rotating_at_end"]:
        out.append("> **Note:** the crank rotated but was no longer rotating at the end.")
    return [x for ln in out for x in (ln, "")]


def _ms(x: Any, scale: float) -> Any:
    return x * scale if isinstance(x, int | float) and not isinstance(x, bool) else x


# ---- the report -------------------------------------------------------------------------------


def write_report(
    bag_dir: Path | str,
    out_dir: Path | str,
    *,
    sweep: Path | str | None = None,
    model_figures: bool = True,
    cycles: int = 10,
    startup_margin: float = 0.25,
    params: Any | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    plant_node: str = PLANT_NODE_NAME,
    controller_namespace: str | None = None,
    replace: bool = False,
    progress: Progress | None = _stderr,
) -> dict[str, Any]:
    """Analyse the run recorded in ``bag_dir`` and write its report into ``out_dir``.

    :param bag_dir: the run's bag directory (or one ``.mcap`` file).
    :param out_dir: where ``report.md``, ``summary.json`` and ``figures/`` go (created).
    :param sweep: open-loop sweep results (``sweep.json`` or its directory, from
        ``scripts/sweep_open_loop.py``) for Fig. 9; without it Fig. 9 is left out.
    :param model_figures: also draw the model figures 2 and 3 (a few seconds).
    :param cycles: the steady state is the last ``cycles`` cycles.
    :param startup_margin: start-up lasts this long after rotation is confirmed [s].
    :param params: mechanism parameters (default: from the bag's configuration, else Table 1).
    :param namespace: namespace of the plant's topics.
    :param plant_node: the plant's node name (its section of the parameter file in the bag).
    :param controller_namespace: namespace of the controller's topics (None: the plant's).
    :param replace: replace an earlier report in ``out_dir`` (else refused).
    :param progress: called with one line per step and while reading a long bag (default:
        stderr); None for silence.
    :returns: the summary (as written to ``summary.json``).
    :raises KeyError: the bag lacks the plant's sensor topics.
    :raises ReportExistsError: ``out_dir`` holds a report already and ``replace`` is false.
    """
    from slidercrank_analysis import figures as figs

    bag_dir, out_dir = Path(bag_dir), Path(out_dir)
    earlier = [out_dir / n for n in REPORT_FILES if (out_dir / n).exists()]
    if earlier and not replace:
        raise ReportExistsError(
            f"{earlier[0]} exists (an earlier report): write into another folder, or remove it "
            "first"
        )
    say = progress or (lambda _line: None)
    t0 = time.monotonic()
    last = [0.0]

    def reading(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 1.0 or done == total:
            last[0] = now
            pct = 100.0 * done / total if total else 100.0
            say(f"reading {bag_dir.name}: {done}/{total} messages ({pct:.0f} %)")

    rows = None if sweep is None else figs.load_sweep_rows(sweep)  # before the long part
    run = run_data_from_bag(
        bag_dir,
        params=params,
        namespace=namespace,
        progress=reading,
        controller_namespace=controller_namespace,
        plant_node=plant_node,
    )
    say(f"read {len(run.samples)} samples in {time.monotonic() - t0:.1f} s; analysing")
    an = analyse(run, cycles=cycles, startup_margin=startup_margin)

    fig_dir = out_dir / FIGURE_DIR
    paths: dict[str, Path] = {}
    if model_figures:
        say("drawing the model figures (Figs. 2, 3)")
        paths.update(figs.model_figures(fig_dir, run.params))
    say("drawing the run figures (Figs. 6b, 7, 8, 10, 11)")
    paths.update(figs.run_figures(fig_dir, run, an))
    if rows is not None:
        say(f"drawing Fig. 9 from {sweep}")
        paths["fig9"] = figs.fig9_rod_load_vs_frequency(fig_dir / figs.FILE_NAMES["fig9"], rows, an)
    order = ["fig2", "fig3", "fig6b", "fig7", "fig8", "fig9", "fig10", "fig11"]
    rel = {k: paths[k].relative_to(out_dir).as_posix() for k in order if k in paths}

    summary = summary_dict(run, an, rel)
    summary["bag"] = str(bag_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(
        json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    (out_dir / "report.md").write_text(markdown(summary, bag_dir), encoding="utf-8")
    say(
        f"wrote {out_dir / 'report.md'} and summary.json in {time.monotonic() - t0:.1f} s: "
        f"rotation {'reached' if an.onset.reached else 'NOT reached'}"
        + (
            f" at {an.onset.t_confirmed:.2f} s, steady {an.steady_frequency:.3f} Hz, "
            f"rod load at turning points {an.rod_load.turning_points_mean:.2f} N"
            if an.onset.reached
            else ""
        )
    )
    return summary
