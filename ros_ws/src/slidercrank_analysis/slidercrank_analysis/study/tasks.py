"""A study's tasks: its file read, validated and expanded (axes x draws), nothing run.

Deterministic: every random number comes from a ``numpy.random.SeedSequence`` of the study seed
and the draw or task index (never from a worker), so serial, one-worker and many-worker runs give
bit-identical tables; a task's id is the hash of everything its result depends on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slidercrank_analysis.lockstep import plant_setup
from slidercrank_analysis.study.spec import (
    FIGURES,
    MAX_DURATION_S,
    SECTIONS,
    TOP_KEYS,
    Study,
    StudyError,
    Task,
    axes_product,
    build_table,
    check_keys,
    draw_value,
    not_allowed,
    parse_axis,
    parse_changes,
    parse_number,
    parse_plot,
    parse_random,
    read_yaml,
)
from slidercrank_controller.control_params import DEFAULT_YAML as CONTROLLER_YAML
from slidercrank_controller.control_params import ControllerParams
from slidercrank_interface.table import ParameterError, coerce_flat

#: The plant node's parameter file in the source tree (physics, node and imperfection tables).
PLANT_YAML = Path(__file__).resolve().parents[3] / "slidercrank_plant" / "config" / "plant.yaml"

#: The shipped study files (move with this module: config/studies/ of its package).
STUDIES_DIR = Path(__file__).resolve().parents[2] / "config" / "studies"

#: Bumped when the figures or the loop change meaning, so old part files are not reused.
FORMAT_VERSION = 1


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


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and build every task (nothing is run).

    :raises StudyError: the first problem found, naming the key, its value and what is allowed.
    """
    path = Path(path)
    try:
        doc = read_yaml(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise StudyError(f"cannot read study file {str(path)!r}: {exc}") from None
    doc = check_keys(str(path), doc, TOP_KEYS)
    for k in ("study", "seed", "duration"):
        if k not in doc:
            raise StudyError(f"{path}: missing key {k!r} ({TOP_KEYS[k]})")
    name = doc["study"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise not_allowed("study", name, TOP_KEYS["study"])
    seed = parse_number("seed", doc["seed"], integer=True, minimum=0)
    duration = parse_number(
        "duration", doc["duration"], minimum=1e-3, maximum=MAX_DURATION_S, what=TOP_KEYS["duration"]
    )
    cycles = parse_number("cycles", doc.get("cycles", 10), integer=True, minimum=1)

    def file_key(key: str, default: Path) -> Path:
        if key not in doc:
            return default
        f = (path.parent / str(doc[key])).resolve()
        if not f.is_file():
            raise not_allowed(key, doc[key], f"an existing file (relative to {path.parent})")
        return f

    plant_file = file_key("plant_file", PLANT_YAML)
    controller_file = file_key("controller_file", CONTROLLER_YAML)
    try:
        defaults = _table_defaults(plant_file, controller_file)
    except ParameterError as exc:
        raise StudyError(f"parameter files: {exc}") from None
    base_changes = parse_changes("base", doc.get("base") or {})
    base = _merge(defaults, base_changes)
    axes_spec = doc.get("axes") or []
    if not isinstance(axes_spec, list):
        raise not_allowed("axes", axes_spec, "a list of axes")
    axes = [parse_axis(f"axes[{i}]", a, base) for i, a in enumerate(axes_spec)]
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise not_allowed("axes[].name", names, "distinct axis names")
    draws: int = 1
    dists: dict[str, tuple[str, list[float], bool]] = {}
    if "random" in doc:
        draws, dists = parse_random("random", doc["random"])
    outputs = doc.get("outputs", list(FIGURES))
    if not isinstance(outputs, list) or not outputs:
        raise not_allowed("outputs", outputs, "a non-empty list of: " + ", ".join(FIGURES))
    for o in outputs:
        if o not in FIGURES:
            raise not_allowed("outputs[]", o, ", ".join(FIGURES))
    steps = round(duration * float(base["node"]["rate_hz"]))

    tasks: list[Task] = []
    first_of: dict[str, int] = {}  # task id -> index: two equal runs would be one row
    # The imperfection model's noise seed is the task's own unless the study sets it.
    seed_given = (
        any("seed" in ch.get("imperfection", {}) for a in axes for _, ch in a.points)
        or "imperfection.seed" in dists
        or "seed" in base_changes.get("imperfection", {})
    )
    combos: Iterator[tuple[tuple[Any, dict[str, dict[str, Any]]], ...]] = axes_product(axes)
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
                v = draw_value((kind, bounds), rng)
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
                    build_table(section, values)
                except ParameterError as exc:
                    where = ", ".join(f"{k}={v!r}" for k, v in labels.items()) or "base"
                    raise StudyError(
                        f"task {index} ({where}), section {section!r}: {exc}"
                    ) from None
            spec = {"params": params, "steps": steps, "cycles": cycles, "outputs": outputs}
            tid = task_id(spec)
            if tid in first_of:
                other = tasks[first_of[tid]]
                raise StudyError(
                    f"tasks {other.index} ({other.labels}) and {index} ({labels}) are the same "
                    "run (the same parameters): give each axis point and case different changes"
                )
            first_of[tid] = index
            tasks.append(Task(index, tid, labels, spec))
    axis_columns = (*names, *(["draw"] if dists else []), *dists)
    columns = [*axis_columns, *outputs]
    plots_spec = doc.get("plots") or []
    if not isinstance(plots_spec, list):
        raise not_allowed("plots", plots_spec, "a list of plots")
    plots = [parse_plot(f"plots[{i}]", p, columns, i, name) for i, p in enumerate(plots_spec)]
    files = [p.file for p in plots]
    if len(set(files)) != len(files):
        raise not_allowed("plots[].file", files, "distinct file names")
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
