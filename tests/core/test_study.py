"""slidercrank-study: validation, determinism across executors, resume, failing tasks."""

from __future__ import annotations

import logging
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from slidercrank_analysis import analysis as ana
from slidercrank_analysis import study as st
from slidercrank_analysis.lockstep import run_lockstep_offline
from slidercrank_analysis.study import run as study_run
from slidercrank_controller.control_params import ControllerParams
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams
from slidercrank_plant.plant_config import PlantNodeParams

SMALL = """
study: small
seed: 7
duration: 2.0
axes:
  - name: strategy
    cases:
      default: {}
      energy: {controller: {startup: energy}}
  - name: k_factor
    param: plant.k
    relative: true
    values: [0.95, 1.05]
random:
  draws: 1
  params:
    node.rest_offset: {uniform: [0.03, 0.07]}
base:
  imperfection: {theta_noise_std: 1.0e-4, rod_load_noise_std: 0.05}
"""

KILLED = """
study: killed
seed: 3
duration: 0.5
random:
  draws: 24
  params:
    node.rest_offset: {uniform: [0.03, 0.07]}
"""

FAILING = """
study: failing
seed: 1
duration: 1.0
axes:
  - name: case
    cases:
      ok: {}
      infeasible: {controller: {startup: energy, energy: {force: 0.5}}}
"""


def _write(tmp_path: Path, text: str, name: str = "study.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _bits(table: Any) -> dict[str, list[Any]]:
    """Every column but the CPU time, floats as their bit patterns (NaN == NaN)."""
    out: dict[str, list[Any]] = {}
    for name in table.column_names:
        if name == "cpu_s":
            continue
        values = table.column(name).to_pylist()
        if values and isinstance(values[0], float):
            values = np.asarray(values, dtype=np.float64).view(np.uint64).tolist()
        out[name] = values
    return out


@pytest.fixture(scope="module")
def cluster() -> Any:
    from dask.distributed import LocalCluster

    c = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    yield c
    c.close()


def test_task_is_the_lockstep_loop_with_the_report_figures(tmp_path: Path) -> None:
    study = st.load_study(_write(tmp_path, SMALL))
    assert len(study.tasks) == 4
    task = study.tasks[3]  # energy start-up, k 5 % above the controller's model
    assert task.labels["strategy"] == "energy" and task.labels["k_factor"] == 1.05
    p = task.spec["params"]
    assert p["plant"]["k"] == pytest.approx(1.05 * 760.0)
    assert p["controller"]["model.k"] == 760.0  # the model stays nominal: a model error
    assert 0.03 <= p["node"]["rest_offset"] <= 0.07
    result = st.run_task(task.spec)
    plant = PlantParams(**p["plant"])
    run = run_lockstep_offline(
        plant,
        ImperfectionParams(**p["imperfection"]),
        PlantNodeParams(**p["node"]),
        ControllerParams.from_mapping(p["controller"]),
        2000,
    )
    a = ana.analyse(ana.run_data_from_samples(run.samples, run.commands, run.events, plant))
    assert result["time_to_rotation_s"] == a.onset.t_confirmed
    assert result["startup_peak_N"] == a.rod_load.startup_peak
    assert result["tp_load_mean_N"] == a.rod_load.turning_points_mean
    assert result["startup_success"] is True
    assert 0.3 < result["time_to_rotation_s"] < 1.5  # the energy start-up rotates within ~0.6 s
    # A model 5 % off in k costs the energy start-up its low peak (docs/beyond-the-paper.md:
    # 8-15 N at +-5 %, against 4.1 N with the exact model).
    assert 8.0 < result["startup_peak_N"] < 17.0


def test_bit_identical_serial_one_and_two_workers(tmp_path: Path, cluster: Any) -> None:
    path = _write(tmp_path, SMALL)
    study = st.load_study(path)
    serial = st.run_study(study, tmp_path / "serial", serial=True, progress=False, log=str)
    one = st.run_study(study, tmp_path / "one", workers=1, progress=False, log=str)
    two = st.run_study(
        study, tmp_path / "two", scheduler=cluster.scheduler_address, progress=False, log=str
    )
    assert serial.table.num_rows == one.table.num_rows == two.table.num_rows == 4
    assert _bits(serial.table) == _bits(one.table) == _bits(two.table)
    assert serial.table.column("task").to_pylist() == [0, 1, 2, 3]
    assert len(cluster.scheduler_info["workers"]) == 2
    # The energy start-up rotates, the default law does not within 2 s.
    success = dict(
        zip(
            serial.table.column("task").to_pylist(),
            serial.table.column("startup_success").to_pylist(),
            strict=True,
        )
    )
    assert success == {0: False, 1: False, 2: True, 3: True}


def test_seeds_come_from_the_study_not_the_worker(tmp_path: Path) -> None:
    a = st.load_study(_write(tmp_path, SMALL, "a.yaml"))
    b = st.load_study(_write(tmp_path, SMALL.replace("seed: 7", "seed: 8"), "b.yaml"))
    again = st.load_study(_write(tmp_path, SMALL, "c.yaml"))
    assert [t.id for t in a.tasks] == [t.id for t in again.tasks]
    seeds = [t.labels["imperfection.seed"] for t in a.tasks]
    assert len(set(seeds)) == 4  # each task its own noise seed
    assert seeds != [t.labels["imperfection.seed"] for t in b.tasks]
    # One draw per draw index: the same start for every strategy and k (common random numbers).
    assert len({t.labels["node.rest_offset"] for t in a.tasks}) == 1


def test_resume_after_a_crash_skips_finished_tasks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    study = st.load_study(_write(tmp_path, SMALL))
    out = tmp_path / "out"
    real_write = st.Store.write
    written: list[int] = []

    def crash_after_two(self: st.Store, task: st.Task, result: dict[str, Any]) -> None:
        if len(written) == 2:
            raise KeyboardInterrupt  # the study is stopped after two finished tasks
        real_write(self, task, result)
        written.append(task.index)

    monkeypatch.setattr(st.Store, "write", crash_after_two)
    with pytest.raises(KeyboardInterrupt):
        st.run_study(study, out, serial=True, progress=False, log=str)
    monkeypatch.setattr(st.Store, "write", real_write)
    assert len(list((out / "parts").glob("*.parquet"))) == 2

    ran: list[str] = []
    real_run = st.run_task

    def counting(spec: dict[str, Any]) -> dict[str, Any]:
        ran.append(st.task_id(spec))
        return real_run(spec)

    monkeypatch.setattr(study_run, "run_task", counting)
    resumed = st.run_study(study, out, serial=True, progress=False, log=str)
    assert (resumed.skipped, resumed.ran) == (2, 2)
    assert sorted(ran) == sorted(t.id for t in study.tasks if t.index not in written)
    fresh = st.run_study(study, tmp_path / "fresh", serial=True, progress=False, log=str)
    assert _bits(resumed.table) == _bits(fresh.table)
    # Everything done: a third run computes nothing and keeps the table.
    ran.clear()
    third = st.run_study(study, out, serial=True, progress=False, log=str)
    assert (third.skipped, third.ran, ran) == (4, 0, [])
    assert _bits(third.table) == _bits(fresh.table)
    assert _bits(pq.read_table(out / "results.parquet")) == _bits(fresh.table)


def test_sigkilled_study_resumes_where_it_stopped(tmp_path: Path) -> None:
    path = _write(tmp_path, KILLED)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "slidercrank_analysis.study", str(path), "--serial"]
    proc = subprocess.Popen([*cmd, "--out", str(out), "--no-progress"], stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120.0
        while len(list((out / "parts").glob("*.parquet"))) < 3:  # wait for 3 finished tasks
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    finished = {p.stem for p in (out / "parts").glob("*.parquet")}
    study = st.load_study(path)
    assert 3 <= len(finished) < len(study.tasks)
    resumed = st.run_study(study, out, serial=True, progress=False, log=str)
    assert (resumed.skipped, resumed.ran) == (len(finished), len(study.tasks) - len(finished))
    fresh = st.run_study(study, tmp_path / "fresh", serial=True, progress=False, log=str)
    assert _bits(resumed.table) == _bits(fresh.table)


def test_failing_task_is_reported_and_the_study_goes_on(
    tmp_path: Path, cluster: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, FAILING)
    out = tmp_path / "out"
    rc = st.main(
        [str(path), "--out", str(out), "--scheduler", cluster.scheduler_address, "--no-progress"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "1 task(s) failed" in err and "'case': 'infeasible'" in err
    assert "launch of 0.5 N cannot carry the crank" in err
    table = pq.read_table(out / "results.parquet")
    assert table.column("case").to_pylist() == ["ok"]
    assert math.isfinite(table.column("startup_peak_N")[0].as_py())
    (record,) = st.Store(out).failures({t.id for t in st.load_study(path).tasks})
    assert record["labels"]["case"] == "infeasible"
    assert record["params"]["controller"]["energy.force"] == 0.5
    assert "Traceback" in record["traceback"]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ("seed: 1\nsweep: 3\n", "unknown key 'sweep' (= 3); allowed: study, description, seed"),
        (
            "seed: 1\nbase: {plant: {spring: 700.0}}\n",
            "base.plant: unknown parameter 'spring' (= 700.0) for PlantParams",
        ),
        (
            "seed: 1\naxes: [{param: plant.k, values: [760.0, -1.0]}]\n",
            "parameter 'k' = -1.0 N/m is below the minimum 0.0 N/m",
        ),
        (
            "seed: 1\naxes: [{param: imperfection.noise, values: [0.1]}]\n",
            "axes[0].param: unknown parameter 'noise' of section 'imperfection' "
            "(ImperfectionParams); allowed: seed,",
        ),
        (
            "seed: 1\naxes: [{param: plant.k, grid: {start: 700, stop: 800}}]\n",
            "axes[0].grid = {'start': 700, 'stop': 800} is not allowed; allowed: exactly one of",
        ),
        (
            "seed: -2\n",
            "seed = -2 is not allowed; allowed: an integer >= 0",
        ),
        (
            "seed: 1\nrandom: {draws: 2, params: {plant.c: {gauss: [1, 0.1]}}}\n",
            "random.params.plant.c: unknown key 'gauss' (= [1, 0.1]); allowed: uniform, normal",
        ),
        (
            "seed: 1\ncontroller_file: nowhere.yaml\n",
            "controller_file = 'nowhere.yaml' is not allowed; allowed: an existing file",
        ),
        (
            "seed: 1\noutputs: [rod_load]\n",
            "outputs[] = 'rod_load' is not allowed; allowed: startup_success, rotating_at_end",
        ),
        (
            "seed: 1\nplots: [{kind: heatmap, x: startup_peak_N, y: startup_peak_N}]\n",
            "plots[0]: a heatmap needs x, y, value; 'value' is missing",
        ),
        (  # YAML keeps the last of two equal keys: one case would vanish
            "seed: 1\naxes: [{name: c, cases: {a: {}, a: {plant: {k: 700.0}}}}]\n",
            "line 4: key 'a' given twice in one mapping (first on line 4)",
        ),
        (
            "seed: 1\nbase: {imperfection: {seed: 5}}\naxes: [{name: c, cases: {a: {}, b: {}}}]\n",
            "tasks 0 ({'c': 'a'}) and 1 ({'c': 'b'}) are the same run",
        ),
    ],
)
def test_bad_study_file_stops_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: str, expected: str
) -> None:
    path = _write(tmp_path, "study: bad\nduration: 1.0\n" + change)
    out = tmp_path / "out"
    assert st.main([str(path), "--out", str(out), "--serial"]) == 1
    err = capsys.readouterr().err
    assert expected in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("name", "tasks"),
    [("fig9_fine", 12 * 12), ("robustness_model_error", 4 * 9 * 9), ("rig_imperfections", 36)],
)
def test_shipped_studies_are_valid(name: str, tasks: int) -> None:
    study = st.load_study(st.STUDIES_DIR / f"{name}.yaml")
    assert len(study.tasks) == tasks
    assert len({t.id for t in study.tasks}) == tasks
    assert study.plots


@pytest.mark.parametrize("duration", ["1e9", "1000000000", "600.5", "0"])
def test_a_task_is_bounded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], duration: str
) -> None:
    """A run of 10^9 s would run silently for ever: refused, with the bound as the reason (1e9,
    text to YAML 1.1, is read as the number it is)."""
    path = _write(tmp_path, f"study: big\nseed: 1\nduration: {duration}\n")
    assert st.main([str(path), "--check"]) == 1
    err = capsys.readouterr().err
    shown = repr(float(duration)) if "e" in duration else duration
    allowed = "allowed: mechanism time of each run [s], > 0 and <= 600"
    assert f"duration = {shown} is not allowed; {allowed}" in err, err
    assert len(err.strip().splitlines()) == 1


TINY = "study: {name}\nseed: 1\nduration: 0.2\n"


def test_a_folder_of_another_study_is_refused_and_the_same_study_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = (
        _write(tmp_path, TINY.format(name="a"), "a.yaml"),
        _write(tmp_path, TINY.format(name="b"), "b.yaml"),
    )
    out = tmp_path / "out"
    assert st.main([str(a), "--out", str(out), "--serial"]) == 0
    err = capsys.readouterr().err
    assert "task 0 running" in err  # progress from the first task on
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert st.main([str(b), "--out", str(out), "--serial", "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert f"{out} holds the results of study 'a', not 'b'" in err
    assert f"remove {out} to start afresh" in err and len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert st.main([str(a), "--out", str(out), "--serial", "--no-progress"]) == 0
    assert "0 run now" not in capsys.readouterr().out  # nothing ran: all from before
    # A folder that holds something else is no study's.
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert st.main([str(a), "--out", str(tmp_path / "other"), "--serial"]) == 1
    assert "is not empty and holds no study" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_refused_quickly_and_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, TINY.format(name="far"))
    out = tmp_path / "out"
    t0 = time.monotonic()
    rc = st.main([str(path), "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"])
    assert rc == 1 and time.monotonic() - t0 < 20.0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and not captured.out, captured
    assert err[0].startswith("slidercrank-study: --scheduler tcp://127.0.0.1:1: no Dask"), err
    assert not out.exists()


def test_an_unwritable_out_is_one_line(tmp_path: Path) -> None:
    path = _write(tmp_path, TINY.format(name="nowhere"))
    cmd = [sys.executable, "-m", "slidercrank_analysis.study", str(path), "--serial"]
    proc = subprocess.run(
        [*cmd, "--out", "/proc/slidercrank-study/out", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert proc.stderr.startswith("slidercrank-study: "), proc.stderr
