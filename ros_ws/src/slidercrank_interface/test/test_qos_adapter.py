"""Core tier: the one QoS adapter (slidercrank_interface.qos_adapter), used by the recorder,
the live view and the conformance suite. No node: rmw's own compatibility check judges every
request."""

from __future__ import annotations

import itertools

import pytest
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)

from slidercrank_interface import contract_qos as itf
from slidercrank_interface.qos_adapter import adapted_request

R, BE = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
TL, VOL = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE


def offer(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> QoSProfile:
    # As the graph reports an offer (get_publishers_info_by_topic): liveliness automatic.
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=7,
        reliability=reliability,
        durability=durability,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


def matches(pub: QoSProfile, sub: QoSProfile) -> bool:
    """rmw's verdict: no ERROR (a WARNING only says a policy is left to the rmw's default)."""
    return qos_check_compatible(pub, sub)[0] != QoSCompatibility.ERROR


KINDS = [offer(r, d) for r in (R, BE) for d in (TL, VOL)]


@pytest.mark.parametrize("want", [TL, VOL])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_request_matches_every_offer_and_is_the_strongest_that_does(n, want):
    for offers in itertools.combinations_with_replacement(KINDS, n):
        req = adapted_request(offers, 42, want)
        for o in offers:
            assert matches(o, req), (o, req, qos_check_compatible(o, req))
        all_reliable = all(o.reliability == R for o in offers)
        all_transient = all(o.durability == TL for o in offers)
        assert req.reliability == (R if all_reliable else BE), offers
        assert req.durability == (TL if all_transient and want == TL else VOL), (offers, want)
        assert (req.history, req.depth) == (HistoryPolicy.KEEP_LAST, 42)


def test_a_stronger_request_would_not_match():
    # Why the rule weakens: rmw refuses a reliable reader for a best-effort writer and a
    # transient-local reader for a volatile one.
    assert not matches(offer(BE, VOL), offer(R, VOL))
    assert not matches(offer(R, VOL), offer(R, TL))
    assert matches(offer(R, TL), offer(R, TL))


def test_no_offer_gives_the_request_any_publisher_matches():
    req = adapted_request([], 5)
    assert (req.reliability, req.durability, req.depth) == (BE, VOL, 5)
    for o in KINDS:
        assert matches(o, req)


def test_the_contract_profiles_adapt_to_themselves():
    # What the conformance suite subscribes with against a conforming driver: the profile itself.
    for profile in (itf.SENSOR_QOS, itf.STATUS_QOS, itf.DIAGNOSTICS_QOS, itf.CLOCK_QOS):
        req = adapted_request([profile], profile.depth, profile.durability)
        assert (req.reliability, req.durability, req.depth) == (
            profile.reliability,
            profile.durability,
            profile.depth,
        )
