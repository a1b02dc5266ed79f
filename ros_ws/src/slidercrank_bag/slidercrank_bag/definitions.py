"""Message definitions from the installed interface packages, in rosbag2's format.

The schema text of a type is its ``.msg`` text followed by every dependency (a line of 80 ``=``,
``MSG: pkg/Type`` and its text, recursively, each once), exactly rosbag2's
``LocalMessageDefinitionSource``; ``.idl`` files when there is no ``.msg``.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from slidercrank_bag.errors import BagError

_SEPARATOR = "=" * 80
_PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)  # fmt: skip
# rosbag2's dependency pattern for .msg text: the type at the start of a field line.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")


class DefinitionNotFoundError(LookupError):
    """No .msg/.idl file for a type under any share directory searched."""


def share_search_path() -> list[Path]:
    """Directories holding ``<pkg>/msg/*.msg``: ``AMENT_PREFIX_PATH`` entries, then the venv.

    The ROS wheels install every interface package under ``<venv>/share`` and do not set
    ``AMENT_PREFIX_PATH``; a colcon or apt install sets it.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in out:
            out.append(share)
    return out


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, interface kind, Type).

    :raises ValueError: for a name of another shape.
    """
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f"type name {type_name!r} is not of the form pkg/msg/Type or pkg/Type")
    return m.group(1), m.group(2) or "msg", m.group(3)


@dataclass(frozen=True, slots=True)
class MessageDefinition:
    """The schema of one type as rosbag2 writes it."""

    type_name: str
    encoding: str
    """``ros2msg``, ``ros2idl`` or ``unknown`` (no definition found: rosbag2 leaves it empty)."""
    text: str
    type_hash: str
    """``RIHS01_<sha256>`` from the package's type description, "" when there is none."""


class MessageDefinitionSource:
    """Finds .msg texts and type hashes in the installed share directories (cached)."""

    def __init__(self, search_path: Sequence[Path] | None = None) -> None:
        self._search = list(search_path) if search_path is not None else share_search_path()
        self._files: dict[tuple[str, str], str] = {}
        self._definitions: dict[str, MessageDefinition] = {}

    def _find(self, pkg: str, kind: str, name: str, ext: str) -> Path | None:
        for share in self._search:
            candidate = share / pkg / kind / f"{name}{ext}"
            if candidate.is_file():
                return candidate
        return None

    def _read(self, type_name: str, ext: str) -> str:
        key = (type_name, ext)
        if key not in self._files:
            pkg, kind, name = split_type_name(type_name)
            path = self._find(pkg, kind, name, ext)
            if path is None:
                searched = ", ".join(str(s) for s in self._search) or "(nothing)"
                raise DefinitionNotFoundError(
                    f"no {pkg}/{kind}/{name}{ext} under any share directory ({searched})"
                )
            self._files[key] = path.read_text(encoding="utf-8")
        return self._files[key]

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 type hash from ``share/<pkg>/msg/<Type>.json`` ("" when absent)."""
        pkg, kind, name = split_type_name(type_name)
        path = self._find(pkg, kind, name, ".json")
        if path is None:
            return ""
        full = f"{pkg}/{kind}/{name}"
        try:
            hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        except (OSError, ValueError):
            return ""
        for entry in hashes:
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
        return ""

    def _full_text(self, root: str, ext: str, tag: str) -> str:
        seen: set[str] = set()

        def deps_of(type_name: str, text: str) -> list[str]:
            pkg = split_type_name(type_name)[0]
            if ext == ".idl":
                return sorted(set(_IDL_INCLUDE.findall(text)))
            found: set[str] = set()
            for t in _MSG_FIELD_TYPE.findall(text):
                if t in _PRIMITIVE_TYPES:
                    continue
                found.add(t if "/" in t else f"{pkg}/{t}")
            return sorted(found)  # rosbag2 keeps them in a std::set: sorted

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise BagError(f"dependency recursion too deep resolving {root}")
            text = self._read(type_name, ext)
            out = text
            for dep in deps_of(type_name, text):
                if dep in seen:
                    continue
                seen.add(dep)
                out += f"\n{_SEPARATOR}\n{tag}: {dep}\n" + append(dep, depth - 1)
            return out

        return append(root, 50)

    def definition(self, type_name: str) -> MessageDefinition:
        """The full text of ``type_name`` with all dependencies (rosbag2's format).

        Falls back to the .idl files like rosbag2 when there is no .msg, and to an empty
        definition with encoding ``unknown`` when there is neither.
        """
        if type_name in self._definitions:
            return self._definitions[type_name]
        type_hash = self.type_hash(type_name)
        try:
            d = MessageDefinition(
                type_name, "ros2msg", self._full_text(type_name, ".msg", "MSG"), type_hash
            )
        except DefinitionNotFoundError:
            try:
                text = f"{_SEPARATOR}\nIDL: {type_name}\n" + self._full_text(
                    type_name, ".idl", "IDL"
                )
                d = MessageDefinition(type_name, "ros2idl", text, type_hash)
            except DefinitionNotFoundError:
                d = MessageDefinition(type_name, "unknown", "", type_hash)
        self._definitions[type_name] = d
        return d
