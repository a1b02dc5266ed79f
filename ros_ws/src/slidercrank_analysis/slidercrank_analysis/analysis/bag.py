"""A :class:`~slidercrank_analysis.analysis.data.RunData` from a bag (through
:func:`slidercrank_bag.baglib.read_bag`) or from its decoded topic arrays."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slidercrank_analysis.analysis.data import (
    CommandArrays,
    FloatArray,
    IntArray,
    RunData,
    SampleArrays,
    StatusArrays,
    TurningPointArrays,
)
from slidercrank_interface.names import (
    CRANK_JOINT,
    DEFAULT_NAMESPACE,
    PISTON_JOINT,
    TOPIC_ACTUATOR_COMMAND,
    TOPIC_CONTROLLER_STATUS,
    TOPIC_JOINT_STATES,
    TOPIC_PLANT_STATUS,
    TOPIC_ROD_LOAD,
    TOPIC_TURNING_POINT,
)
from slidercrank_model.params import PlantParams

#: The topics of the graph the analysis decodes (relative to the namespace).
RUN_TOPICS = (
    TOPIC_JOINT_STATES, TOPIC_ROD_LOAD, TOPIC_ACTUATOR_COMMAND, TOPIC_TURNING_POINT,
    TOPIC_PLANT_STATUS, TOPIC_CONTROLLER_STATUS,
)  # fmt: skip


def _status(arrays: Any, t0_ns: int, text: Mapping[str, str] | None = None) -> StatusArrays:
    t = (arrays.stamp_ns - t0_ns) / 1e9
    return StatusArrays(t=t, fields=dict(arrays.fields), text=dict(text or {}))


def run_data_from_arrays(
    arrays: Mapping[str, Any],
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    custom_data: Mapping[str, str] | None = None,
    recorder_summary: dict[str, Any] | None = None,
    plant_text: Mapping[str, str] | None = None,
) -> RunData:
    """A :class:`RunData` from :func:`slidercrank_bag.baglib.read_bag`'s topic arrays.

    JointState and WrenchStamped are paired by header stamp (a sample is one stamp on both); a
    stamp present on only one of them (a message the recorder missed) is left out of the samples
    and shows in the per-topic counts.

    :param arrays: ``{topic: TopicArrays}``; needs at least the joint-state and rod-load topics.
    :param params: mechanism parameters (Table 1 by default).
    :param namespace: namespace of the graph's topics.
    :param plant_text: text fields of the last plant status (``clock_mode``), which baglib's
        numeric columns leave out.
    """
    ns = namespace.rstrip("/")
    js_topic, rl_topic = f"{ns}/{TOPIC_JOINT_STATES}", f"{ns}/{TOPIC_ROD_LOAD}"
    js, rl = arrays.get(js_topic), arrays.get(rl_topic)
    if js is None or rl is None:
        raise KeyError(f"the bag lacks {js_topic} or {rl_topic}; it has {sorted(arrays)}")
    common, i_js, i_rl = np.intersect1d(js.stamp_ns, rl.stamp_ns, return_indices=True)
    # Times count from the first sample (a realtime run is stamped with the wall clock; in
    # lockstep the first sample is stamped 0 and nothing changes). ns / 1e9 as the controller
    # rebuilds sample times, so a lockstep bag and the offline loop agree to the bit.
    t0_ns = int(common[0]) if common.size else 0
    t0 = t0_ns / 1e9

    def rel(stamp_ns: IntArray) -> FloatArray:
        return (stamp_ns - t0_ns) / 1e9

    samples = SampleArrays(
        t=rel(common),
        theta=js[f"position.{CRANK_JOINT}"][i_js],
        theta_dot=js[f"velocity.{CRANK_JOINT}"][i_js],
        x_p=js[f"position.{PISTON_JOINT}"][i_js],
        v_p=js[f"velocity.{PISTON_JOINT}"][i_js],
        force=js[f"effort.{PISTON_JOINT}"][i_js],
        rod_load_x=rl["force.x"][i_rl],
        rod_load_y=rl["force.y"][i_rl],
    )
    tps = None
    if (a := arrays.get(f"{ns}/{TOPIC_TURNING_POINT}")) is not None and len(a):
        order = np.argsort(a["time"], kind="stable")
        freq = a["frequency"][order]
        tps = TurningPointArrays(
            t=a["time"][order] - t0,
            side=a["side"][order].astype(np.int64),
            x_p=a["piston_position"][order],
            theta=a["crank_angle"][order],
            rod_load=a["rod_load"][order],
            rod_load_x=a["rod_load_x"][order],
            frequency=np.where(freq > 0.0, freq, np.nan),
            rotating=a["rotating"][order] > 0.5,
            pulse_positive=a["pulse_height_positive"][order],
            pulse_negative=a["pulse_height_negative"][order],
            source="events",
        )
    commands = None
    if (a := arrays.get(f"{ns}/{TOPIC_ACTUATOR_COMMAND}")) is not None and len(a):
        order = np.argsort(a["sample_stamp"], kind="stable")
        commands = CommandArrays(
            t=rel(a.stamp_ns[order]),
            sample_t=a["sample_stamp"][order] - t0,
            sequence=a["sequence"][order].astype(np.int64),
            force=a["force"][order],
        )
    ps = arrays.get(f"{ns}/{TOPIC_PLANT_STATUS}")
    cs = arrays.get(f"{ns}/{TOPIC_CONTROLLER_STATUS}")
    stamps = {
        t: arrays[t].stamp_ns
        for t in (
            f"{ns}/{TOPIC_JOINT_STATES}",
            f"{ns}/{TOPIC_ROD_LOAD}",
            f"{ns}/{TOPIC_ACTUATOR_COMMAND}",
        )
        if t in arrays
    }
    return RunData(
        samples=samples,
        params=params if params is not None else PlantParams(),
        turning_points=tps,
        commands=commands,
        plant_status=_status(ps, t0_ns, plant_text) if ps is not None and len(ps) else None,
        controller_status=_status(cs, t0_ns) if cs is not None and len(cs) else None,
        recorded={t: len(a) for t, a in arrays.items()},
        topic_stamps=stamps,
        time_origin_ns=t0_ns,
        namespace=namespace,
        recorder_summary=recorder_summary,
        custom_data=dict(custom_data or {}),
    )


def run_data_from_bag(
    bag_dir: Path | str,
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    progress: Callable[[int, int], None] | None = None,
) -> RunData:
    """Read a bag of a run (see :func:`run_data_from_arrays`).

    Every topic is counted; only the graph's own topics are decoded (``/clock``,
    ``/diagnostics`` and ``/rosout`` are counted from the bag's summary, not read). The
    mechanism parameters are, in order: ``params``, the plant's parameter file attached to the
    bag by the runner (``--run-config``), Table 1.

    :param progress: ``progress(done, total)`` while reading (baglib's callback).
    """
    from slidercrank_bag import bag_format, baglib

    ns = namespace.rstrip("/")
    bag_dir = Path(bag_dir)
    # Without metadata.yaml (a recorder that was killed) baglib decides whether it is readable.
    has_meta = bag_dir.is_dir() and (bag_dir / "metadata.yaml").is_file()
    meta = bag_format.read_metadata_yaml(bag_dir) if has_meta else {}
    info = meta.get("rosbag2_bagfile_information", meta)
    counts: dict[str, int] = {}
    for entry in info.get("topics_with_message_count", []) or []:
        counts[entry["topic_metadata"]["name"]] = int(entry["message_count"])
    custom = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    wanted = [f"{ns}/{t}" for t in RUN_TOPICS]
    present = set(counts) if counts else None
    topics = [t for t in wanted if present is None or t in present]
    arrays = baglib.read_bag(bag_dir, topics=topics, progress=progress)
    if params is None:
        params = params_from_custom_data(custom)
    summary = None
    if "slidercrank.recorder_summary" in custom:
        import json

        try:
            summary = json.loads(custom["slidercrank.recorder_summary"])
        except ValueError:
            summary = None
    run = run_data_from_arrays(
        arrays,
        params=params,
        namespace=namespace,
        custom_data=custom,
        recorder_summary=summary,
        # The plant publishes /clock only in lockstep; the runner also notes the mode.
        plant_text={
            "clock_mode": custom.get("clock_mode")
            or ("lockstep" if counts.get("/clock", 0) > 0 else "realtime" if counts else "")
        },
    )
    recorded = dict(counts)
    recorded.update(run.recorded)
    return dataclasses.replace(run, recorded=recorded)


def params_from_custom_data(custom: Mapping[str, str]) -> PlantParams:
    """The plant's physics from the parameter file the recorder copied into ``custom_data``.

    The runner hands the graph's parameter files to the recorder (``--run-config``), which
    stores each as ``slidercrank.config.<file name>``; the one with the plant's physics keys is
    read as the plant node reads it. Table 1 when there is none (``-p`` overrides on the
    plant's command line are not in the bag).
    """
    import tempfile

    for key, text in custom.items():
        if not key.startswith("slidercrank.config.") or "inertia_convention" not in text:
            continue
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            try:
                return PlantParams.from_ros_yaml(f.name, node_name="plant")
            except ValueError:
                continue
    return PlantParams()
