"""The one QoS adapter: the request that matches every publisher's offer (docs/contract.md §3).

Used by every reader that subscribes to what it finds on the graph rather than to a profile it
fixes: the recorder, the live view and the conformance suite.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def adapted_request(
    offers: Sequence[QoSProfile],
    depth: int,
    durability: DurabilityPolicy = DurabilityPolicy.TRANSIENT_LOCAL,
) -> QoSProfile:
    """The keep-last request of ``depth`` that matches every offer (rosbag2's
    ``adapt_request_to_offers``).

    - Reliability: reliable when every offer is reliable, else best effort (a reliable request
      does not match a best-effort offer).
    - Durability: transient local when every offer is transient local *and* the reader wants it
      (``durability``), else volatile (a transient-local request does not match a volatile
      offer). A recorder wants it (the history a late joiner gets); a reader of live samples
      passes ``VOLATILE``.
    - No offers: best effort, volatile, which matches any publisher that appears later.

    :param offers: the publishers' offered profiles (``get_publishers_info_by_topic``).
    :param depth: history depth of the request.
    :param durability: the durability the reader wants at most.
    """
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    transient = (
        bool(offers)
        and durability == DurabilityPolicy.TRANSIENT_LOCAL
        and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
