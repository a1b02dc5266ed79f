"""QoS profiles as rosbag2 stores them (version-9 metadata: enum names as strings, durations
split into sec/nsec), and their YAML form in channel metadata and metadata.yaml."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from slidercrank_bag.metadata import dump_yaml

DURATION_INFINITE_NS = 2**63 - 1
"""rmw's RMW_DURATION_INFINITE, {9223372036 s, 854775807 ns}."""

# rmw enum values (rmw/types.h, Jazzy) and the names rmw_qos_*_to_str() gives them.
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {
    0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available",
}  # fmt: skip
_DURABILITY = {
    0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available",
}  # fmt: skip
_LIVELINESS = {
    0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available",
}  # fmt: skip


def _policy_name(table: Mapping[int, str], value: int | str, what: str) -> str:
    if isinstance(value, str):
        name = value.lower()
        if name not in table.values():
            raise ValueError(
                f"unknown QoS {what} {value!r}; expected one of {sorted(table.values())}"
            )
        return name
    if int(value) not in table:
        raise ValueError(f"unknown QoS {what} value {value}; expected one of {sorted(table)}")
    return table[int(value)]


def _split_ns(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


@dataclass(frozen=True, slots=True)
class QosProfile:
    """One offered QoS profile, as rosbag2 records it (rmw's fields, durations in ns).

    The defaults are what a Fast DDS publisher with rclpy's default profile is seen to offer from
    another process: history is not sent by discovery (``unknown``, depth 0) and the durations are
    infinite.
    """

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = DURATION_INFINITE_NS
    lifespan_ns: int = DURATION_INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = DURATION_INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "history", _policy_name(_HISTORY, self.history, "history"))
        object.__setattr__(
            self, "reliability", _policy_name(_RELIABILITY, self.reliability, "reliability")
        )
        object.__setattr__(
            self, "durability", _policy_name(_DURABILITY, self.durability, "durability")
        )
        object.__setattr__(
            self, "liveliness", _policy_name(_LIVELINESS, self.liveliness, "liveliness")
        )
        for name in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns", "depth"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"QoS {name} = {getattr(self, name)} must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        """The version-9 mapping, keys in rosbag2's order."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _split_ns(int(self.deadline_ns)),
            "lifespan": _split_ns(int(self.lifespan_ns)),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _split_ns(int(self.liveliness_lease_duration_ns)),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> QosProfile:
        """Parse a version-9 (names) or version-8 (integers) mapping."""

        def ns(key: str) -> int:
            t = d.get(key, {"sec": 0, "nsec": 0})
            return int(t["sec"]) * 1_000_000_000 + int(t["nsec"])

        return cls(
            history=d.get("history", "unknown"),
            depth=int(d.get("depth", 0)),
            reliability=d.get("reliability", "reliable"),
            durability=d.get("durability", "volatile"),
            deadline_ns=ns("deadline"),
            lifespan_ns=ns("lifespan"),
            liveliness=d.get("liveliness", "automatic"),
            liveliness_lease_duration_ns=ns("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)),
        )


def dump_qos_profiles(profiles: Sequence[QosProfile]) -> str:
    """The channel-metadata string: a YAML block list, as rosbag2's serialize_rclcpp_qos_vector."""
    if not profiles:
        return ""
    return dump_yaml([p.to_dict() for p in profiles])


def parse_qos_profiles(text: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Parse ``offered_qos_profiles`` from channel metadata (a YAML string) or metadata.yaml."""
    if not text:
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else text
    return [QosProfile.from_dict(item) for item in items or []]
