"""Studies: many offline lockstep runs described in one YAML file, run on Dask distributed.

A study is a set of *tasks*; each task is one run of the one closed loop
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`, the lockstep mirror with the plant's
actuator guard) measured by the one figures-of-merit definition the report uses
(:func:`slidercrank_analysis.analysis.analyse`). One concern per module: :mod:`.spec` (what a
study file may say), :mod:`.tasks` (the file expanded into tasks), :mod:`.run` (one task, serial
or on Dask), :mod:`.store` (the Parquet results, resumable), :mod:`.plot` (the study's figures),
:mod:`.cli` (``slidercrank-study``). A task that raises is recorded with its parameters and the
study goes on. The names below are the package's public API.
"""

from __future__ import annotations

from slidercrank_analysis.study.cli import main
from slidercrank_analysis.study.plot import plot_study
from slidercrank_analysis.study.run import (
    ClusterError,
    Outcome,
    run_dask,
    run_serial,
    run_study,
    run_task,
)
from slidercrank_analysis.study.spec import (
    FIGURES,
    SECTIONS,
    Plot,
    Study,
    StudyError,
    Task,
    figures_of_merit,
)
from slidercrank_analysis.study.store import Store, StudyFolderError
from slidercrank_analysis.study.tasks import (
    FORMAT_VERSION,
    PLANT_YAML,
    STUDIES_DIR,
    load_study,
    task_id,
)

__all__ = [
    "FIGURES",
    "FORMAT_VERSION",
    "PLANT_YAML",
    "SECTIONS",
    "STUDIES_DIR",
    "ClusterError",
    "Outcome",
    "Plot",
    "Store",
    "Study",
    "StudyError",
    "StudyFolderError",
    "Task",
    "figures_of_merit",
    "load_study",
    "main",
    "plot_study",
    "run_dask",
    "run_serial",
    "run_study",
    "run_task",
    "task_id",
]  # fmt: skip
