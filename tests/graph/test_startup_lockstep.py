"""Graph tier: the issue-8 strategy through plant + controller processes in lockstep, recorded.

The controller node runs its core unchanged with ``startup: energy`` and ``law: extremum``
(overridden on its command line, everything else from its YAML); plant, controller and recorder
are separate OS processes as the main job starts them. The bag is analysed as any run's
(:mod:`slidercrank_analysis.analysis`): rotation from rest with a start-up peak rod load under
8 N and the actuator force within 3 N; and the commands are the offline loop's, sample for
sample (the strategy keeps the lockstep identity).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from slidercrank_analysis import analysis as ana
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_bag.reader import read_bag
from slidercrank_bringup.graph import load_graph
from slidercrank_bringup.runner import record_run
from slidercrank_controller.control_params import ControllerParams

pytestmark = pytest.mark.graph

# A namespace of this test session, set in configuration only (as the contract allows): other
# sessions on the machine may draw the same random domain, and a foreign controller would then
# answer this plant's samples (tests/graph/test_faults.py saw it happen).
NS = f"/startup_{os.getpid()}"
DURATION_S = 4.0  # rotation at ≈ 0.6 s, the hand-over to the law at ≈ 1.5 s
STRATEGY = {"startup": "energy", "law": "extremum"}


@pytest.fixture(scope="module")
def strategy_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("startup")
    specs = load_graph()
    for spec in specs.values():
        spec.namespace = NS
    specs["controller"].parameters.update(STRATEGY)
    failure = record_run(
        specs, run_dir, lockstep=True, duration=DURATION_S, env=dict(os.environ), quiet=True
    )
    assert failure is None, failure
    return specs, run_dir


def test_strategy_rotates_from_rest_below_8_newton_through_the_graph(strategy_run):
    _, run_dir = strategy_run
    a = ana.analyse(ana.run_data_from_bag(run_dir / "bag", namespace=NS))
    assert a.duration >= DURATION_S - 0.01
    assert a.onset.reached and a.onset.rotating_at_end
    assert a.onset.t_confirmed < 1.0
    assert a.rod_load.startup_peak < 8.0
    assert a.rod_load.startup_peak == pytest.approx(4.1, abs=0.4)  # as offline
    assert a.rod_load.overall_peak < 6.0  # the hand-over to the law included
    assert a.actuator.peak_command <= 3.0 and a.actuator.peak_force <= 3.0
    # The controller's own turning-point events say it rotates from the next dead centre on.
    assert a.onset.t_confirmed <= a.onset.t_controller < a.onset.t_confirmed + 0.15


def test_strategy_commands_equal_the_offline_loop(strategy_run):
    specs, run_dir = strategy_run
    cmd = read_bag(run_dir / "bag", topics=[f"{NS}/actuator_command"])[f"{NS}/actuator_command"]
    n = len(cmd)
    assert n >= DURATION_S * 1000
    plant, rig, node = plant_setup(specs["plant"].params_files[0])
    ctrl = ControllerParams.from_mapping(
        {**ControllerParams.from_ros_yaml(specs["controller"].params_files[0]).to_mapping(),
         **STRATEGY}
    )  # fmt: skip
    offline = run_lockstep_offline(plant, rig, node, ctrl, steps=n - 1)
    assert np.array_equal(np.asarray(cmd["force"]), np.asarray(offline.commands))
    # The comparison covered the pump, pass and settling strokes and the law after them.
    assert max(abs(f) for f in offline.commands) == 3.0
    assert len(offline.events) > 25
