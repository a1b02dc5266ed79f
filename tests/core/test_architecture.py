"""The package layout's rules: import contracts, exact package.xml dependencies, a rig install.

The contracts live in ``pyproject.toml`` (``[tool.importlinter]``); ``lint-imports`` checks them on
the sources. A copy of the sources with two forbidden imports added shows that a broken rule fails.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "ros_ws" / "src"
PACKAGES = (
    "slidercrank_interface",
    "slidercrank_model",
    "slidercrank_driver",
    "slidercrank_plant",
    "slidercrank_controller",
    "slidercrank_bag",
    "slidercrank_analysis",
    "slidercrank_bringup",
    "slidercrank_rig_example",
)
LINT_IMPORTS = str(Path(sys.executable).with_name("lint-imports"))

#: Python module -> the rosdep key a package.xml names for it.
ROSDEP = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
}
#: ROS packages imported as Python modules under their own name.
ROS_MODULES = {
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "sensor_msgs",
    "geometry_msgs",
    "diagnostic_msgs",
    "lifecycle_msgs",
    "rosgraph_msgs",
    "std_msgs",
    "ament_index_python",
    "slidercrank_msgs",
    *PACKAGES,
}
#: Dependencies used at run time without an import statement, and why.
RUNTIME_ONLY = {
    # the recorder and replay load the message classes of the graph's topics by name
    "slidercrank_bag": {"slidercrank_msgs", "sensor_msgs", "geometry_msgs"},
    # the runner starts these nodes as processes
    "slidercrank_bringup": {"slidercrank_plant", "slidercrank_controller", "slidercrank_bag"},
}


def _lint(env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [LINT_IMPORTS, "--no-cache", "--config", str(REPO / "pyproject.toml")],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_import_contracts_are_kept() -> None:
    res = _lint()
    assert res.returncode == 0, res.stdout + res.stderr
    assert "12 kept, 0 broken" in res.stdout


def test_a_broken_rule_fails(tmp_path: Path) -> None:
    """The same contracts on a copy of the sources with two forbidden imports added."""
    paths = []
    for pkg in PACKAGES:
        shutil.copytree(SRC / pkg / pkg, tmp_path / pkg / pkg)
        paths.append(str(tmp_path / pkg))
    ctrl = tmp_path / "slidercrank_controller/slidercrank_controller/controller.py"
    ctrl.write_text(ctrl.read_text() + "\nfrom slidercrank_plant import plant_node  # noqa\n")
    kin = tmp_path / "slidercrank_model/slidercrank_model/kinematics.py"
    kin.write_text(kin.read_text() + "\nimport rclpy  # noqa\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    res = _lint(env)
    out = res.stdout
    assert res.returncode != 0, out
    assert "No controller module reaches the emulator" in out
    assert "slidercrank_controller.controller -> slidercrank_plant.plant_node" in out
    assert "No physics module imports rclpy" in out
    assert "slidercrank_model.kinematics -> rclpy" in out
    # the layers contract and the rclpy rules of the control core, the analysis and the rig
    # example's device side break too (through kinematics)
    assert "Contracts: 6 kept, 6 broken." in out


def _imports(pkg: str) -> set[str]:
    found: set[str] = set()
    for f in (SRC / pkg / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split(".")[0])
    found.discard(pkg)
    return {ROSDEP.get(m, m) for m in found if m in ROS_MODULES or m in ROSDEP}


def _exec_depends(pkg: str) -> set[str]:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    return {e.text or "" for e in root.iter("exec_depend")}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_states_exactly_its_dependencies(pkg: str) -> None:
    assert _exec_depends(pkg) == _imports(pkg) | RUNTIME_ONLY.get(pkg, set())


def test_controller_depends_on_interface_and_model_only() -> None:
    ours = {d for d in _exec_depends("slidercrank_controller") if d.startswith("slidercrank_")}
    assert ours == {"slidercrank_interface", "slidercrank_model", "slidercrank_msgs"}


def test_rig_install_runs_the_controller_without_the_emulator() -> None:
    """Every controller module imports with the emulator, bag, analysis and bringup absent."""
    code = """
import importlib, pkgutil, sys
class Absent:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"slidercrank_driver", "slidercrank_plant", "slidercrank_bag",
                                  "slidercrank_analysis", "slidercrank_bringup"}:
            raise ModuleNotFoundError(name)
        return None
sys.meta_path.insert(0, Absent())
import slidercrank_controller
mods = [m.name for m in pkgutil.iter_modules(slidercrank_controller.__path__)]
for m in mods:
    importlib.import_module("slidercrank_controller." + m)
print(len(mods), "modules")
"""
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert res.returncode == 0, res.stderr
    assert "controller_node" in {p.stem for p in (SRC / "slidercrank_controller").rglob("*.py")}
    assert int(res.stdout.split()[0]) >= 9


def _test_dirs() -> list[Path]:
    return sorted(p for p in SRC.glob("*/test") if p.is_dir())


def test_every_packages_own_tests_are_collected() -> None:
    """pyproject's testpaths hold every package's test/, so `pytest` alone runs what colcon runs."""
    import tomllib

    cfg = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    paths = set(cfg["tool"]["pytest"]["ini_options"]["testpaths"])
    dirs = {str(d.relative_to(REPO)) for d in _test_dirs()}
    assert len(dirs) >= 8
    assert dirs <= paths, sorted(dirs - paths)


@pytest.mark.parametrize("test_dir", _test_dirs(), ids=lambda p: p.parent.name)
def test_a_packages_tests_need_no_checkout(test_dir: Path) -> None:
    """No test of a package reaches into the repository's tests/ or another package's source: it
    runs from the installed package (colcon test), with files of its own package only."""
    files = sorted(test_dir.glob("test_*.py"))
    assert files, test_dir
    for f in files:
        text = f.read_text(encoding="utf-8")
        tree = ast.parse(text)
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        mods |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert not mods & {"helpers", "conftest"}, f
        assert "parents[2]" not in text and "parents[4]" not in text, f  # the checkout's root


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_py_has_one_form_and_setup_cfg_names_the_package(pkg: str) -> None:
    """Metadata in setup.cfg (as package.xml states it), setup.py only setup() (the model's adds
    its compiled extension)."""
    import configparser

    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(SRC / pkg / "setup.cfg", encoding="utf-8")
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert cfg["metadata"]["name"] == root.findtext("name") == pkg
    assert cfg["metadata"]["version"] == root.findtext("version")
    # colcon test runs pytest only for a package that names it (else unittest, which finds none).
    assert cfg["options.extras_require"]["test"].split() == ["pytest"]
    data = cfg["options.data_files"]
    assert data["share/ament_index/resource_index/packages"].strip() == f"resource/{pkg}"
    assert data[f"share/{pkg}"].split() == ["package.xml"]
    tree = ast.parse((SRC / pkg / "setup.py").read_text(encoding="utf-8"))
    calls = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup"
    ]
    assert len(calls) == 1 and not calls[0].args
    allowed = {"ext_modules"} if pkg == "slidercrank_model" else set()
    assert {k.arg for k in calls[0].keywords} == allowed
