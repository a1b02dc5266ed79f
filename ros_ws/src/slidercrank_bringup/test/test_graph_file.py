"""Core tier: the graph file's checks, topic resolution and the places of a run (no processes).

tests/nodes/test_entry_points_bad_input.py runs ``slidercrank-run`` on broken graph files;
tests/graph/test_runner_places.py runs graphs with the plant elsewhere.
"""

from __future__ import annotations

import copy

import pytest

from slidercrank_bag.errors import BagError
from slidercrank_bag.provenance import run_places
from slidercrank_bringup.graph import GraphConfigError, NodeSpec, load_graph
from slidercrank_bringup.graph_check import check_graph
from slidercrank_bringup.launch import configure_clock, report_kwargs, swap_plant
from slidercrank_bringup.launch import run_places as graph_places


def test_resolve_applies_remaps_then_the_namespace():
    s = NodeSpec("c", "x", namespace="/ctl", remaps={"joint_states": "/rig/joint_states"})
    assert s.resolve("joint_states") == "/rig/joint_states"
    assert s.resolve("rod_load") == "/ctl/rod_load"
    assert s.resolve("/diagnostics") == "/diagnostics"
    t = NodeSpec("p", "x", namespace="/rig", remaps={"/rig/actuator_command": "cmd"})
    assert t.resolve("actuator_command") == "/rig/cmd"  # a rule on the resolved name, relative
    assert NodeSpec("p", "x").resolve("joint_states") == "/joint_states"


def test_the_default_graph_file_passes_the_check():
    check_graph(load_graph())


@pytest.mark.parametrize(
    ("node", "key", "value", "needle"),
    [
        ("plant", "executable", "slidercrank-plantt", "executable 'slidercrank-plantt' not found"),
        ("plant", "parameters", {"command_timeout": "fast"}, "'command_timeout' = 'fast'"),
        ("plant", "parameters", {"forcelimit": 2.0}, "did you mean 'force_limit'?"),
        ("plant", "parameters", {"k": -1.0}, "parameter 'k' = -1.0"),
        ("controller", "parameters", {"model.k": -1.0}, "parameter 'model.k' = -1.0"),
        ("controller", "parameters", {"paper.bogus": 1}, "unknown parameter 'paper.bogus'"),
        ("controller", "namespace", "/a b", "namespace '/a b' is not a legal namespace"),
        ("controller", "namespace", "ns", "namespace 'ns' is not a legal namespace"),
        ("plant", "name", "pl-ant", "name 'pl-ant' is not a legal node name"),
        ("plant", "remaps", {"rod_load": "/x/1y"}, "'/x/1y' is not a legal topic name"),
    ],
)
def test_a_mistake_anywhere_in_the_graph_file_is_named(node, key, value, needle):
    specs = load_graph()
    spec = specs[node]
    if key == "parameters":
        spec.parameters.update(value)
    else:
        setattr(spec, key, value)
    with pytest.raises(GraphConfigError, match=r"^node '" + node + "': ") as err:
        check_graph(specs)
    assert needle in str(err.value)


def test_main_and_graph_configure_the_same_nodes():
    """``configure_clock`` is what both commands apply (issue 25 item 1, issue 23 item 5)."""
    for lockstep in (False, True):
        specs = load_graph()
        configure_clock(specs, lockstep=lockstep)
        plant = specs["plant"].parameters
        assert plant["wait_for_subscribers"] == 2
        assert plant["clock_mode"] == ("lockstep" if lockstep else "realtime")
        assert ("wait_for_clock_subscribers" in plant) is lockstep
        assert specs["controller"].parameters.get("use_sim_time", False) is lockstep
        assert ("--use-sim-time" in specs["recorder"].args) is lockstep
    alone = load_graph()
    del alone["recorder"]
    configure_clock(alone, lockstep=True)
    assert alone["plant"].parameters["wait_for_subscribers"] == 1  # only the controller reads
    recorder_only = {"recorder": load_graph()["recorder"]}  # a graph without a plant
    configure_clock(recorder_only, lockstep=True)
    assert "--use-sim-time" in recorder_only["recorder"].args


def test_swap_plant_keeps_name_namespace_and_remaps_but_not_the_emulators_parameters(tmp_path):
    specs = load_graph()
    specs["plant"].remaps = {"rod_load": "load"}
    params = tmp_path / "rig.yaml"
    params.write_text("/**:\n  ros__parameters: {}\n")
    swap_plant(specs, "/opt/rig/driver", params)
    p = specs["plant"]
    assert (p.executable, p.name, p.namespace, p.remaps) == (
        "/opt/rig/driver",
        "plant",
        "/slidercrank",
        {"rod_load": "load"},
    )
    assert p.params_files == [params.resolve()] and p.parameters == {}


def test_the_places_of_a_run_follow_the_graph_file():
    specs = load_graph()
    assert graph_places(specs) == {
        "plant_namespace": "/slidercrank",
        "plant_node": "plant",
        "controller_namespace": "/slidercrank",
    }
    assert report_kwargs(graph_places(specs)) == {"namespace": "/slidercrank"}
    moved = copy.deepcopy(specs)
    moved["plant"].namespace, moved["plant"].name = "/rig", "rig_driver"
    moved["controller"].namespace = "/ctl"
    assert report_kwargs(graph_places(moved)) == {
        "namespace": "/rig",
        "plant_node": "rig_driver",
        "controller_namespace": "/ctl",
    }


def test_a_bag_says_where_its_plant_was():
    topics = ["/lab/joint_states", "/lab/rod_load", "/lab/ctl/controller_status", "/rosout"]
    assert run_places({}, topics) == {
        "plant_namespace": "/lab",
        "controller_namespace": "/lab/ctl",
        "plant_node": "plant",
    }
    given = {"plant_namespace": "/x", "plant_node": "d", "controller_namespace": "/y"}
    assert run_places(given, topics) == given  # the runner's custom_data wins
    with pytest.raises(BagError, match=r"no namespace of the bag holds both joint_states"):
        run_places({}, ["/a/joint_states", "/b/rod_load"])
    with pytest.raises(BagError, match=r"several namespaces .* \(/a, /b\); give --namespace"):
        run_places({}, ["/a/joint_states", "/a/rod_load", "/b/joint_states", "/b/rod_load"])


def test_an_incomplete_bag_is_told_from_the_recorders_table(tmp_path):
    """``slidercrank-run graph`` warns when the recorder's exit table shows a loss (issue 25.1:
    ``missed@start 5623`` went unsaid)."""
    from slidercrank_bringup.graph import Graph
    from slidercrank_bringup.launch import recorder_losses

    log = tmp_path / "logs" / "recorder.log"
    graph = Graph({}, log.parent)
    graph.procs["recorder"] = type("P", (), {"log": log})()  # only its log is read
    header = "topic  type  received  written  dropped  gaps  missed@start  max backlog [msgs / s]"
    log.write_text(f"{header}\ntotal  12000  12000  0  0  0\n")
    assert recorder_losses(graph) is None
    log.write_text(f"{header}\ntotal  6377  6377  0  0  5623\n")
    assert recorder_losses(graph) == (
        f"the bag is incomplete: 0 dropped, 0 in gaps, 5623 missed at the start "
        f"(the recorder's table: {log})"
    )
