"""Core tier: a package's shipped files, from a checkout and from a colcon install's share."""

from __future__ import annotations

from pathlib import Path

import pytest

from slidercrank_interface.package_files import package_file, shipped_file


def test_a_file_beside_the_package_in_the_source_tree_is_found() -> None:
    found = package_file("slidercrank_interface", "package.xml")
    assert found is not None and found.name == "package.xml"
    assert "<name>slidercrank_interface</name>" in found.read_text()


def test_a_file_no_place_has_is_none() -> None:
    assert package_file("slidercrank_interface", "config/no_such_file.yaml") is None
    assert package_file("no_such_package_anywhere", "config/x.yaml") is None


def test_an_installed_module_finds_its_config_in_the_share_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # An install: the module in site-packages (no config/ beside it), the file where
    # data_files put it, the package listed in the ament index of the prefix.
    prefix = tmp_path / "install"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "demo_pkg").touch()
    config = prefix / "share" / "demo_pkg" / "config" / "demo.yaml"
    config.parent.mkdir(parents=True)
    config.write_text("a: 1\n")
    module = tmp_path / "site-packages" / "demo_pkg" / "params.py"
    module.parent.mkdir(parents=True)
    module.touch()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert package_file("demo_pkg", "config/demo.yaml", str(module)) == config
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "elsewhere"))
    assert package_file("demo_pkg", "config/demo.yaml", str(module)) is None


def test_a_shipped_file_falls_back_to_the_source_path_that_names_what_is_missing(
    tmp_path: Path,
) -> None:
    module = tmp_path / "demo_pkg" / "params.py"
    assert shipped_file("demo_pkg", "config/none.yaml", str(module)) == (
        tmp_path / "config" / "none.yaml"
    )
    found = shipped_file("slidercrank_interface", "package.xml", _interface_init())
    assert found.is_file()


def _interface_init() -> str:
    import slidercrank_interface

    assert slidercrank_interface.__file__ is not None
    return slidercrank_interface.__file__
