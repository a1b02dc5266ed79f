"""A file a package ships (``config/…``), found in the source tree or in a colcon install."""

from __future__ import annotations

from pathlib import Path


def package_file(package: str, relative: str, module_file: str | None = None) -> Path | None:
    """The file ``relative`` of ``package``, or None where neither place has it.

    The source tree (a checkout, an editable install: ``<package dir>/<relative>``) is tried
    first, then the package's ``share`` directory of a colcon / ament install (where
    ``data_files`` put ``config/``; an installed module has no ``config/`` beside it).

    :param package: the ROS package (= its Python package) name.
    :param relative: path inside the package, e.g. ``config/controller.yaml``.
    :param module_file: ``__file__`` of a module of the package's top level, when the caller is
        one (spares importing the package, which may be the caller itself, mid-import).
    """
    candidates: list[Path] = []
    if module_file is None:
        import importlib.util

        spec = importlib.util.find_spec(package)
        module_file = spec.origin if spec is not None else None
    if module_file is not None:
        candidates.append(Path(module_file).resolve().parents[1] / relative)
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(package)) / relative)
    except Exception:  # the ament index is absent or does not list the package
        pass
    return next((c for c in candidates if c.is_file()), None)


def shipped_file(package: str, relative: str, module_file: str) -> Path:
    """A package's own default file (``config/…``) for a module constant: where
    :func:`package_file` finds it, else the source-tree path (which then names what is missing
    in the error of whoever opens it).

    :param module_file: ``__file__`` of a module at the package's top level.
    """
    found = package_file(package, relative, module_file)
    return found if found is not None else Path(module_file).resolve().parents[1] / relative
