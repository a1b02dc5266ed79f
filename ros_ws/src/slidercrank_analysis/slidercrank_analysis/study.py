"""Studies: many offline lockstep runs described in one YAML file, run on Dask distributed.

A study is a set of *tasks*; each task is one run of the one closed loop
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`, the lockstep mirror with the plant's
actuator guard) measured by the one figures-of-merit definition the report uses
(:func:`slidercrank_analysis.analysis.analyse`: steady = the last cycles, start-up peak until
rotation is confirmed). The YAML file (``docs/studies.md`` describes it) names fixed changes
(``base``), a cartesian product of ``axes`` (grids, value lists or named cases) and seeded
``random`` draws over the four parameter tables the graph is configured with: ``plant``
(:class:`~slidercrank_model.params.PlantParams`), ``controller``
(:class:`~slidercrank_controller.params.ControllerParams`), ``imperfection``
(:class:`~slidercrank_model.imperfection.ImperfectionParams`) and ``node``
(:class:`~slidercrank_plant.plant_config.PlantNodeParams`: start state, force limit). Every task
is built and validated by those tables before any run starts.

Deterministic: a task is a pure function of its parameters; every random number comes from a
``numpy.random.SeedSequence`` of the study seed and the draw or task index (never from a worker),
so serial, one-worker and many-worker runs give bit-identical tables. Resumable: each finished task
is written at once as a Parquet part file named by the hash of its parameters; a re-run skips the
tasks already there. A task that raises is recorded with its parameters and the study goes on.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import os
import sys
import time
import traceback
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slidercrank_analysis import analysis as ana
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_controller.params import DEFAULT_YAML as CONTROLLER_YAML
from slidercrank_controller.params import ControllerParams
from slidercrank_interface.table import ParameterError, coerce_flat, coerce_mapping
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.params import PlantParams, parameter_specs
from slidercrank_plant.plant_config import PlantNodeParams

#: The plant node's parameter file in the source tree (physics, node and imperfection tables).
PLANT_YAML = Path(__file__).resolve().parents[2] / "slidercrank_plant" / "config" / "plant.yaml"

#: The shipped study files (move with this module: config/studies/ of its package).
STUDIES_DIR = Path(__file__).resolve().parents[1] / "config" / "studies"

#: Parameter sections of a study and the table that validates each.
SECTIONS: dict[str, type] = {
    "plant": PlantParams,
    "controller": ControllerParams,
    "imperfection": ImperfectionParams,
    "node": PlantNodeParams,
}

#: Tasks kept in flight per Dask worker.
IN_FLIGHT_PER_WORKER = 4

#: Bumped when the figures or the loop change meaning, so old part files are not reused.
FORMAT_VERSION = 1


class StudyError(ValueError):
    """The study file is invalid; the message names the key, the value and what is allowed."""


# ---- figures of merit (from the report's analysis, nothing recomputed here) ---------------------


def _fig(get: Callable[[ana.Analysis], Any], unit: str, doc: str) -> tuple[Any, str, str]:
    return get, unit, doc


#: Output name -> (extractor from :class:`analysis.Analysis`, unit, meaning).
FIGURES: dict[str, tuple[Callable[[ana.Analysis], Any], str, str]] = {
    "startup_success": _fig(
        lambda a: bool(a.onset.reached and a.onset.rotating_at_end),
        "",
        "rotation confirmed and still rotating at the end",
    ),
    "rotating_at_end": _fig(lambda a: bool(a.onset.rotating_at_end), "", "rotating at the end"),
    "time_to_rotation_s": _fig(
        lambda a: a.onset.t_confirmed, "s", "rotation confirmed (2nd dead centre in a row)"
    ),
    "startup_peak_N": _fig(
        lambda a: a.rod_load.startup_peak, "N", "max rod load until rotation confirmed + 0.25 s"
    ),
    "startup_peak_t_s": _fig(
        lambda a: a.rod_load.startup_peak_t, "s", "when the start-up peak was"
    ),
    "overall_peak_N": _fig(lambda a: a.rod_load.overall_peak, "N", "max rod load of the run"),
    "steady_frequency_Hz": _fig(lambda a: a.steady_frequency, "Hz", "mean over the last cycles"),
    "tp_load_mean_N": _fig(
        lambda a: a.rod_load.turning_points_mean, "N", "steady rod load at the turning points"
    ),
    "tp_load_max_N": _fig(lambda a: a.rod_load.turning_points_max, "N", "its max"),
    "cycle_peak_mean_N": _fig(
        lambda a: a.rod_load.cycle_peak_mean, "N", "steady cycle-peak rod load, mean"
    ),
    "cycle_peak_max_N": _fig(lambda a: a.rod_load.cycle_peak_max, "N", "its max"),
    "steady_cycles": _fig(lambda a: a.rod_load.cycles, "", "cycles the steady figures cover"),
    "peak_force_N": _fig(lambda a: a.actuator.peak_force, "N", "max applied actuator force"),
    "energy_abs_J": _fig(lambda a: a.actuator.energy_abs, "J", "∫ |F v_p| dt, whole run"),
    "energy_startup_J": _fig(lambda a: a.actuator.energy_startup, "J", "∫ |F v_p| dt to onset"),
    "revolutions": _fig(lambda a: a.onset.revolutions, "rev", "net revolutions"),
}


def figures_of_merit(analysis: ana.Analysis, names: Iterable[str]) -> dict[str, Any]:
    """The named figures of one analysed run (see :data:`FIGURES`)."""
    out: dict[str, Any] = {}
    for name in names:
        value = FIGURES[name][0](analysis)
        out[name] = value if isinstance(value, bool) else float(value)
    return out


# ---- the study file -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """One run of a study: its index, its identity and everything it needs (plain data)."""

    index: int
    """Position in the study's expansion (outermost axis first, then the draw)."""
    id: str
    """Hash of everything the run depends on: equal ids give equal results."""
    labels: dict[str, Any]
    """Table columns naming the task: axis values, draw index, drawn values."""
    spec: dict[str, Any]
    """What :func:`run_task` takes: full parameter mappings, steps, cycles, outputs."""


@dataclass(frozen=True)
class Plot:
    """One figure of a study (validated ``plots`` entry)."""

    kind: str
    x: str
    y: str
    value: str | None
    facet: str | None
    group: str | None
    mask: str | None
    file: str
    title: str
    aggregate: str


@dataclass(frozen=True)
class Study:
    """A validated study: its settings and every task, built before any run."""

    name: str
    path: Path
    seed: int
    duration: float
    cycles: int
    outputs: tuple[str, ...]
    tasks: list[Task]
    axis_columns: tuple[str, ...]
    plots: list[Plot] = field(default_factory=list)
    description: str = ""


TOP_KEYS = {
    "study": "name of the study (letters, digits, '-', '_')",
    "description": "free text",
    "seed": "integer >= 0: the source of every random number of the study",
    "duration": "mechanism time of each run [s] (> 0)",
    "cycles": "the steady state is the last N cycles (the report's default 10)",
    "plant_file": (
        "plant node parameter file (plant, node and imperfection tables), relative to the study"
    ),
    "controller_file": "controller parameter file, relative to the study",
    "base": "fixed changes: {section: {parameter: value}}",
    "axes": "list of axes, cartesian product (first outermost)",
    "random": "{draws: N, params: {section.parameter: distribution}}",
    "outputs": "figures of merit to store (default: all)",
    "plots": "figures to draw from the results",
}
AXIS_KEYS = ("name", "param", "values", "grid", "relative", "cases")
GRID_KEYS = ("start", "stop", "num", "step")
DISTRIBUTIONS = {"uniform": "[low, high]", "normal": "[mean, std]", "integers": "[low, high)"}
RANDOM_KEYS = ("draws", "params")
PLOT_KINDS = ("heatmap", "scatter", "line")
PLOT_KEYS = ("kind", "x", "y", "value", "facet", "group", "mask", "file", "title", "aggregate")
AGGREGATES = ("mean", "min", "max")


def _err(where: str, value: Any, allowed: str) -> StudyError:
    return StudyError(f"{where} = {value!r} is not allowed; allowed: {allowed}")


def _check_keys(where: str, mapping: Any, allowed: Iterable[str]) -> dict[str, Any]:
    allowed = list(allowed)
    if not isinstance(mapping, dict):
        raise _err(where, mapping, f"a mapping with keys {', '.join(allowed)}")
    for key in mapping:
        if key not in allowed:
            raise StudyError(
                f"{where}: unknown key {key!r} (= {mapping[key]!r}); allowed: {', '.join(allowed)}"
            )
    return mapping


def _number(where: str, value: Any, *, integer: bool = False, minimum: float | None = None) -> Any:
    ok = not isinstance(value, bool) and isinstance(value, int if integer else (int, float))
    if not ok or (not integer and not math.isfinite(value)):
        raise _err(where, value, "an integer" if integer else "a finite number")
    if minimum is not None and value < minimum:
        raise _err(where, value, f"{'an integer' if integer else 'a number'} >= {minimum}")
    return int(value) if integer else float(value)


def _param_key(where: str, key: Any) -> tuple[str, str]:
    """'section.parameter' checked against the section's table."""
    text = str(key)
    section, _, name = text.partition(".")
    if section not in SECTIONS or not name:
        raise _err(where, key, f"'section.parameter' with section one of {', '.join(SECTIONS)}")
    names = [s.name for s in parameter_specs(SECTIONS[section])]
    if name not in names:
        raise StudyError(
            f"{where}: unknown parameter {name!r} of section {section!r} "
            f"({SECTIONS[section].__name__}); allowed: {', '.join(names)}"
        )
    return section, name


def _changes(where: str, value: Any) -> dict[str, dict[str, Any]]:
    """``{section: {parameter: value}}`` (or ``{'section.parameter': value}``), types checked."""
    if not isinstance(value, dict):
        raise _err(where, value, "a mapping {section: {parameter: value}}")
    out: dict[str, dict[str, Any]] = {}
    for key, v in value.items():
        if "." in str(key):
            section, name = _param_key(f"{where}.{key}", key)
            items = {name: v}
        else:
            if key not in SECTIONS:
                raise StudyError(
                    f"{where}: unknown section {key!r}; allowed: {', '.join(SECTIONS)}"
                )
            section = key
            if not isinstance(v, dict):
                raise _err(f"{where}.{key}", v, "a mapping {parameter: value}")
            items = v
        try:
            coerced = coerce_flat(SECTIONS[section], items)
        except ParameterError as exc:
            raise StudyError(f"{where}.{section}: {exc}") from None
        out.setdefault(section, {}).update(coerced)
    return out


def _grid(where: str, spec: Any) -> list[float]:
    _check_keys(where, spec, GRID_KEYS)
    for k in ("start", "stop"):
        if k not in spec:
            raise StudyError(
                f"{where}: missing key {k!r}; a grid needs start, stop and num or step"
            )
    a = _number(f"{where}.start", spec["start"])
    b = _number(f"{where}.stop", spec["stop"])
    if ("num" in spec) == ("step" in spec):
        raise _err(where, spec, "exactly one of 'num' (points, inclusive) or 'step'")
    if "num" in spec:
        n = _number(f"{where}.num", spec["num"], integer=True, minimum=1)
        return [float(x) for x in np.linspace(a, b, n)] if n > 1 else [a]
    step = _number(f"{where}.step", spec["step"])
    if step == 0.0 or (b - a) / step < 0:
        raise _err(f"{where}.step", step, "non-zero, with the sign of stop - start")
    n = math.floor((b - a) / step + 1e-9) + 1
    return [round(a + i * step, 12) for i in range(n)]


@dataclass(frozen=True)
class _Axis:
    name: str
    points: list[tuple[Any, dict[str, dict[str, Any]]]]  # (label value, changes)


def _axis(where: str, spec: Any, base: Mapping[str, Mapping[str, Any]]) -> _Axis:
    _check_keys(where, spec, AXIS_KEYS)
    if "cases" in spec:
        for k in ("param", "values", "grid", "relative"):
            if k in spec:
                raise StudyError(f"{where}: {k!r} cannot be combined with 'cases'")
        name = spec.get("name")
        if not isinstance(name, str) or not name:
            raise _err(f"{where}.name", name, "a column name (text) for the cases")
        cases = spec["cases"]
        if not isinstance(cases, dict) or not cases:
            raise _err(f"{where}.cases", cases, "a non-empty mapping {case name: changes}")
        return _Axis(
            name, [(str(c), _changes(f"{where}.cases.{c}", ch or {})) for c, ch in cases.items()]
        )
    if "param" not in spec:
        raise StudyError(f"{where}: an axis needs 'param' (with 'values' or 'grid') or 'cases'")
    section, pname = _param_key(f"{where}.param", spec["param"])
    name = spec.get("name", f"{section}.{pname}")
    if not isinstance(name, str) or not name:
        raise _err(f"{where}.name", name, "a column name (text)")
    if ("values" in spec) == ("grid" in spec):
        raise StudyError(f"{where}: give exactly one of 'values' or 'grid'")
    if "values" in spec:
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise _err(f"{where}.values", values, "a non-empty list")
    else:
        values = _grid(f"{where}.grid", spec["grid"])
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise _err(f"{where}.relative", relative, "true or false")
    points = []
    for v in values:
        actual = v
        if relative:
            actual = _number(f"{where}.values[]", v) * _base_value(base, section, pname)
        ch = _changes(f"{where}.values", {section: {pname: actual}})
        # The column holds the factor of a relative axis, else the value as the table types it.
        points.append((float(v) if relative else ch[section][pname], ch))
    return _Axis(name, points)


def _base_value(base: Mapping[str, Mapping[str, Any]], section: str, name: str) -> float:
    return float(base[section][name])


def _draw(spec: tuple[str, list[float]], rng: np.random.Generator) -> float | int:
    kind, (a, b) = spec
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "normal":
        return float(rng.normal(a, b))
    return int(rng.integers(int(a), int(b)))


def _random(where: str, spec: Any) -> tuple[int, dict[str, tuple[str, list[float], bool]]]:
    _check_keys(where, spec, RANDOM_KEYS)
    draws = _number(f"{where}.draws", spec.get("draws"), integer=True, minimum=1)
    params = spec.get("params")
    if not isinstance(params, dict) or not params:
        raise _err(f"{where}.params", params, "a mapping {section.parameter: distribution}")
    out: dict[str, tuple[str, list[float], bool]] = {}
    for key, dist in params.items():
        w = f"{where}.params.{key}"
        _param_key(w, key)
        allowed = [*DISTRIBUTIONS, "relative"]
        _check_keys(w, dist, allowed)
        kinds = [k for k in dist if k in DISTRIBUTIONS]
        if len(kinds) != 1:
            raise _err(
                w, dist, "one of " + ", ".join(f"{k}: {v}" for k, v in DISTRIBUTIONS.items())
            )
        kind = kinds[0]
        bounds = dist[kind]
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise _err(f"{w}.{kind}", bounds, DISTRIBUTIONS[kind])
        lo, hi = (_number(f"{w}.{kind}", b) for b in bounds)
        if kind != "normal" and not lo < hi:
            raise _err(f"{w}.{kind}", bounds, f"{DISTRIBUTIONS[kind]} with low < high")
        if kind == "normal" and hi < 0:
            raise _err(f"{w}.{kind}", bounds, "[mean, std] with std >= 0")
        relative = dist.get("relative", False)
        if not isinstance(relative, bool):
            raise _err(f"{w}.relative", relative, "true or false")
        out[str(key)] = (kind, [lo, hi], relative)
    return draws, out


def _table_defaults(plant_file: Path, controller_file: Path) -> dict[str, dict[str, Any]]:
    plant, imperfection, node = plant_setup(plant_file)
    ctrl = ControllerParams.from_ros_yaml(controller_file)
    return {
        "plant": plant.to_mapping(),
        "controller": ctrl.to_mapping(),
        "imperfection": {
            f.name: getattr(imperfection, f.name) for f in dataclasses.fields(imperfection)
        },
        "node": {f.name: getattr(node, f.name) for f in dataclasses.fields(node)},
    }


def _merge(
    base: Mapping[str, Mapping[str, Any]], *changes: Mapping[str, Mapping[str, Any]]
) -> dict[str, dict[str, Any]]:
    out = {s: dict(v) for s, v in base.items()}
    for ch in changes:
        for section, values in ch.items():
            out[section].update(values)
    return out


def task_id(spec: Mapping[str, Any]) -> str:
    """Identity of a task: hash of everything its result depends on."""
    text = json.dumps({"format": FORMAT_VERSION, **spec}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _seed_state(seed: int, *key: int) -> int:
    """A 63-bit integer from the study seed and a key, through numpy's SeedSequence."""
    state = np.random.SeedSequence(seed, spawn_key=key).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def _build(section: str, values: Mapping[str, Any]) -> Any:
    """The section's table from its flat values (sub-tables' keys dotted, ``model.k``)."""
    cls = SECTIONS[section]
    return cls(**coerce_mapping(cls, values))


def _plot(where: str, spec: Any, columns: Sequence[str], i: int, name: str) -> Plot:
    _check_keys(where, spec, PLOT_KEYS)
    kind = spec.get("kind")
    if kind not in PLOT_KINDS:
        raise _err(f"{where}.kind", kind, ", ".join(PLOT_KINDS))
    needed = {"heatmap": ("x", "y", "value"), "scatter": ("x", "y"), "line": ("x", "y")}[kind]
    for k in ("x", "y", "value", "facet", "group", "mask"):
        v = spec.get(k)
        if k in needed and v is None:
            raise StudyError(f"{where}: a {kind} needs {', '.join(needed)}; {k!r} is missing")
        if v is not None and v not in columns:
            raise _err(f"{where}.{k}", v, "an axis name or an output: " + ", ".join(columns))
    agg = spec.get("aggregate", "mean")
    if agg not in AGGREGATES:
        raise _err(f"{where}.aggregate", agg, ", ".join(AGGREGATES))
    file = spec.get("file", f"{name}-{i}.png")
    if not isinstance(file, str) or "/" in file or not file.endswith(".png"):
        raise _err(f"{where}.file", file, "a file name ending in .png (no folder)")
    return Plot(
        kind=kind,
        x=spec["x"],
        y=spec["y"],
        value=spec.get("value"),
        facet=spec.get("facet"),
        group=spec.get("group"),
        mask=spec.get("mask"),
        file=file,
        title=str(spec.get("title", "")),
        aggregate=agg,
    )


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and build every task (nothing is run).

    :raises StudyError: the first problem found, naming the key, its value and what is allowed.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise StudyError(f"cannot read study file {str(path)!r}: {exc}") from None
    doc = _check_keys(str(path), doc, TOP_KEYS)
    for k in ("study", "seed", "duration"):
        if k not in doc:
            raise StudyError(f"{path}: missing key {k!r} ({TOP_KEYS[k]})")
    name = doc["study"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise _err("study", name, TOP_KEYS["study"])
    seed = _number("seed", doc["seed"], integer=True, minimum=0)
    duration = _number("duration", doc["duration"], minimum=1e-3)
    cycles = _number("cycles", doc.get("cycles", 10), integer=True, minimum=1)

    def file_key(key: str, default: Path) -> Path:
        if key not in doc:
            return default
        f = (path.parent / str(doc[key])).resolve()
        if not f.is_file():
            raise _err(key, doc[key], f"an existing file (relative to {path.parent})")
        return f

    plant_file = file_key("plant_file", PLANT_YAML)
    controller_file = file_key("controller_file", CONTROLLER_YAML)
    try:
        defaults = _table_defaults(plant_file, controller_file)
    except ParameterError as exc:
        raise StudyError(f"parameter files: {exc}") from None
    base_changes = _changes("base", doc.get("base") or {})
    base = _merge(defaults, base_changes)
    axes_spec = doc.get("axes") or []
    if not isinstance(axes_spec, list):
        raise _err("axes", axes_spec, "a list of axes")
    axes = [_axis(f"axes[{i}]", a, base) for i, a in enumerate(axes_spec)]
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise _err("axes[].name", names, "distinct axis names")
    draws: int = 1
    dists: dict[str, tuple[str, list[float], bool]] = {}
    if "random" in doc:
        draws, dists = _random("random", doc["random"])
    outputs = doc.get("outputs", list(FIGURES))
    if not isinstance(outputs, list) or not outputs:
        raise _err("outputs", outputs, "a non-empty list of: " + ", ".join(FIGURES))
    for o in outputs:
        if o not in FIGURES:
            raise _err("outputs[]", o, ", ".join(FIGURES))
    steps = round(duration * float(base["node"]["rate_hz"]))

    tasks: list[Task] = []
    # The imperfection model's noise seed is the task's own unless the study sets it.
    seed_given = (
        any("seed" in ch.get("imperfection", {}) for a in axes for _, ch in a.points)
        or "imperfection.seed" in dists
        or "seed" in base_changes.get("imperfection", {})
    )
    combos: Iterator[tuple[tuple[Any, dict[str, dict[str, Any]]], ...]] = _product(axes)
    for combo in combos:
        for d in range(draws):
            index = len(tasks)
            labels: dict[str, Any] = {a.name: v for a, (v, _) in zip(axes, combo, strict=True)}
            drawn: dict[str, dict[str, Any]] = {}
            if dists:
                labels["draw"] = d
            params = _merge(base, *(ch for _, ch in combo))
            for key, (kind, bounds, relative) in dists.items():
                section, pname = key.split(".", 1)
                rng = np.random.default_rng(_seed_state(seed, 1, d, zlib.crc32(key.encode())))
                v = _draw((kind, bounds), rng)
                if relative:
                    v = float(v) * float(params[section][pname])
                try:
                    drawn.setdefault(section, {}).update(coerce_flat(SECTIONS[section], {pname: v}))
                except ParameterError as exc:
                    raise StudyError(f"random.params.{key} (draw {d}): {exc}") from None
                labels[key] = drawn[section][pname]
            params = _merge(params, drawn)
            if not seed_given:
                params["imperfection"]["seed"] = _seed_state(seed, 2, index)
                labels["imperfection.seed"] = params["imperfection"]["seed"]
            for section, values in params.items():
                try:
                    _build(section, values)
                except ParameterError as exc:
                    where = ", ".join(f"{k}={v!r}" for k, v in labels.items()) or "base"
                    raise StudyError(
                        f"task {index} ({where}), section {section!r}: {exc}"
                    ) from None
            spec = {"params": params, "steps": steps, "cycles": cycles, "outputs": outputs}
            tasks.append(Task(index, task_id(spec), labels, spec))
    axis_columns = (*names, *(["draw"] if dists else []), *dists)
    columns = [*axis_columns, *outputs]
    plots_spec = doc.get("plots") or []
    if not isinstance(plots_spec, list):
        raise _err("plots", plots_spec, "a list of plots")
    plots = [_plot(f"plots[{i}]", p, columns, i, name) for i, p in enumerate(plots_spec)]
    files = [p.file for p in plots]
    if len(set(files)) != len(files):
        raise _err("plots[].file", files, "distinct file names")
    return Study(
        name=name,
        path=path,
        seed=seed,
        duration=duration,
        cycles=cycles,
        outputs=tuple(outputs),
        tasks=tasks,
        axis_columns=tuple(axis_columns),
        plots=plots,
        description=str(doc.get("description", "")),
    )


def _product(
    axes: Sequence[_Axis],
) -> Iterator[tuple[tuple[Any, dict[str, dict[str, Any]]], ...]]:
    if not axes:
        yield ()
        return
    for point in axes[0].points:
        for rest in _product(axes[1:]):
            yield (point, *rest)


# ---- one task (runs on a worker) ----------------------------------------------------------------


def run_task(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Run one task: the lockstep closed loop, then the report's figures of merit.

    Never raises: a failure is returned as ``{"error": ..., "traceback": ...}`` so that it is
    recorded with the task's parameters and the other tasks go on.
    """
    t0 = time.process_time()
    try:
        p = spec["params"]
        tables = {s: _build(s, p[s]) for s in SECTIONS}
        plant = tables["plant"]
        run = run_lockstep_offline(
            plant,
            tables["imperfection"],
            tables["node"],
            tables["controller"],
            int(spec["steps"]),
        )
        data = ana.run_data_from_samples(run.samples, run.commands, run.events, plant)
        result = figures_of_merit(ana.analyse(data, cycles=int(spec["cycles"])), spec["outputs"])
    except Exception as exc:  # every failure is reported, none stops the study
        return {
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "cpu_s": time.process_time() - t0,
        }
    result["cpu_s"] = time.process_time() - t0
    return result


# ---- the result store (Parquet parts, one per finished task) ------------------------------------


class Store:
    """A study's output folder: ``parts/<task id>.parquet`` per finished task, ``failed/`` per
    failed one, ``results.parquet`` (every finished task of the study, in task order) at the end.
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.parts = out / "parts"
        self.failed = out / "failed"
        self.parts.mkdir(parents=True, exist_ok=True)
        self.failed.mkdir(parents=True, exist_ok=True)

    def done(self) -> set[str]:
        """Ids of the tasks whose results are on disk."""
        ids = {p.stem for p in self.parts.glob("*.parquet")}
        results = self.out / "results.parquet"
        if results.exists():
            import pyarrow.parquet as pq

            ids.update(pq.read_table(results, columns=["task_id"]).column("task_id").to_pylist())
        return ids

    def write(self, task: Task, result: Mapping[str, Any]) -> None:
        """Write one task's row (atomically: a killed study leaves no half file)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if "error" in result:
            record = {
                "task": task.index,
                "task_id": task.id,
                "labels": task.labels,
                "error": result["error"],
                "traceback": result["traceback"],
                "params": task.spec["params"],
            }
            tmp = self.failed / f".{task.id}.json.tmp"
            tmp.write_text(json.dumps(record, indent=1, default=repr) + "\n")
            os.replace(tmp, self.failed / f"{task.id}.json")
            return
        row = {"task": task.index, "task_id": task.id, **task.labels, **result}
        tmp = self.parts / f".{task.id}.parquet.tmp"
        pq.write_table(pa.Table.from_pylist([row]), tmp)
        os.replace(tmp, self.parts / f"{task.id}.parquet")
        (self.failed / f"{task.id}.json").unlink(missing_ok=True)

    def failures(self, ids: set[str]) -> list[dict[str, Any]]:
        """The failure records of the given task ids."""
        out = []
        for f in sorted(self.failed.glob("*.json")):
            if f.stem in ids:
                out.append(json.loads(f.read_text()))
        return sorted(out, key=lambda r: r["task"])

    def collect(self, study: Study) -> Any:
        """Every finished task of ``study`` as one table in task order, written to
        ``results.parquet``; the part files it holds are removed afterwards."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        wanted = {t.id: t for t in study.tasks}
        rows: dict[str, dict[str, Any]] = {}
        results = self.out / "results.parquet"
        if results.exists():
            for r in pq.read_table(results).to_pylist():
                rows[r["task_id"]] = r
        parts = sorted(self.parts.glob("*.parquet"))
        for p in parts:
            for r in pq.read_table(p).to_pylist():
                rows[r["task_id"]] = r
        keep = [rows[i] for i in sorted(rows, key=lambda i: rows[i]["task"]) if i in wanted]
        for r in keep:  # index as in this study (another study may have written the row)
            r["task"] = wanted[r["task_id"]].index
        keep.sort(key=lambda r: r["task"])
        table = pa.Table.from_pylist(keep) if keep else pa.table({"task": pa.array([], pa.int64())})
        tmp = self.out / ".results.parquet.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, results)
        for p in parts:
            p.unlink(missing_ok=True)
        return table


# ---- execution ----------------------------------------------------------------------------------


def _progress(total: int, initial: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="run",
        mininterval=1.0,
        disable=not enabled,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def _dashboard_available() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def _warm_up() -> None:
    import slidercrank_analysis.study  # noqa: F401 - the worker imports the task's modules once


def run_serial(todo: Sequence[Task], on_result: Callable[[Task, dict[str, Any]], None]) -> None:
    """Run the tasks one after the other in this process (``--serial``, no Dask)."""
    for task in todo:
        on_result(task, run_task(task.spec))


def run_dask(
    todo: Sequence[Task],
    on_result: Callable[[Task, dict[str, Any]], None],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    log: Callable[[str], None] = print,
    ready: Callable[[], None] = lambda: None,
) -> None:
    """Run the tasks on Dask distributed: an embedded LocalCluster (``workers`` processes, one
    thread each) or the cluster at ``scheduler`` (``tcp://HOST:PORT``).

    :param ready: called once the cluster is up, before the first task is submitted.
    """
    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        dashboard = ":0" if _dashboard_available() else None
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=dashboard,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        info = client.scheduler_info()
        where = scheduler or f"embedded LocalCluster ({workers} processes x 1 thread)"
        log(f"[study] Dask: {where}, {len(info['workers'])} workers")
        if "dashboard" in info.get("services", {}):
            log(f"[study] Dask dashboard: {client.dashboard_link}")
        elif _dashboard_available():
            log("[study] Dask dashboard unavailable (the scheduler serves none)")
        else:
            log("[study] Dask dashboard unavailable (bokeh is not installed)")
        client.run(_warm_up)  # imports on every worker, so runs/s excludes them
        ready()
        # A bounded window of tasks in flight: the scheduler holds a few per worker, not 10^5
        # task specs, and a stopped study loses only those.
        window = max(4, IN_FLIGHT_PER_WORKER * max(1, len(info["workers"])))
        pending = iter(todo)
        by_key: dict[str, Task] = {}

        def submit(n: int) -> list[Any]:
            futures = []
            for task in itertools.islice(pending, n):
                key = f"slidercrank-study-{task.id}"
                futures.append(client.submit(run_task, task.spec, key=key, pure=False))
                by_key[key] = task
            return futures

        running = as_completed(submit(window))
        for fut in running:
            task = by_key.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # a lost worker fails one task
                result = {"error": f"{type(exc).__name__}: {exc}", "traceback": ""}
            fut.release()
            on_result(task, result)
            for nxt in submit(1):
                running.add(nxt)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass
class Outcome:
    """What a study run did."""

    total: int
    skipped: int
    ran: int
    failed: list[dict[str, Any]]
    table: Any
    wall_s: float


def run_study(
    study: Study,
    out: Path,
    *,
    serial: bool = False,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> Outcome:
    """Run every task of ``study`` not yet in ``out``, writing each as it finishes."""
    store = Store(out)
    (out / "study.yaml").write_text(study.path.read_text(encoding="utf-8"))
    done = store.done()
    todo = [t for t in study.tasks if t.id not in done]
    skipped = len(study.tasks) - len(todo)
    log(
        f"[study] {study.name}: {len(study.tasks)} tasks of {study.duration:g} s, "
        f"{skipped} already done, {len(todo)} to run -> {out}"
    )
    bar = _progress(len(study.tasks), skipped, study.name, progress)
    failed_now = 0

    def on_result(task: Task, result: dict[str, Any]) -> None:
        nonlocal failed_now
        store.write(task, result)
        if "error" in result:
            failed_now += 1
            bar.write(f"[study] task {task.index} failed ({task.labels}): {result['error']}")
        bar.update(1)

    t0 = time.monotonic()

    def ready() -> None:  # runs/s without the cluster's start-up
        nonlocal t0
        t0 = time.monotonic()
        bar.reset(len(study.tasks))
        bar.update(skipped)

    try:
        if todo:
            if serial:
                run_serial(todo, on_result)
            else:
                run_dask(
                    todo,
                    on_result,
                    workers=workers,
                    scheduler=scheduler,
                    log=bar.write,
                    ready=ready,
                )
    finally:
        bar.close()
    wall = time.monotonic() - t0
    table = store.collect(study)
    ids = {t.id for t in study.tasks}
    failed = store.failures(ids - set(table.column("task_id").to_pylist()))
    return Outcome(len(study.tasks), skipped, len(todo), failed, table, wall)


# ---- figures ------------------------------------------------------------------------------------


def _aggregate(values: Sequence[float], how: str) -> float:
    a = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if not a.size:
        return math.nan
    reduce: dict[str, Callable[[Any], Any]] = {"mean": np.mean, "min": np.min, "max": np.max}
    return float(reduce[how](a))


def _unit(column: str) -> str:
    if column in FIGURES and FIGURES[column][1]:
        return f" [{FIGURES[column][1]}]"
    return ""


def plot_study(study: Study, table: Any, folder: Path) -> list[Path]:
    """Draw the study's ``plots`` from its results table into ``folder`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    rows = table.to_pylist()
    written = []
    for spec in study.plots:

        def val(r: dict[str, Any], col: str | None) -> Any:
            v = r.get(col) if col else None
            if isinstance(v, bool):
                return float(v)
            return v

        def masked(r: dict[str, Any], v: Any, mask: str | None = spec.mask) -> Any:
            return v if mask is None or r.get(mask) else math.nan

        facets = [None] if spec.facet is None else list(dict.fromkeys(r[spec.facet] for r in rows))
        n = len(facets)
        ncol = min(n, 4)
        nrow = math.ceil(n / ncol)
        fig, axs = plt.subplots(
            nrow,
            ncol,
            figsize=(max(6.4, 4.2 * ncol), 3.6 * nrow),
            squeeze=False,
            constrained_layout=True,
        )
        vmin = vmax = None
        if spec.kind == "heatmap":
            vals = [masked(r, val(r, spec.value)) for r in rows]
            finite = [v for v in vals if v is not None and np.isfinite(v)]
            vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
        for i, facet in enumerate(facets):
            ax = axs[i // ncol][i % ncol]
            sub = [r for r in rows if spec.facet is None or r[spec.facet] == facet]
            if spec.kind == "heatmap":
                xs, xpos = _levels([r[spec.x] for r in sub])
                ys, ypos = _levels([r[spec.y] for r in sub])
                grid = np.full((len(ys), len(xs)), np.nan)
                for iy, yv in enumerate(ys):
                    for ix, xv in enumerate(xs):
                        cell = [
                            masked(r, val(r, spec.value))
                            for r in sub
                            if r[spec.x] == xv and r[spec.y] == yv
                        ]
                        grid[iy, ix] = _aggregate(cell, spec.aggregate)
                im = ax.imshow(
                    grid,
                    origin="lower",
                    aspect="auto",
                    vmin=vmin,
                    vmax=vmax,
                    cmap="viridis",
                    extent=_extent(xpos, ypos),
                )
                _ticks(ax, xs, xpos, ys, ypos)
                if len(xs) * len(ys) <= 100:
                    for iy, yp in enumerate(ypos):
                        for ix, xp in enumerate(xpos):
                            if np.isfinite(grid[iy, ix]):
                                ax.text(
                                    xp,
                                    yp,
                                    f"{grid[iy, ix]:.3g}",
                                    ha="center",
                                    va="center",
                                    fontsize=6,
                                    color="w",
                                )
                fig.colorbar(im, ax=ax, label=f"{spec.value}{_unit(spec.value or '')}")
            elif spec.kind == "scatter":
                c = [masked(r, val(r, spec.group)) if spec.group else None for r in sub]
                x = [masked(r, val(r, spec.x)) for r in sub]
                y = [masked(r, val(r, spec.y)) for r in sub]
                sc = ax.scatter(x, y, c=c if spec.group else None, s=9, cmap="viridis")
                if spec.group:
                    fig.colorbar(sc, ax=ax, label=spec.group + _unit(spec.group))
            else:
                groups = [None] if spec.group is None else sorted({r[spec.group] for r in sub})
                for g in groups:
                    gs = [r for r in sub if spec.group is None or r[spec.group] == g]
                    xs, xpos = _levels([r[spec.x] for r in gs])
                    ys = [
                        _aggregate(
                            [masked(r, val(r, spec.y)) for r in gs if r[spec.x] == xv],
                            spec.aggregate,
                        )
                        for xv in xs
                    ]
                    label = None if g is None else f"{spec.group}={g}"
                    ax.plot(xpos, ys, "o-", ms=3, label=label)
                    if isinstance(xs[0], str):
                        ax.set_xticks(xpos, xs, rotation=30, fontsize=7)
                if spec.group is not None:
                    ax.legend(fontsize=7)
            ax.set_xlabel(spec.x + _unit(spec.x))
            ax.set_ylabel(spec.y + _unit(spec.y))
            ax.set_title(f"{spec.facet} = {facet}" if spec.facet else spec.title, fontsize=9)
        for j in range(n, nrow * ncol):
            axs[j // ncol][j % ncol].set_visible(False)
        if spec.facet and spec.title:
            fig.suptitle(spec.title, fontsize=10)
        path = folder / spec.file
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _levels(values: Sequence[Any]) -> tuple[list[Any], list[float]]:
    """Distinct values and their plot positions: numbers sorted at their value, text (case
    names) in the order of the study at 0, 1, 2 ..."""
    if any(isinstance(v, str) for v in values):
        levels = list(dict.fromkeys(values))
        return levels, [float(i) for i in range(len(levels))]
    levels = sorted(set(values))
    return levels, [float(v) for v in levels]


def _ticks(
    ax: Any, xs: Sequence[Any], xpos: Sequence[float], ys: Sequence[Any], ypos: Sequence[float]
) -> None:
    if isinstance(xs[0], str):
        ax.set_xticks(xpos, xs, rotation=30, fontsize=7)
    if isinstance(ys[0], str):
        ax.set_yticks(ypos, ys, fontsize=7)


def _extent(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float, float, float]:
    def edges(v: Sequence[float]) -> tuple[float, float]:
        if len(v) == 1:
            return v[0] - 0.5, v[0] + 0.5
        h = 0.5 * (v[-1] - v[0]) / (len(v) - 1)
        return v[0] - h, v[-1] + h

    x0, x1 = edges(xs)
    y0, y1 = edges(ys)
    return x0, x1, y0, y1


# ---- command line -------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """``slidercrank-study STUDY.yaml``: validate, run (resuming), write results and figures."""
    ap = argparse.ArgumentParser(
        prog="slidercrank-study",
        description="Run a study (sweeps, robustness maps) of offline lockstep runs on Dask.",
    )
    ap.add_argument("study", type=Path, help="study YAML file")
    ap.add_argument("--out", type=Path, default=None, help="output folder (runs/studies/NAME)")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    ap.add_argument("--scheduler", default=None, help="existing Dask cluster, tcp://HOST:PORT")
    ap.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    ap.add_argument("--figures", type=Path, default=None, help="folder for the PNGs (--out)")
    ap.add_argument("--check", action="store_true", help="validate and count the tasks only")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers = {args.workers} must be at least 1")
    if args.serial and args.scheduler:
        ap.error("--serial and --scheduler exclude each other")
    try:
        study = load_study(args.study)
    except StudyError as exc:
        print(f"slidercrank-study: {args.study}: {exc}", file=sys.stderr)
        return 1
    if args.check:
        print(f"{study.name}: valid, {len(study.tasks)} tasks of {study.duration:g} s")
        return 0
    out = args.out or Path("runs") / "studies" / study.name
    outcome = run_study(
        study,
        out,
        serial=args.serial,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
    )
    now = "nothing to run"
    if outcome.ran:
        rate = outcome.ran / outcome.wall_s if outcome.wall_s > 0 else math.inf
        now = f"{outcome.ran} run now in {outcome.wall_s:.1f} s, {rate:.2f} runs/s"
    print(
        f"[study] {study.name}: {outcome.table.num_rows}/{outcome.total} tasks have results "
        f"({now}; {outcome.skipped} from before) -> {out / 'results.parquet'}"
    )
    if study.plots and outcome.table.num_rows:
        for p in plot_study(study, outcome.table, args.figures or out):
            print(f"[study] figure: {p}")
    if outcome.failed:
        print(f"[study] {len(outcome.failed)} task(s) failed:", file=sys.stderr)
        for f in outcome.failed:
            print(f"  task {f['task']} {f['labels']}: {f['error']}", file=sys.stderr)
        print(f"  (parameters and tracebacks: {out / 'failed'})", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
