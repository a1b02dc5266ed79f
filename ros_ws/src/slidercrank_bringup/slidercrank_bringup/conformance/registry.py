"""One registered check per clause of ``config/contract.yaml``, and the gate every check passes.

A check is a function ``(context, observation) -> Verdict`` of the frozen observation a phase
returned (:mod:`.observations`); ``@clause("ID")`` registers it. Whether it runs is decided here
from the contract alone (its ``read_only``, ``modes`` and ``needs``, read from the YAML, never
copied): n/a for a
read-only source or the other clock mode, blocked when a clause it needs failed or has not run.
No rclpy here, so the gate is tested without a graph (``tests/core``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from slidercrank_bringup.conformance.contract import Clause, Contract, Result, Status
from slidercrank_bringup.conformance.records import Verdict

# The modules that register the checks, one per clause family.
FAMILIES = (
    "slidercrank_bringup.conformance.interface",
    "slidercrank_bringup.conformance.data",
    "slidercrank_bringup.conformance.stamps",
    "slidercrank_bringup.conformance.timing",
    "slidercrank_bringup.conformance.status",
    "slidercrank_bringup.conformance.commands",
    "slidercrank_bringup.conformance.faults",
    "slidercrank_bringup.conformance.lifecycle",
    "slidercrank_bringup.conformance.actuation",
    "slidercrank_bringup.conformance.loop",
)

CheckFn = Callable[[Any, Any], Verdict]
F = TypeVar("F", bound=CheckFn)


class BlockedError(Exception):
    """Raised by a check whose clause cannot be tested now for a reason the contract's ``needs``
    do not capture (e.g. no fault is latched to clear); its message is the detail."""


@dataclass(frozen=True)
class Check:
    """A registered check."""

    clause_id: str
    fn: CheckFn
    not_applicable_why: str
    """The report's detail when the clause does not apply in this clock mode."""


_REGISTRY: dict[str, Check] = {}


def clause(clause_id: str, *, not_applicable_why: str = "") -> Callable[[F], F]:
    """Register the decorated function as the check of ``clause_id``.

    :param not_applicable_why: why the clause is n/a in the clock modes it does not list.
    :raises ValueError: ``clause_id`` already has a check.
    """

    def register(fn: F) -> F:
        if clause_id in _REGISTRY:
            have = _REGISTRY[clause_id].fn
            raise ValueError(
                f"clause {clause_id} has two checks: {have.__module__}.{have.__qualname__} "
                f"and {fn.__module__}.{fn.__qualname__}"
            )
        _REGISTRY[clause_id] = Check(clause_id, fn, not_applicable_why)
        return fn

    return register


def registry() -> Mapping[str, Check]:
    """Every registered check by clause id (the family modules imported first)."""
    for name in FAMILIES:
        importlib.import_module(name)
    return dict(_REGISTRY)


def family_ids(contract: Contract, *families: str) -> list[str]:
    """The ids of the clauses whose checks the named family modules (``"data"`` for
    :mod:`.data` ...) register, in the contract's order."""
    modules = {f"slidercrank_bringup.conformance.{name}" for name in families}
    checks = registry()
    return [
        c.id for c in contract.clauses if c.id in checks and checks[c.id].fn.__module__ in modules
    ]


def gate(
    c: Clause, results: Mapping[str, Result], *, read_only: bool, mode: str, why_na: str = ""
) -> Result | None:
    """The n/a or blocked result of ``c`` when it must not run now, else None.

    :param results: the results so far (a need that is missing has not run: blocked).
    :param read_only: the source takes no commands.
    :param mode: the driver's clock mode.
    :param why_na: the detail for a clause that does not apply in ``mode``.
    """
    if read_only and not c.read_only_applicable:
        return Result(c, Status.NOT_APPLICABLE, "read-only source: takes no commands")
    if mode not in c.modes:
        return Result(c, Status.NOT_APPLICABLE, why_na or f"only for {', '.join(c.modes)}")
    bad = [n for n in c.needs if n in results and not results[n].status.ok]
    unknown = [n for n in c.needs if n not in results]
    if bad or unknown:
        return Result(c, Status.BLOCKED, f"needs {', '.join(bad + unknown)}")
    return None


def run_check(
    c: Clause,
    ctx: Any,
    observe: Callable[[], Any],
    results: Mapping[str, Result],
    *,
    read_only: bool,
    mode: str,
) -> Result:
    """Gate ``c`` and, if it may run, run the phase ``observe`` and the registered check on its
    observation (a clause of another contract file that has no check is an ``error``).

    :param ctx: the run's :class:`~.observations.Context`.
    :param observe: the phase (called only when the clause may run); it may raise
        :class:`BlockedError` too.
    """
    check = registry().get(c.id)
    why_na = check.not_applicable_why if check is not None else ""
    gated = gate(c, results, read_only=read_only, mode=mode, why_na=why_na)
    if gated is not None:
        return gated
    if check is None:
        return Result(c, Status.ERROR, "the suite has no check for this clause")
    try:
        verdict = check.fn(ctx, observe())
    except BlockedError as exc:
        return Result(c, Status.BLOCKED, str(exc))
    status = Status.PASS if verdict.ok else Status.FAIL
    return Result(c, status, verdict.detail, verdict.values)
