"""Command-line checks shared by every entry point of the project (no rclpy here).

The convention (docs/bad-input.md): every argument is checked before any work starts; a bad one
stops the program with exit code 1 and ONE line on stderr that names the argument, the value and
what is allowed; no traceback for a user's error; nothing is created before the checks pass.

* :class:`ArgumentParser`: argparse with that convention (argparse itself prints the usage and
  exits 2).
* ``type=`` callables for argparse: :func:`number`, :func:`domain_id`; :func:`check_values`
  for numbers that come as ROS parameters (a :class:`Range` each).
* Checks of paths and the environment, raising :class:`UsageError`: :func:`output_dir`,
  :func:`existing_path`, :func:`check_domain_env`.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

EXIT_USAGE = 1
# ROS 2 on Linux: domain ids 0..101 are safe; up to 232 work with few participants per host;
# above 232 the DDS port numbers overflow (docs.ros.org, "The ROS_DOMAIN_ID").
DOMAIN_ID_MAX = 232


class UsageError(ValueError):
    """A bad argument given by the user; ``str()`` is the whole one-line message."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the project's error convention: one line on stderr, exit code 1."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: message`` and exit 1 (argparse prints its usage and exits 2)."""
        self.exit(EXIT_USAGE, f"{self.prog}: {message} (see --help)\n")


def fail(prog: str, exc: BaseException | str) -> int:
    """Print ``prog: <message>`` on stderr; return :data:`EXIT_USAGE` (``return fail(...)``)."""
    print(f"{prog}: {exc}", file=sys.stderr, flush=True)
    return EXIT_USAGE


@dataclass(frozen=True)
class Range:
    """What a number may be: finite, within optional limits, perhaps an integer; with a unit."""

    minimum: float | None = None
    maximum: float | None = None
    min_inclusive: bool = True
    max_inclusive: bool = True
    integer: bool = False
    unit: str = ""

    def allowed(self) -> str:
        """The range in words, e.g. ``a finite number > 0 and <= 100 [s]``."""
        kind = "an integer" if self.integer else "a finite number"
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>=' if self.min_inclusive else '>'} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"{'<=' if self.max_inclusive else '<'} {self.maximum:g}")
        text = f"{kind} {' and '.join(parts)}" if parts else kind
        return f"{text} [{self.unit}]" if self.unit else text

    def contains(self, value: float) -> bool:
        """Whether ``value`` is allowed."""
        ok = math.isfinite(value) and (not self.integer or float(value).is_integer())
        if ok and self.minimum is not None:
            ok = value >= self.minimum if self.min_inclusive else value > self.minimum
        if ok and self.maximum is not None:
            ok = value <= self.maximum if self.max_inclusive else value < self.maximum
        return ok


def number(
    minimum: float | None = None, maximum: float | None = None, **kw: Any
) -> Callable[[str], float]:
    """An argparse ``type=`` for a number in :class:`Range` ``(minimum, maximum, **kw)``.

    The error names the value and the allowed range; argparse adds the argument's name.
    """
    rng = Range(minimum, maximum, **kw)

    def parse(text: str) -> float:
        try:
            value: float = int(text) if rng.integer else float(text)
        except ValueError:
            value = math.nan
        if not rng.contains(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected {rng.allowed()}")
        return value

    parse.__name__ = "integer" if rng.integer else "number"  # argparse's fallback message uses it
    return parse


def check_values(values: Mapping[str, Any], ranges: Mapping[str, Range]) -> None:
    """Check numbers that did not come through argparse (the ROS parameters of a tool).

    :raises UsageError: ``parameter '<name>' = <value> is not allowed: expected <range>``.
    """
    for name, rng in ranges.items():
        value = values[name]
        if not rng.contains(float(value)):
            raise UsageError(
                f"parameter {name!r} = {value!r} is not allowed: expected {rng.allowed()}"
            )


def domain_id(text: str) -> int:
    """An argparse ``type=`` for a ROS domain id (0..232)."""
    return int(number(0, DOMAIN_ID_MAX, integer=True)(text))


def check_domain_env(environ: MutableMapping[str, str] | None = None) -> None:
    """Check ``ROS_DOMAIN_ID`` when it is set (rcl would fail later or wait on a dead domain).

    :raises UsageError: naming the variable, its value and the allowed range.
    """
    env = os.environ if environ is None else environ
    text = env.get("ROS_DOMAIN_ID")
    if text is None or text == "":
        return
    try:
        domain_id(text)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"environment variable ROS_DOMAIN_ID: {exc}") from None


def output_dir(path: Path | str, arg: str, *, must_not_exist: bool = False) -> Path:
    """Check that directory ``path`` exists or can be created, without creating anything.

    :param arg: the argument's name for the message (``--out``).
    :param must_not_exist: the directory must not exist yet, or be empty (a bag directory).
    :raises UsageError: ``path`` is a file, a non-empty directory where one must not exist, or
        its nearest existing parent is not a writable directory.
    """
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise UsageError(f"{arg} '{p}': exists and is not a directory")
        if must_not_exist and any(p.iterdir()):
            raise UsageError(f"{arg} '{p}': already exists and is not empty (give a new directory)")
        if not os.access(p, os.W_OK | os.X_OK):
            raise UsageError(f"{arg} '{p}': the directory is not writable")
        return p
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{arg} '{p}': cannot be created, '{parent}' is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{arg} '{p}': cannot be created, '{parent}' is not writable")
    return p


def existing_path(path: Path | str, arg: str, *, kind: str = "path") -> Path:
    """Check that ``path`` exists (``kind``: ``file``, ``directory`` or ``path``: either).

    :raises UsageError: naming the argument, the path and what was expected.
    """
    p = Path(path)
    if not p.exists():
        raise UsageError(f"{arg} '{p}': no such {kind if kind != 'path' else 'file or directory'}")
    if kind == "file" and not p.is_file():
        raise UsageError(f"{arg} '{p}': is not a file")
    if kind == "directory" and not p.is_dir():
        raise UsageError(f"{arg} '{p}': is not a directory")
    return p


# rcl's rules (rcl/validate_topic_name.c): tokens of letters, digits and '_', not starting
# with a digit; absolute, relative or private ('~'). No substitutions ({node}) here.
_NAME_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_TOPIC_NAME = re.compile(
    rf"^(~|~/{_NAME_TOKEN}(/{_NAME_TOKEN})*|/?{_NAME_TOKEN}(/{_NAME_TOKEN})*)$"
)


def topic_name_problem(name: str) -> str | None:
    """Why ``name`` is not a legal ROS topic name, None when it is."""
    if _TOPIC_NAME.match(name):
        return None
    return (
        f"{name!r} is not a legal topic name (tokens of letters, digits and '_', not starting "
        "with a digit, separated by '/')"
    )
