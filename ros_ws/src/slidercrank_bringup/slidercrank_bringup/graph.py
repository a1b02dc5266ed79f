"""Start, watch and stop the graph's nodes as separate OS processes (no rclpy here).

The project's stand-in for ``ros2 launch``: a graph file (``config/graph.yaml``) names each node's
executable, name, namespace, parameter files, overrides and remaps; :class:`Graph` turns them
into command lines, starts each process in its own process group with its output in a log file,
notices when one dies and stops them all in a chosen order (SIGINT, then SIGKILL after a grace
period).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from slidercrank_interface.package_files import package_file as shared_package_file
from slidercrank_interface.package_files import shipped_file
from slidercrank_interface.table import flatten

PKG_PREFIX = "pkg://"
DEFAULT_GRAPH = shipped_file("slidercrank_bringup", "config/graph.yaml", __file__)


class GraphConfigError(ValueError):
    """The graph file is missing, malformed or names something that does not exist."""


def package_file(uri: str) -> Path:
    """Resolve ``pkg://<package>/<path>`` to a file of that package.

    The source tree (editable install) is tried first, then the package's ``share`` directory
    of a colcon / ament install.

    :raises GraphConfigError: the package or the file does not exist.
    """
    rest = uri[len(PKG_PREFIX) :]
    package, _, relative = rest.partition("/")
    found = shared_package_file(package, relative)
    if found is not None:
        return found
    raise GraphConfigError(f"{uri}: no such file in package {package!r}")


def _param_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass
class NodeSpec:
    """One node of the graph file."""

    key: str
    executable: str
    name: str | None = None
    namespace: str | None = None
    params_files: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    remaps: dict[str, str] = field(default_factory=dict)
    args: list[str] = field(default_factory=list)

    def executable_path(self) -> str:
        """The path the node's executable runs from (on PATH, in this Python's bin, or a path).

        :raises GraphConfigError: it does not exist or is not executable (naming the node).
        """
        exe = self.executable
        if "/" in exe:
            if not Path(exe).is_file():
                raise GraphConfigError(f"node {self.key!r}: executable {exe!r}: no such file")
            if not os.access(exe, os.X_OK):
                hint = (
                    " (a .py driver needs a shebang line and chmod +x)"
                    if exe.endswith(".py")
                    else ""
                )
                raise GraphConfigError(f"node {self.key!r}: {exe!r} is not executable{hint}")
            return str(Path(exe).resolve())
        bindir = Path(sys.executable).parent
        found = shutil.which(exe) or shutil.which(exe, path=str(bindir))
        if found is None:
            raise GraphConfigError(
                f"node {self.key!r}: executable {exe!r} not found (on PATH or in {bindir})"
            )
        return found

    def resolve(self, topic: str) -> str:
        """The absolute name ``topic`` (as the node's code names it) has for this node: its
        remaps applied (rcl: a rule matches the name as written or as resolved), then the
        namespace for a relative name."""
        ns = (self.namespace or "/").rstrip("/")
        absolute = topic if topic.startswith("/") else f"{ns}/{topic}"
        for a, b in self.remaps.items():
            if a in (topic, absolute):
                return b if b.startswith("/") else f"{ns}/{b}"
        return absolute

    def argv(self) -> list[str]:
        """The command line of this node."""
        found = self.executable_path()
        ros: list[str] = []
        if self.namespace:
            ros += ["-r", f"__ns:={self.namespace}"]
        if self.name:
            ros += ["-r", f"__node:={self.name}"]
        for f in self.params_files:
            ros += ["--params-file", str(f)]
        for k, v in self.parameters.items():
            ros += ["-p", f"{k}:={_param_text(v)}"]
        for a, b in self.remaps.items():
            ros += ["-r", f"{a}:={b}"]
        return [found, *self.args, *(["--ros-args", *ros] if ros else [])]


def load_graph(path: Path = DEFAULT_GRAPH) -> dict[str, NodeSpec]:
    """Read a graph file into node specs keyed by their entry name.

    :raises GraphConfigError: unreadable file, unknown keys or missing executables' names.
    """
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise GraphConfigError(f"cannot read graph file {str(path)!r}: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), dict):
        raise GraphConfigError(f"graph file {str(path)!r} needs a 'nodes' mapping")
    default_ns = doc.get("namespace")
    allowed = {"executable", "name", "namespace", "params_files", "parameters", "remaps", "args"}
    specs: dict[str, NodeSpec] = {}
    for key, entry in doc["nodes"].items():
        if not isinstance(entry, dict) or "executable" not in entry:
            raise GraphConfigError(f"graph file {str(path)!r}: node {key!r} needs 'executable'")
        unknown = set(entry) - allowed
        if unknown:
            raise GraphConfigError(
                f"graph file {str(path)!r}: node {key!r} has unknown keys {sorted(unknown)}; "
                f"allowed: {sorted(allowed)}"
            )
        files = []
        for f in entry.get("params_files", []) or []:
            p = package_file(f) if str(f).startswith(PKG_PREFIX) else Path(path).parent / f
            if not p.is_file():
                raise GraphConfigError(f"node {key!r}: parameter file {str(p)!r} does not exist")
            files.append(p.resolve())
        specs[key] = NodeSpec(
            key=key,
            executable=str(entry["executable"]),
            name=entry.get("name"),
            namespace=entry.get("namespace", default_ns),
            params_files=files,
            # Nested mappings are sub-tables' parameters: {model: {k: 700.0}} is -p model.k:=700.0.
            parameters=flatten(entry.get("parameters", {}) or {}),
            remaps={str(a): str(b) for a, b in (entry.get("remaps", {}) or {}).items()},
            args=[str(a) for a in entry.get("args", []) or []],
        )
    return specs


class NodeProcess:
    """One running node: its process (own process group) and its log file."""

    def __init__(self, spec: NodeSpec, env: Mapping[str, str], log_dir: Path) -> None:
        self.spec = spec
        self.log = log_dir / f"{spec.key}.log"
        self.argv = spec.argv()
        with open(self.log, "wb") as out:
            out.write((" ".join(self.argv) + "\n").encode())
            out.flush()
            self.popen = subprocess.Popen(
                self.argv,
                env=dict(env),
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )

    @property
    def returncode(self) -> int | None:
        """Exit code, or None while running."""
        return self.popen.poll()

    def stop(self, grace: float = 20.0) -> int:
        """SIGINT the process group, SIGKILL it after ``grace`` seconds; return the exit code."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(timeout=10)
        return self.popen.returncode

    def tail(self, lines: int = 15) -> str:
        """The last lines of the log."""
        text = self.log.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])


class Graph:
    """The processes of one run, stopped together."""

    def __init__(self, env: Mapping[str, str], log_dir: Path) -> None:
        self.env = dict(env)
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, NodeProcess] = {}

    def start(self, spec: NodeSpec) -> NodeProcess:
        """Start one node."""
        proc = NodeProcess(spec, self.env, self.log_dir)
        self.procs[spec.key] = proc
        return proc

    def failed(self) -> NodeProcess | None:
        """A node that has exited (any exit before :meth:`stop` is a failure of the run)."""
        for proc in self.procs.values():
            if proc.returncode is not None:
                return proc
        return None

    def stop(self, order: Iterable[str] = (), grace: float = 20.0) -> dict[str, int]:
        """Stop the nodes named in ``order`` first, in that order, then all others."""
        codes: dict[str, int] = {}
        keys = [k for k in order if k in self.procs]
        keys += [k for k in self.procs if k not in keys]
        for key in keys:
            codes[key] = self.procs[key].stop(grace)
        return codes

    def stop_at_once(self, grace: float) -> dict[str, int]:
        """SIGINT every node together, SIGKILL what still runs after ``grace`` seconds (when
        there is nothing left to keep in order, e.g. the recorder is gone)."""
        for proc in self.procs.values():
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.popen.pid, signal.SIGINT)
        self.wait_stopped(grace)
        return {key: proc.stop(grace=0.0) for key, proc in self.procs.items()}

    def wait_stopped(self, timeout: float) -> None:
        """Wait until every process has exited or ``timeout`` seconds passed."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and any(
            p.returncode is None for p in self.procs.values()
        ):
            time.sleep(0.05)
