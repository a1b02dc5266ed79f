"""Core tier: the QoS the docs state is the QoS the code uses (docs/contract.md §3 and
docs/rig-driver.md against slidercrank_interface/contract_qos.py)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from slidercrank_interface import contract_qos as itf

DOCS = Path(__file__).resolve().parents[2] / "docs"
RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best effort": ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient local": DurabilityPolicy.TRANSIENT_LOCAL,
}


def qos_rows(doc: Path) -> dict[str, tuple[str, str, int]]:
    """``constant -> (reliability, durability, depth)`` of every table row that names a
    ``*_QOS`` constant in its first cell and has reliability, durability and history columns."""
    rows = {}
    for line in doc.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 5 or not re.fullmatch(r"`[A-Z_]+_QOS`", cells[0]):
            continue
        depth = re.search(r"keep last ([\d  ,]+)", cells[-1])
        assert depth, f"{doc.name}: no 'keep last N' in {line!r}"
        rows[cells[0].strip("`")] = (
            cells[-3],
            cells[-2],
            int(re.sub(r"[^\d]", "", depth.group(1))),
        )
    return rows


def constants() -> dict[str, QoSProfile]:
    return {n: v for n, v in vars(itf).items() if n.endswith("_QOS") and isinstance(v, QoSProfile)}


def test_the_contract_states_every_qos_constant_as_the_code_has_it():
    rows = qos_rows(DOCS / "contract.md")
    assert set(rows) == set(constants()), "docs/contract.md §3 names another set of profiles"
    for name, (reliability, durability, depth) in rows.items():
        qos = constants()[name]
        assert RELIABILITY[reliability] == qos.reliability, name
        assert DURABILITY[durability] == qos.durability, name
        assert depth == qos.depth, f"{name}: the docs say keep last {depth}, the code {qos.depth}"


@pytest.mark.parametrize("doc", ["contract.md", "rig-driver.md"])
def test_every_qos_name_in_the_docs_exists_and_the_command_reader_is_control_reader_qos(doc):
    text = (DOCS / doc).read_text(encoding="utf-8")
    named = set(re.findall(r"`([A-Z_]+_QOS)`", text))
    assert named and named <= set(constants()), named - set(constants())
    # The driver's command subscription reads with CONTROL_READER_QOS (node.py); COMMAND_QOS is
    # the commander's writer: the docs once said otherwise. Every sentence naming COMMAND_QOS
    # speaks of the writer.
    assert "`CONTROL_READER_QOS`" in text
    rows = [line for line in text.splitlines() if line.startswith("|")]
    prose = "\n".join(line for line in text.splitlines() if not line.startswith("|"))
    for unit in rows + re.split(r"(?<=[.;])\s+|\n\s*\n", prose):
        if "`COMMAND_QOS`" in unit:
            assert re.search(r"writer|publish|commander", unit), f"{doc}: {unit!r}"
    for row in qos_rows(DOCS / doc).items():
        name, (reliability, durability, depth) = row
        assert (reliability, durability, depth) == qos_rows(DOCS / "contract.md")[name]


def test_the_depths_in_prose_match_the_code():
    # "SENSOR_QOS: reliable, volatile, keep last N" and similar sentences in the guide.
    for doc in ("contract.md", "rig-driver.md"):
        text = (DOCS / doc).read_text(encoding="utf-8")
        for name, depth in re.findall(r"`([A-Z_]+_QOS)`[^|\n]{0,40}?keep last ([\d  ,]+)", text):
            assert int(re.sub(r"[^\d]", "", depth)) == constants()[name].depth, (doc, name)
