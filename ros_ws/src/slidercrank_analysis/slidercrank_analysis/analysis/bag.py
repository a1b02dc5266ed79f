"""A :class:`~slidercrank_analysis.analysis.data.RunData` from a bag (through
:func:`slidercrank_bag.reader.read_bag`) or from its decoded topic arrays."""

from __future__ import annotations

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
    PLANT_NODE_NAME,
    TOPIC_ACTUATOR_COMMAND,
    TOPIC_CONTROLLER_STATUS,
    TOPIC_JOINT_STATES,
    TOPIC_PLANT_STATUS,
    TOPIC_ROD_LOAD,
    TOPIC_TURNING_POINT,
)
from slidercrank_model.physical_params import PlantParams

#: The plant's and the controller's topics the analysis decodes (relative to their namespace).
PLANT_TOPICS = (TOPIC_JOINT_STATES, TOPIC_ROD_LOAD, TOPIC_PLANT_STATUS)
CONTROLLER_TOPICS = (TOPIC_ACTUATOR_COMMAND, TOPIC_TURNING_POINT, TOPIC_CONTROLLER_STATUS)


def _status(arrays: Any, t0_ns: int, text: Mapping[str, str] | None = None) -> StatusArrays:
    t = (arrays.stamp_ns - t0_ns) / 1e9
    return StatusArrays(t=t, fields=dict(arrays.fields), text=dict(text or {}))


def plant_first_stamp_ns(plant_status: Any) -> int | None:
    """Stamp of the plant's first sample [ns], from its first recorded status.

    The plant stamps sample k at ``first + k / rate_hz`` and publishes a status right after a
    sample, stamped like it, with ``samples_published`` = k + 1 (docs/contract.md §5, §10), so
    ``first = stamp − (samples_published − 1) / nominal_rate``, also when the recorder joined
    late. None without a usable status.

    :param plant_status: the reader's ``TopicArrays`` of ``plant_status``.
    """
    if plant_status is None or not len(plant_status):
        return None
    n, rate = plant_status["samples_published"], plant_status["nominal_rate"]
    ok = np.flatnonzero((n >= 1) & np.isfinite(rate) & (rate > 0.0))
    if not ok.size:
        return None
    i = int(ok[0])
    dt_ns = round(1e9 / float(rate[i]))
    return int(plant_status.stamp_ns[i]) - (int(n[i]) - 1) * dt_ns


def run_data_from_arrays(
    arrays: Mapping[str, Any],
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    custom_data: Mapping[str, str] | None = None,
    recorder_summary: dict[str, Any] | None = None,
    plant_text: Mapping[str, str] | None = None,
    controller_namespace: str | None = None,
    recorded_counts: Mapping[str, int] | None = None,
) -> RunData:
    """A :class:`RunData` from :func:`slidercrank_bag.reader.read_bag`'s topic arrays.

    JointState and WrenchStamped are paired by header stamp (a sample is one stamp on both); a
    stamp present on only one of them (a message the recorder missed) is left out of the samples
    and shows in the per-topic counts. Times count from the plant's first sample
    (:func:`plant_first_stamp_ns`), which is the first recorded one unless the recorder started
    after the plant; without a plant status, from the first recorded sample.

    :param arrays: ``{topic: TopicArrays}``; needs at least the joint-state and rod-load topics.
    :param params: mechanism parameters (Table 1 by default).
    :param namespace: namespace of the plant's topics.
    :param plant_text: text fields of the last plant status (``clock_mode``), which the reader's
        numeric columns leave out.
    :param controller_namespace: namespace of the controller's topics (None: the plant's).
    :param recorded_counts: messages per topic in the bag (its metadata), for the topics that
        were counted but not decoded (``/clock``, ``/diagnostics`` ...).
    """
    ns = namespace.rstrip("/")
    cns = (namespace if controller_namespace is None else controller_namespace).rstrip("/")
    js_topic, rl_topic = f"{ns}/{TOPIC_JOINT_STATES}", f"{ns}/{TOPIC_ROD_LOAD}"
    js, rl = arrays.get(js_topic), arrays.get(rl_topic)
    if js is None or rl is None:
        raise KeyError(f"the bag lacks {js_topic} or {rl_topic}; it has {sorted(arrays)}")
    common, i_js, i_rl = np.intersect1d(js.stamp_ns, rl.stamp_ns, return_indices=True)
    ps = arrays.get(f"{ns}/{TOPIC_PLANT_STATUS}")
    cs = arrays.get(f"{cns}/{TOPIC_CONTROLLER_STATUS}")
    # Times count from the plant's first sample (a realtime run is stamped with the wall clock;
    # in lockstep the first sample is stamped 0). ns / 1e9 as the controller rebuilds sample
    # times, so a lockstep bag and the offline loop agree to the bit.
    first_recorded = int(common[0]) if common.size else None
    plant_first = plant_first_stamp_ns(ps)
    if plant_first is not None and (first_recorded is None or plant_first <= first_recorded):
        t0_ns, origin = (
            plant_first,
            "the plant's first sample (from plant_status.samples_published)",
        )
    else:
        t0_ns, origin = first_recorded or 0, "the first recorded sample"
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
    tp_topic, cmd_topic = f"{cns}/{TOPIC_TURNING_POINT}", f"{cns}/{TOPIC_ACTUATOR_COMMAND}"
    sequences: dict[str, IntArray] = {}
    if (a := arrays.get(tp_topic)) is not None and len(a):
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
        if "index" in a.fields:
            sequences[tp_topic] = a["index"].astype(np.int64)
    commands = None
    if (a := arrays.get(cmd_topic)) is not None and len(a):
        order = np.argsort(a["sample_stamp"], kind="stable")
        commands = CommandArrays(
            t=rel(a.stamp_ns[order]),
            sample_t=a["sample_stamp"][order] - t0,
            sequence=a["sequence"][order].astype(np.int64),
            force=a["force"][order],
        )
        sequences[cmd_topic] = commands.sequence
    stamps = {
        t: arrays[t].stamp_ns
        for t in (js_topic, rl_topic, cmd_topic, f"{ns}/{TOPIC_PLANT_STATUS}")
        if t in arrays
    }
    return RunData(
        samples=samples,
        params=params if params is not None else PlantParams(),
        turning_points=tps,
        commands=commands,
        plant_status=_status(ps, t0_ns, plant_text) if ps is not None and len(ps) else None,
        controller_status=_status(cs, t0_ns) if cs is not None and len(cs) else None,
        recorded={**(recorded_counts or {}), **{t: len(a) for t, a in arrays.items()}},
        topic_stamps=stamps,
        topic_sequences=sequences,
        time_origin_ns=t0_ns,
        time_origin=origin,
        plant_first_stamp_ns=plant_first,
        namespace=namespace,
        controller_namespace=cns if controller_namespace is not None else "",
        recorder_summary=recorder_summary,
        custom_data=dict(custom_data or {}),
    )


def run_data_from_bag(
    bag_dir: Path | str,
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    progress: Callable[[int, int], None] | None = None,
    *,
    controller_namespace: str | None = None,
    plant_node: str = PLANT_NODE_NAME,
) -> RunData:
    """Read a bag of a run (see :func:`run_data_from_arrays`).

    Every topic is counted; only the graph's own topics are decoded (``/clock``,
    ``/diagnostics`` and ``/rosout`` are counted from the bag's summary, not read). The
    mechanism parameters are, in order: ``params``, the plant's parameter file attached to the
    bag by the runner (``--run-config``), Table 1.

    :param namespace: namespace of the plant's topics.
    :param progress: ``progress(done, total)`` while reading (the reader's callback).
    :param controller_namespace: namespace of the controller's topics (None: the plant's).
    :param plant_node: the plant's node name (its section of the parameter file in the bag).
    """
    from slidercrank_bag.metadata import read_metadata_yaml
    from slidercrank_bag.reader import read_bag

    ns = namespace.rstrip("/")
    cns = (namespace if controller_namespace is None else controller_namespace).rstrip("/")
    bag_dir = Path(bag_dir)
    # Without metadata.yaml (a recorder that was killed) the reader decides whether it is readable.
    has_meta = bag_dir.is_dir() and (bag_dir / "metadata.yaml").is_file()
    meta = read_metadata_yaml(bag_dir) if has_meta else {}
    info = meta.get("rosbag2_bagfile_information", meta)
    counts: dict[str, int] = {}
    for entry in info.get("topics_with_message_count", []) or []:
        counts[entry["topic_metadata"]["name"]] = int(entry["message_count"])
    custom = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    wanted = [f"{ns}/{t}" for t in PLANT_TOPICS] + [f"{cns}/{t}" for t in CONTROLLER_TOPICS]
    present = set(counts) if counts else None
    topics = [t for t in wanted if present is None or t in present]
    arrays = read_bag(bag_dir, topics=topics, progress=progress)
    if params is None:
        params = params_from_custom_data(custom, plant_node)
    summary = None
    if "slidercrank.recorder_summary" in custom:
        import json

        try:
            summary = json.loads(custom["slidercrank.recorder_summary"])
        except ValueError:
            summary = None
    return run_data_from_arrays(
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
        controller_namespace=controller_namespace,
        recorded_counts=counts,
    )


def params_from_custom_data(
    custom: Mapping[str, str], plant_node: str = PLANT_NODE_NAME
) -> PlantParams:
    """The plant's physics from the parameter file the recorder copied into ``custom_data``.

    The runner hands the graph's parameter files to the recorder (``--run-config``), which
    stores each as ``slidercrank.config.<file name>``; the one with the plant's physics keys is
    read as the plant node reads it (its ``/**`` and ``plant_node`` sections). Table 1 when
    there is none (``-p`` overrides on the plant's command line are not in the bag).

    :param plant_node: the plant's node name.
    """
    import tempfile

    for key, text in custom.items():
        if not key.startswith("slidercrank.config.") or "inertia_convention" not in text:
            continue
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            try:
                return PlantParams.from_ros_yaml(f.name, node_name=plant_node)
            except ValueError:
                continue
    return PlantParams()
