"""What a study file may say: its sections, keys, figures of merit and their validation.

The YAML file (``docs/studies.md`` describes it) names fixed changes (``base``), a cartesian
product of ``axes`` (grids, value lists or named cases) and seeded ``random`` draws over the four
parameter tables the graph is configured with: ``plant``
(:class:`~slidercrank_model.physical_params.PlantParams`), ``controller``
(:class:`~slidercrank_controller.control_params.ControllerParams`), ``imperfection``
(:class:`~slidercrank_model.imperfection.ImperfectionParams`) and ``node``
(:class:`~slidercrank_plant.plant_config.PlantNodeParams`: start state, force limit). Every
value is checked by those tables; :mod:`.tasks` builds the tasks.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slidercrank_analysis.analysis import Analysis
from slidercrank_controller.control_params import ControllerParams
from slidercrank_interface.table import ParameterError, coerce_flat, coerce_mapping
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams, parameter_specs
from slidercrank_plant.plant_config import PlantNodeParams

#: Parameter sections of a study and the table that validates each.
SECTIONS: dict[str, type] = {
    "plant": PlantParams,
    "controller": ControllerParams,
    "imperfection": ImperfectionParams,
    "node": PlantNodeParams,
}


#: Longest mechanism time of one task [s]: a task is the unit of progress and of what a stopped
#: study loses, so it stays minutes of CPU at most (a longer run is a study of its own axes).
MAX_DURATION_S = 600.0


class StudyError(ValueError):
    """The study file is invalid; the message names the key, the value and what is allowed."""


# ---- figures of merit (from the report's analysis, nothing recomputed here) ---------------------


def _fig(get: Callable[[Analysis], Any], unit: str, doc: str) -> tuple[Any, str, str]:
    return get, unit, doc


#: Output name -> (extractor from :class:`analysis.Analysis`, unit, meaning).
FIGURES: dict[str, tuple[Callable[[Analysis], Any], str, str]] = {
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
    "rotation_direction": _fig(
        lambda a: a.onset.direction, "", "at onset: +1 counter-clockwise, -1 clockwise, 0 none"
    ),
}


def figures_of_merit(analysis: Analysis, names: Iterable[str]) -> dict[str, Any]:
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
    "duration": f"mechanism time of each run [s], > 0 and <= {MAX_DURATION_S:g}",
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


def not_allowed(where: str, value: Any, allowed: str) -> StudyError:
    """The error for ``where = value``: names the key, the value and what is allowed."""
    return StudyError(f"{where} = {value!r} is not allowed; allowed: {allowed}")


def check_keys(where: str, mapping: Any, allowed: Iterable[str]) -> dict[str, Any]:
    """``mapping`` when it is a mapping of allowed keys only.

    :raises StudyError: not a mapping, or an unknown key.
    """
    allowed = list(allowed)
    if not isinstance(mapping, dict):
        raise not_allowed(where, mapping, f"a mapping with keys {', '.join(allowed)}")
    for key in mapping:
        if key not in allowed:
            raise StudyError(
                f"{where}: unknown key {key!r} (= {mapping[key]!r}); allowed: {', '.join(allowed)}"
            )
    return mapping


#: A number as YAML 1.2 writes it; YAML 1.1 (PyYAML) reads ``1e9`` (no dot) as text.
_NUMBER_TEXT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def parse_number(
    where: str,
    value: Any,
    *,
    integer: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    what: str = "",
) -> Any:
    """A number (an integer with ``integer``), finite, within ``[minimum, maximum]``.

    :param what: the allowed values in words for the error (default: built from the bounds).
    """
    if not integer and isinstance(value, str) and _NUMBER_TEXT.fullmatch(value.strip()):
        value = float(value)
    ok = not isinstance(value, bool) and isinstance(value, int if integer else (int, float))
    kind = "an integer" if integer else "a number"
    if not what:
        lo = f" >= {minimum:g}" if minimum is not None else ""
        hi = f"{' and' if lo else ''} <= {maximum:g}" if maximum is not None else ""
        what = f"{kind}{lo}{hi}" if lo or hi else ("an integer" if integer else "a finite number")
    if not ok or (not integer and not math.isfinite(value)):
        raise not_allowed(where, value, what)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise not_allowed(where, value, what)
    return int(value) if integer else float(value)


class _UniqueKeyLoader(yaml.SafeLoader):  # type: ignore[misc]  # yaml is untyped
    """PyYAML's safe loader, refusing a key given twice in one mapping (it keeps the last)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        line = key_node.start_mark.line + 1
        if key in seen:
            raise StudyError(
                f"line {line}: key {key!r} given twice in one mapping (first on line "
                f"{seen[key]}); each key (case name, parameter, section) once"
            )
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def read_yaml(text: str) -> Any:
    """A study file's YAML, each key of a mapping at most once (:class:`StudyError` else)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)


def _param_key(where: str, key: Any) -> tuple[str, str]:
    """'section.parameter' checked against the section's table."""
    text = str(key)
    section, _, name = text.partition(".")
    if section not in SECTIONS or not name:
        raise not_allowed(
            where, key, f"'section.parameter' with section one of {', '.join(SECTIONS)}"
        )
    names = [s.name for s in parameter_specs(SECTIONS[section])]
    if name not in names:
        raise StudyError(
            f"{where}: unknown parameter {name!r} of section {section!r} "
            f"({SECTIONS[section].__name__}); allowed: {', '.join(names)}"
        )
    return section, name


def parse_changes(where: str, value: Any) -> dict[str, dict[str, Any]]:
    """``{section: {parameter: value}}`` (or ``{'section.parameter': value}``), types checked."""
    if not isinstance(value, dict):
        raise not_allowed(where, value, "a mapping {section: {parameter: value}}")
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
                raise not_allowed(f"{where}.{key}", v, "a mapping {parameter: value}")
            items = v
        try:
            coerced = coerce_flat(SECTIONS[section], items)
        except ParameterError as exc:
            raise StudyError(f"{where}.{section}: {exc}") from None
        out.setdefault(section, {}).update(coerced)
    return out


def _grid(where: str, spec: Any) -> list[float]:
    check_keys(where, spec, GRID_KEYS)
    for k in ("start", "stop"):
        if k not in spec:
            raise StudyError(
                f"{where}: missing key {k!r}; a grid needs start, stop and num or step"
            )
    a = parse_number(f"{where}.start", spec["start"])
    b = parse_number(f"{where}.stop", spec["stop"])
    if ("num" in spec) == ("step" in spec):
        raise not_allowed(where, spec, "exactly one of 'num' (points, inclusive) or 'step'")
    if "num" in spec:
        n = parse_number(f"{where}.num", spec["num"], integer=True, minimum=1)
        return [float(x) for x in np.linspace(a, b, n)] if n > 1 else [a]
    step = parse_number(f"{where}.step", spec["step"])
    if step == 0.0 or (b - a) / step < 0:
        raise not_allowed(f"{where}.step", step, "non-zero, with the sign of stop - start")
    n = math.floor((b - a) / step + 1e-9) + 1
    return [round(a + i * step, 12) for i in range(n)]


@dataclass(frozen=True)
class Axis:
    """One axis of a study: its column name and its points (label value, changes)."""

    name: str
    points: list[tuple[Any, dict[str, dict[str, Any]]]]  # (label value, changes)


def parse_axis(where: str, spec: Any, base: Mapping[str, Mapping[str, Any]]) -> Axis:
    """One ``axes`` entry (a parameter with values or a grid, or named cases).

    :param base: the study's base values (a relative axis multiplies them).
    """
    check_keys(where, spec, AXIS_KEYS)
    if "cases" in spec:
        for k in ("param", "values", "grid", "relative"):
            if k in spec:
                raise StudyError(f"{where}: {k!r} cannot be combined with 'cases'")
        name = spec.get("name")
        if not isinstance(name, str) or not name:
            raise not_allowed(f"{where}.name", name, "a column name (text) for the cases")
        cases = spec["cases"]
        if not isinstance(cases, dict) or not cases:
            raise not_allowed(f"{where}.cases", cases, "a non-empty mapping {case name: changes}")
        return Axis(
            name,
            [(str(c), parse_changes(f"{where}.cases.{c}", ch or {})) for c, ch in cases.items()],
        )
    if "param" not in spec:
        raise StudyError(f"{where}: an axis needs 'param' (with 'values' or 'grid') or 'cases'")
    section, pname = _param_key(f"{where}.param", spec["param"])
    name = spec.get("name", f"{section}.{pname}")
    if not isinstance(name, str) or not name:
        raise not_allowed(f"{where}.name", name, "a column name (text)")
    if ("values" in spec) == ("grid" in spec):
        raise StudyError(f"{where}: give exactly one of 'values' or 'grid'")
    if "values" in spec:
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise not_allowed(f"{where}.values", values, "a non-empty list")
    else:
        values = _grid(f"{where}.grid", spec["grid"])
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise not_allowed(f"{where}.relative", relative, "true or false")
    points = []
    for v in values:
        actual = v
        if relative:
            actual = parse_number(f"{where}.values[]", v) * _base_value(base, section, pname)
        ch = parse_changes(f"{where}.values", {section: {pname: actual}})
        # The column holds the factor of a relative axis, else the value as the table types it.
        points.append((float(v) if relative else ch[section][pname], ch))
    return Axis(name, points)


def _base_value(base: Mapping[str, Mapping[str, Any]], section: str, name: str) -> float:
    return float(base[section][name])


def draw_value(spec: tuple[str, list[float]], rng: np.random.Generator) -> float | int:
    """One draw of a distribution ``(kind, [a, b])`` (see :data:`DISTRIBUTIONS`)."""
    kind, (a, b) = spec
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "normal":
        return float(rng.normal(a, b))
    return int(rng.integers(int(a), int(b)))


def parse_random(where: str, spec: Any) -> tuple[int, dict[str, tuple[str, list[float], bool]]]:
    """The ``random`` section: the number of draws and each parameter's distribution."""
    check_keys(where, spec, RANDOM_KEYS)
    draws = parse_number(f"{where}.draws", spec.get("draws"), integer=True, minimum=1)
    params = spec.get("params")
    if not isinstance(params, dict) or not params:
        raise not_allowed(f"{where}.params", params, "a mapping {section.parameter: distribution}")
    out: dict[str, tuple[str, list[float], bool]] = {}
    for key, dist in params.items():
        w = f"{where}.params.{key}"
        _param_key(w, key)
        allowed = [*DISTRIBUTIONS, "relative"]
        check_keys(w, dist, allowed)
        kinds = [k for k in dist if k in DISTRIBUTIONS]
        if len(kinds) != 1:
            raise not_allowed(
                w, dist, "one of " + ", ".join(f"{k}: {v}" for k, v in DISTRIBUTIONS.items())
            )
        kind = kinds[0]
        bounds = dist[kind]
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise not_allowed(f"{w}.{kind}", bounds, DISTRIBUTIONS[kind])
        lo, hi = (parse_number(f"{w}.{kind}", b) for b in bounds)
        if kind != "normal" and not lo < hi:
            raise not_allowed(f"{w}.{kind}", bounds, f"{DISTRIBUTIONS[kind]} with low < high")
        if kind == "normal" and hi < 0:
            raise not_allowed(f"{w}.{kind}", bounds, "[mean, std] with std >= 0")
        relative = dist.get("relative", False)
        if not isinstance(relative, bool):
            raise not_allowed(f"{w}.relative", relative, "true or false")
        out[str(key)] = (kind, [lo, hi], relative)
    return draws, out


def build_table(section: str, values: Mapping[str, Any]) -> Any:
    """The section's table from its flat values (sub-tables' keys dotted, ``model.k``)."""
    cls = SECTIONS[section]
    return cls(**coerce_mapping(cls, values))


def parse_plot(where: str, spec: Any, columns: Sequence[str], i: int, name: str) -> Plot:
    """One ``plots`` entry, its columns checked against the study's ``columns``."""
    check_keys(where, spec, PLOT_KEYS)
    kind = spec.get("kind")
    if kind not in PLOT_KINDS:
        raise not_allowed(f"{where}.kind", kind, ", ".join(PLOT_KINDS))
    needed = {"heatmap": ("x", "y", "value"), "scatter": ("x", "y"), "line": ("x", "y")}[kind]
    for k in ("x", "y", "value", "facet", "group", "mask"):
        v = spec.get(k)
        if k in needed and v is None:
            raise StudyError(f"{where}: a {kind} needs {', '.join(needed)}; {k!r} is missing")
        if v is not None and v not in columns:
            raise not_allowed(f"{where}.{k}", v, "an axis name or an output: " + ", ".join(columns))
    agg = spec.get("aggregate", "mean")
    if agg not in AGGREGATES:
        raise not_allowed(f"{where}.aggregate", agg, ", ".join(AGGREGATES))
    file = spec.get("file", f"{name}-{i}.png")
    if not isinstance(file, str) or "/" in file or not file.endswith(".png"):
        raise not_allowed(f"{where}.file", file, "a file name ending in .png (no folder)")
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


def axes_product(
    axes: Sequence[Axis],
) -> Iterator[tuple[tuple[Any, dict[str, dict[str, Any]]], ...]]:
    """Every combination of the axes' points, the first axis outermost."""
    if not axes:
        yield ()
        return
    for point in axes[0].points:
        for rest in axes_product(axes[1:]):
            yield (point, *rest)
