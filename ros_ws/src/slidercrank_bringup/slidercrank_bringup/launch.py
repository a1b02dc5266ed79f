"""What ``slidercrank-run main`` and ``slidercrank-run graph`` share: the settings they give the
nodes, the start order (the plant last, once its readers are there), the stop, and where the
graph file puts the plant and the controller (namespaces and remaps applied)."""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from slidercrank_bringup.graph import DEFAULT_GRAPH, Graph, GraphConfigError, NodeSpec
from slidercrank_bringup.monitor import RunMonitor
from slidercrank_interface.cli_args import UsageError

LAYOUT = DEFAULT_GRAPH.parent / "foxglove_layout.json"
# How long the main job looks for a foreign plant before starting its own [s] (discovery).
FOREIGN_PLANT_WINDOW_S = 3.5
STOP_ORDER = ("plant", "controller", "recorder")  # sensors stop first; the recorder finishes last
WAIT_WORD_S = 5.0
"""Whoever waits says so at least this often [s]."""
RECORDER_DEAD_GRACE_S = 3.0
"""Stop grace for the rest once the recorder died [s]: there is nothing left to keep, and a
node waiting for a dead reader's acknowledgements would hold the stop for its DDS lease (~20 s)."""
_LIVE_LINE = re.compile(r"live view on (ws://\S+)")


def _wait(
    cond: Callable[[], bool],
    timeout: float,
    graph: Graph,
    what: str,
    say: Callable[[str], None],
    also: Callable[[], None] = lambda: None,
) -> None:
    """Wait for ``cond``, saying what for every :data:`WAIT_WORD_S`; a node's death ends it."""
    start = time.monotonic()
    next_word = start + WAIT_WORD_S
    while not cond():
        also()
        dead = graph.failed()
        if dead is not None:
            raise RuntimeError(
                f"{dead.spec.key} exited with {dead.returncode} while waiting for {what}:\n"
                f"{dead.tail()}"
            )
        now = time.monotonic()
        if now > start + timeout:
            raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
        if now >= next_word:
            say(f"waiting for {what} ({now - start:.0f} s of at most {timeout:g} s)")
            next_word = now + WAIT_WORD_S
        time.sleep(0.05)


def plant_readers(specs: Mapping[str, NodeSpec]) -> int:
    """How many readers of its sensor topics the plant waits for: the controller and the
    recorder of the graph file (each that is there)."""
    return sum(k in specs for k in ("controller", "recorder"))


def configure_clock(specs: dict[str, NodeSpec], *, lockstep: bool) -> None:
    """What ``main`` and ``graph`` both give the nodes, so that they start the same graph.

    The plant: the clock mode and to wait for its readers (the controller and the recorder)
    before its first sample, so the bag starts at sample 0; in lockstep also for the readers of
    ``/clock``. The controller and the recorder: simulated time in lockstep.
    """
    if lockstep:
        if "recorder" in specs:
            specs["recorder"].args.append("--use-sim-time")
        if "controller" in specs:
            specs["controller"].parameters["use_sim_time"] = True
    if "plant" not in specs:  # a graph of other nodes only (a recorder of a rig's own graph)
        return
    plant = specs["plant"]
    readers = plant_readers(specs)
    plant.parameters.update(clock_mode="lockstep" if lockstep else "realtime")
    if readers:
        plant.parameters["wait_for_subscribers"] = readers
    if lockstep and readers:
        # The recorder and the controller read /clock: a recorder that matched the sensor
        # topics first missed the first /clock messages (86 of a lockstep soak's).
        plant.parameters["wait_for_clock_subscribers"] = readers


def live_layout(specs: Mapping[str, NodeSpec], run_dir: Path) -> Path:
    """The Foxglove layout for this graph: the package's for a plant in ``/slidercrank``, else
    one for the plant's namespace written into the run folder."""
    from slidercrank_bringup.foxglove_layout import NAMESPACE, layout_json

    if "plant" not in specs:
        return LAYOUT
    ns = run_places(specs)["plant_namespace"]
    if ns == NAMESPACE:
        return LAYOUT
    path = run_dir / "foxglove_layout.json"
    path.write_text(layout_json(ns), encoding="utf-8")
    return path


class LiveAddress:
    """Prints the live view's address once the recorder says where it serves (port 0: the one
    the OS gave)."""

    def __init__(self, graph: Graph, wanted: bool, layout: Path = LAYOUT) -> None:
        self.graph, self.pending, self.layout = graph, wanted, layout

    def __call__(self) -> None:
        proc = self.graph.procs.get("recorder")
        if not self.pending or proc is None:
            return
        found = _LIVE_LINE.search(proc.log.read_text(errors="replace"))
        if found:
            url = found.group(1).replace("ws://127.0.0.1:", "ws://localhost:")
            layout = self.layout
            print(f"live view: {url} (Foxglove: open connection; layout: {layout})", flush=True)
            self.pending = False


def start_graph(
    graph: Graph,
    specs: Mapping[str, NodeSpec],
    monitor: RunMonitor,
    env: Mapping[str, str],
    say: Callable[[str], None],
    live: LiveAddress,
) -> None:
    """Start the graph file's nodes in the order ``main`` and ``graph`` share.

    Every node but the plant first (recorder, controller, then any others); once the recorder
    holds the controller's command topic, and no foreign plant publishes where ours will, the
    plant, which then waits for its readers (:func:`configure_clock`).

    :raises RuntimeError: a node died while waiting, a wait timed out, or a foreign plant runs.
    """
    order = [k for k in ("recorder", "controller") if k in specs]
    order += [k for k in specs if k not in (*order, "plant")]
    for key in order:
        graph.start(specs[key])
    if "plant" not in specs:
        live()
        return
    if "recorder" in specs and "controller" in specs:
        # The recorder must hold the controller's topics before the first sample exists.
        _wait(
            lambda: monitor.subscribers(monitor.command) >= 1,
            30.0,
            graph,
            f"the recorder to subscribe to {monitor.command}",
            say,
            also=live,
        )
    # A plant of someone else's on this domain and namespace would mix its samples with
    # ours. Fast DDS matches most participants in 0.05-0.2 s, but about one in ten only at
    # the next announcement (~3 s): look for one over that window, not at one instant.
    window_end = time.monotonic() + FOREIGN_PLANT_WINDOW_S
    foreign = monitor.publishers(monitor.joint_states)
    while not foreign and time.monotonic() < window_end:
        live()
        time.sleep(0.05)
        foreign = monitor.publishers(monitor.joint_states)
    if foreign:
        raise RuntimeError(
            f"{foreign} publisher(s) of {monitor.joint_states} before the plant was started: "
            "another plant runs on this domain and namespace "
            f"(ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID')}); stop it or choose another domain"
        )
    graph.start(specs["plant"])
    live()


def stop_graph(graph: Graph) -> dict[str, int]:
    """Stop every node (sensors first, the recorder last); quickly once the recorder is dead."""
    rec = graph.procs.get("recorder")
    if rec is not None and rec.returncode is not None:
        return graph.stop_at_once(RECORDER_DEAD_GRACE_S)
    return graph.stop(STOP_ORDER)


def recorder_losses(graph: Graph) -> str | None:
    """What the recorder's exit table says it did not record (its ``total`` row), None when it
    recorded everything it was sent (or printed no table)."""
    proc = graph.procs.get("recorder")
    if proc is None or not proc.log.is_file():
        return None
    rows = [ln.split() for ln in proc.log.read_text(errors="replace").splitlines()]
    totals = [r for r in rows if len(r) == 6 and r[0] == "total" and "".join(r[1:]).isdigit()]
    if not totals:
        return None
    dropped, gaps, missed = (int(x) for x in totals[-1][3:])
    if not (dropped or gaps or missed):
        return None
    return (
        f"the bag is incomplete: {dropped} dropped, {gaps} in gaps, {missed} missed at the start "
        f"(the recorder's table: {proc.log})"
    )


def add_live(specs: dict[str, NodeSpec], host: str, port: int) -> str:
    """Let the graph's recorder serve the live view; return its address (as asked: port 0 is
    the OS's choice, printed by :func:`start_graph` once the recorder serves)."""
    if "recorder" not in specs:
        raise GraphConfigError("--live needs the graph file's recorder (it serves the view)")
    specs["recorder"].args += ["--live", "--live-host", host, "--live-port", str(port)]
    return f"ws://{'localhost' if host == '127.0.0.1' else host}:{port}"


def _namespace_of(topic: str) -> str:
    return topic.rsplit("/", 1)[0] or "/"


def run_places(specs: Mapping[str, NodeSpec]) -> dict[str, str]:
    """Where the graph file puts the run's topics: the plant's namespace and node name and the
    controller's namespace (namespaces and remaps applied); stored in the bag's custom_data
    (:data:`slidercrank_bag.provenance.PLACE_KEYS`) and given to the report."""
    from slidercrank_interface import contract_qos as itf

    plant = specs["plant"]
    places = {
        "plant_namespace": _namespace_of(plant.resolve(itf.TOPIC_JOINT_STATES)),
        "plant_node": plant.name or itf.PLANT_NODE_NAME,
    }
    ctrl = specs.get("controller")
    places["controller_namespace"] = (
        _namespace_of(ctrl.resolve(itf.TOPIC_CONTROLLER_STATUS))
        if ctrl is not None
        else places["plant_namespace"]
    )
    return places


def report_kwargs(places: Mapping[str, str]) -> dict[str, Any]:
    """The places as :func:`slidercrank_analysis.report.write_report`'s keyword arguments.

    Only what differs from the report's defaults is passed beside ``namespace`` (its
    ``plant_node`` and ``controller_namespace`` parameters are newer than the plain call).
    """
    kwargs: dict[str, Any] = {"namespace": places["plant_namespace"]}
    if places.get("plant_node", "plant") != "plant":
        kwargs["plant_node"] = places["plant_node"]
    if places.get("controller_namespace", kwargs["namespace"]) != kwargs["namespace"]:
        kwargs["controller_namespace"] = places["controller_namespace"]
    return kwargs


def swap_plant(specs: dict[str, NodeSpec], executable: str, params: Path | None) -> None:
    """``--plant EXECUTABLE [--plant-params FILE]``: another plant in the graph file's plant
    entry (its name, namespace and remaps stay); the emulator's parameter files and overrides
    do not apply to it, so the given file replaces them.

    :raises UsageError: the parameter file does not exist.
    """
    if "plant" not in specs:
        raise GraphConfigError("--plant: the graph file lacks the node 'plant'")
    plant = specs["plant"]
    plant.executable = executable
    plant.parameters = {}
    plant.params_files = []
    if params is not None:
        if not params.is_file():
            raise UsageError(f"--plant-params '{params}': no such file")
        plant.params_files = [params.resolve()]
