"""Graph tier: a recorded lockstep run → write_report → report.md, summary.json and the figures.

Plant, controller and recorder run as separate OS processes (as the main job starts them) for a
few seconds of mechanism time: the session's shared run (``lockstep_recording`` in
tests/conftest.py), whose controller starts with larger pulses (+1.1 / −1.2 N, just above the
minimal ones that rotate from rest) instead of the default 0.5 N, so that it reaches rotation
within that time; the law and everything else are the configured ones. The report's numbers are
then checked against the same run computed offline (:func:`run_lockstep_offline`, bit-identical
samples), and the per-topic counts against the publishers' counters.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from helpers import LOCKSTEP_DURATION_S, LOCKSTEP_PULSES
from slidercrank_analysis import analysis as ana
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_analysis.report import write_report
from slidercrank_controller.control_params import ControllerParams

pytestmark = pytest.mark.graph

DURATION_S = LOCKSTEP_DURATION_S
PULSES = LOCKSTEP_PULSES  # rotation after ≈ 2.6 s from rest
NS = "/slidercrank"


@pytest.fixture(scope="module")
def reported(lockstep_recording, tmp_path_factory):
    rec = lockstep_recording
    out = tmp_path_factory.mktemp("report") / "report"
    lines: list[str] = []
    summary = write_report(rec.run_dir / "bag", out, progress=lines.append)
    return rec.specs, rec.run_dir, out, summary, lines


def _finite_numbers(obj, path=""):
    """Every number in a JSON tree, with its path (None is allowed: 'unknown')."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _finite_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _finite_numbers(v, f"{path}[{i}]")
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        yield path, obj


def test_report_files_and_figures_exist(reported):
    _, _, out, summary, lines = reported
    md = (out / "report.md").read_text(encoding="utf-8")
    on_disk = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert on_disk["rotation_reached"] is True
    assert on_disk["time_to_rotation_s"] == summary["time_to_rotation_s"]
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    # Figs. 2, 3 (model) and 6b, 7, 8, 10, 11 (run); Fig. 9 needs a sweep.
    assert len(links) == 7
    assert sorted(links) == sorted(summary["figures"].values())
    for rel in links:
        png = out / rel
        assert png.is_file(), rel
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 20_000  # a drawn figure, not an empty canvas
    assert "Rotation reached: yes" in md
    assert any("reading bag" in ln for ln in lines) and any("wrote" in ln for ln in lines)


def test_summary_numbers_are_finite_and_plausible(reported):
    _, _, _, s, _ = reported
    for path, v in _finite_numbers(s):
        assert math.isfinite(v), path
    assert s["clock_mode"] == "lockstep"
    assert s["rotation_reached"] and s["rotating_at_end"]
    assert 1.5 < s["time_to_rotation_s"] < DURATION_S - 1.0
    assert s["rotation_onset_s"] < s["time_to_rotation_s"]
    assert s["duration_s"] >= DURATION_S - 0.01
    assert 4.0 < s["steady_frequency_hz"] < 7.0
    assert 0.0 < s["rod_load_turning_points_n"] < s["rod_load_cycle_peak_n"]
    assert (
        s["rod_load_cycle_peak_n"] <= s["rod_load_cycle_peak_max_n"] <= s["overall_peak_rod_load_n"]
    )
    assert s["startup_peak_rod_load_n"] > 0.5 * s["nominal_rod_load_n"]
    ph = s["pulse_heights_n"]
    assert ph["first"]["positive"] == pytest.approx(1.1, abs=0.06)
    assert ph["first"]["negative"] == pytest.approx(-1.2, abs=0.06)
    assert s["peak_force_n"] == pytest.approx(
        max(ph["extreme"]["positive"], -ph["extreme"]["negative"]), rel=1e-12
    )
    assert s["energy_j"]["absolute"] >= s["energy_j"]["net"] > 0.0
    assert s["timing"]["windows"] >= 10 and s["timing"]["command_timeouts"] == 0


def test_recorded_counts_equal_the_publishers_counters(reported):
    _, _, _, s, _ = reported
    topics = s["topics"]
    for name in (f"{NS}/joint_states", f"{NS}/rod_load", f"{NS}/actuator_command"):
        t = topics[name]
        assert t["published"] is not None and t["published"] >= DURATION_S * 1000 * 0.99, name
        assert t["lost"] == 0, (name, t)
        assert t["gaps"] == 0, (name, t)
        assert t["recorded"] >= t["published"]
    assert topics[f"{NS}/turning_point"]["lost"] == 0
    assert s["sensor_topics_lossless"] is True
    assert s["messages_lost_total"] == 0
    assert s["samples"] == topics[f"{NS}/joint_states"]["recorded"]


def test_report_numbers_equal_the_offline_run(reported):
    specs, run_dir, _, s, _ = reported
    bag_run = ana.run_data_from_bag(run_dir / "bag")
    plant, rig, node = plant_setup(specs["plant"].params_files[0])
    ctrl = dataclasses.replace(
        ControllerParams.from_ros_yaml(specs["controller"].params_files[0]), **PULSES
    )
    assert bag_run.params == plant  # the plant's physics came from the bag's configuration
    n = len(bag_run.commands)
    off = run_lockstep_offline(plant, rig, node, ctrl, steps=n - 1)
    off_run = ana.run_data_from_samples(off.samples, off.commands, off.events, plant)
    t_end = float(off_run.samples.t[-1])
    a_bag = ana.analyse(ana.truncate(bag_run, t_end))
    a_off = ana.analyse(off_run)
    assert np.array_equal(a_bag.turning_points.t, a_off.turning_points.t)
    for get in (
        lambda a: a.onset.t_confirmed,
        lambda a: a.steady_frequency,
        lambda a: a.rod_load.turning_points_mean,
        lambda a: a.rod_load.cycle_peak_mean,
        lambda a: a.rod_load.startup_peak,
        lambda a: a.actuator.energy_net,
        lambda a: a.pulse_figures.final_positive,
    ):
        assert get(a_bag) == get(a_off)
    # The report analysed the whole bag, which may hold a sample or so more than the commands.
    assert s["time_to_rotation_s"] == a_off.onset.t_confirmed
    assert s["startup_peak_rod_load_n"] == a_off.rod_load.startup_peak
