"""The plant contract as data: ``config/contract.yaml`` loaded, and the report of a check run.

No rclpy here. The YAML names the constants of :mod:`slidercrank_interface.contract_qos` (topic
names, QoS profiles) instead of restating them; :func:`resolve` looks them up, so the contract, the
emulator and every node share one source. Results have four outcomes: ``pass``, ``fail``, ``n/a``
(the clause does not apply: a read-only source, or the other clock) and ``blocked`` (a clause it
needs failed, so it could not be tested); ``error`` marks a check that could not run (e.g. another
node commands the plant). The exit status is 0 only without fail, blocked or error.
"""

from __future__ import annotations

import enum
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

DEFAULT_CONTRACT = Path(__file__).resolve().parents[2] / "config" / "contract.yaml"
CLOCK_MODES = ("realtime", "lockstep")


class ContractError(ValueError):
    """The contract file is malformed or names something that does not exist."""


class Status(enum.Enum):
    """Outcome of one clause."""

    PASS = "pass"
    FAIL = "fail"
    NOT_APPLICABLE = "n/a"
    BLOCKED = "blocked"
    ERROR = "error"

    @property
    def ok(self) -> bool:
        """True for the outcomes that let the suite exit 0."""
        return self in (Status.PASS, Status.NOT_APPLICABLE)


@dataclass(frozen=True)
class Clause:
    """One clause of the contract."""

    id: str
    section: str
    title: str
    read_only_applicable: bool = True
    modes: tuple[str, ...] = CLOCK_MODES
    needs: tuple[str, ...] = ()
    tolerances: Mapping[str, float] = field(default_factory=dict)

    def tol(self, key: str) -> float:
        """A tolerance of this clause.

        :raises ContractError: the clause has no such tolerance.
        """
        try:
            return float(self.tolerances[key])
        except KeyError as exc:
            raise ContractError(f"clause {self.id} has no tolerance {key!r}") from exc


@dataclass(frozen=True)
class Contract:
    """The loaded contract file."""

    path: Path
    clauses: tuple[Clause, ...]
    defaults: Mapping[str, float]
    topics: Mapping[str, Mapping[str, str]]
    services: Mapping[str, Mapping[str, str]]
    parameters_required: Mapping[str, str]
    parameters_optional: Mapping[str, str]
    diagnostics_keys: tuple[str, ...]

    def clause(self, clause_id: str) -> Clause:
        """The clause with ``clause_id``.

        :raises KeyError: no such clause.
        """
        for c in self.clauses:
            if c.id == clause_id:
                return c
        raise KeyError(clause_id)

    @property
    def ids(self) -> tuple[str, ...]:
        """Clause ids in file order."""
        return tuple(c.id for c in self.clauses)


def _interface() -> Any:
    # Imported lazily: contract_qos.py builds rclpy QoS profiles, and loading the contract for its
    # clause list (docs, tests) must not need a ROS environment.
    from slidercrank_interface import contract_qos

    return contract_qos


def resolve(constant: str) -> Any:
    """The value of a constant of :mod:`slidercrank_interface.contract_qos` named in the contract.

    :raises ContractError: no such constant.
    """
    itf = _interface()
    if not hasattr(itf, constant):
        raise ContractError(f"slidercrank_interface.contract_qos has no constant {constant!r}")
    return getattr(itf, constant)


def load_contract(
    path: Path = DEFAULT_CONTRACT, overrides: Mapping[str, float] | None = None
) -> Contract:
    """Read the contract file; ``overrides`` maps ``CLAUSE.key`` to a new tolerance.

    :raises ContractError: unreadable or malformed file, duplicate ids, an unknown ``needs`` or
        override target.
    """
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ContractError(f"cannot read contract {str(path)!r}: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("clauses"), list):
        raise ContractError(f"contract {str(path)!r} needs a 'clauses' list")
    allowed = {"id", "section", "title", "read_only", "modes", "needs", "tolerances"}
    clauses: list[Clause] = []
    for entry in doc["clauses"]:
        unknown = set(entry) - allowed
        if unknown or "id" not in entry:
            raise ContractError(f"contract clause {entry!r}: unknown keys {sorted(unknown)}")
        ro = entry.get("read_only", "applicable")
        if ro not in ("applicable", "not_applicable"):
            raise ContractError(
                f"clause {entry['id']}: read_only must be applicable/not_applicable"
            )
        modes = tuple(entry.get("modes", CLOCK_MODES))
        if not set(modes) <= set(CLOCK_MODES):
            raise ContractError(f"clause {entry['id']}: modes {modes} not in {CLOCK_MODES}")
        clauses.append(
            Clause(
                id=str(entry["id"]),
                section=str(entry.get("section", "")),
                title=str(entry.get("title", "")),
                read_only_applicable=ro == "applicable",
                modes=modes,
                needs=tuple(entry.get("needs", ())),
                tolerances=dict(entry.get("tolerances", {}) or {}),
            )
        )
    ids = [c.id for c in clauses]
    if len(set(ids)) != len(ids):
        raise ContractError(f"contract {str(path)!r}: duplicate clause ids")
    for c in clauses:
        missing = [n for n in c.needs if n not in ids]
        if missing:
            raise ContractError(f"clause {c.id} needs unknown clause(s) {missing}")
    for key, value in (overrides or {}).items():
        cid, _, tkey = key.partition(".")
        matches = [c for c in clauses if c.id == cid]
        if not matches or tkey not in matches[0].tolerances:
            raise ContractError(f"--set {key}: no clause {cid!r} with tolerance {tkey!r}")
        matches[0].tolerances[tkey] = float(value)  # type: ignore[index]
    params = doc.get("parameters", {}) or {}
    return Contract(
        path=Path(path),
        clauses=tuple(clauses),
        defaults={k: float(v) for k, v in (doc.get("defaults", {}) or {}).items()},
        topics=doc.get("topics", {}) or {},
        services=doc.get("services", {}) or {},
        parameters_required=params.get("required", {}) or {},
        parameters_optional=params.get("optional", {}) or {},
        diagnostics_keys=tuple((doc.get("diagnostics", {}) or {}).get("required_keys", ())),
    )


@dataclass
class Result:
    """The outcome of one clause, with what was measured."""

    clause: Clause
    status: Status
    detail: str
    values: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "id": self.clause.id,
            "section": self.clause.section,
            "title": self.clause.title,
            "status": self.status.value,
            "detail": self.detail,
            "values": self.values,
        }


def finish_results(
    contract: Contract, results: Mapping[str, Result], unknown_detail: str = "not run"
) -> list[Result]:
    """Results in contract order; a clause that produced none is an ``error``."""
    return [results.get(c.id, Result(c, Status.ERROR, unknown_detail)) for c in contract.clauses]


def exit_code(results: Iterable[Result]) -> int:
    """0 when every clause passed or does not apply, else 1."""
    return 0 if all(r.status.ok for r in results) else 1


def format_report(results: list[Result], header: Mapping[str, Any]) -> str:
    """The human-readable report: a header, one line per clause, a count line."""
    lines = ["slidercrank plant contract conformance"]
    lines += [f"  {k}: {v}" for k, v in header.items()]
    lines.append("")
    width = max(len(r.clause.id) for r in results)
    for r in results:
        lines.append(f"{r.status.value.upper():8} {r.clause.id:{width}}  {r.clause.title}")
        if r.detail:
            lines.append(f"{'':8} {'':{width}}  -> {r.detail}")
    counts = {s: sum(1 for r in results if r.status is s) for s in Status}
    lines.append("")
    lines.append(
        "  ".join(f"{s.value}: {n}" for s, n in counts.items() if n or s is Status.FAIL)
        + f"   => {'CONFORMS' if exit_code(results) == 0 else 'DOES NOT CONFORM'}"
    )
    return "\n".join(lines)


def report_json(results: list[Result], header: Mapping[str, Any]) -> str:
    """The machine-readable report."""
    return json.dumps(
        {
            "header": dict(header),
            "conforms": exit_code(results) == 0,
            "clauses": [r.as_dict() for r in results],
        },
        indent=1,
        default=_json_default,
    )


def _json_default(value: object) -> object:
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    return str(value)
