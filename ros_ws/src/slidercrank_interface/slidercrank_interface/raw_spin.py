"""A spin loop for nodes that only subscribe: wait once, then take every queued message.

Why not an rclpy executor (measured here, rclpy 7.1.6, 2 topics x 1 kHz of JointState +
WrenchStamped from another process, raw subscriptions with empty callbacks, 5 s)::

    SingleThreadedExecutor, callback(msg, info)   40.6 % of a core
    EventsExecutor,          callback(msg)         11.9 % of a core
    EventsExecutor,          callback(msg, info)   SystemError: null argument to internal routine
    this loop,               callback(msg, info)   12.8 % of a core

A recorder needs the message info (the send time is its ``source_timestamp``), which rclpy
7.1.6's EventsExecutor cannot deliver; the SingleThreadedExecutor costs a third of a core per
2 kHz because it returns to the wait set for every single message. This loop waits on all
subscriptions of the node, then drains every one (``take_message`` until empty) and calls
its callback with the message info when the callback takes two arguments - what
``rclpy.wait_for_message`` does for one message, done for all. Only subscriptions are served:
the node must not have timers or services that need spinning (create it with
``start_parameter_services=False``); periodic work goes into ``on_tick``. The /clock
subscription of ``use_sim_time`` is a subscription like any other and is served too.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Container
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

MAX_TAKE_PER_WAKE = 1000
"""Messages taken from one subscription per wake-up, so one busy topic cannot starve others."""


class DrainedOnly(CallbackGroup):
    """Callback group of subscriptions that only :func:`spin_draining` serves.

    An executor beside the loop (:func:`~slidercrank_interface.ros_main.serve_draining`: the
    node's timers, services, parameters) would otherwise put them in its wait set on every turn
    and take their messages through its task machinery; in this group it never sees them.
    """

    def can_execute(self, entity: object) -> bool:
        return False

    def beginning_execution(self, entity: object) -> bool:
        return False

    def ending_execution(self, entity: object) -> None:
        pass


def raw_publisher(publisher: Publisher) -> Callable[[bytes], None]:
    """``publisher.publish`` for pre-serialized CDR ``bytes`` only, on the handle itself.

    :meth:`rclpy.publisher.Publisher.publish` tests the message's type twice and looks up the
    handle on every call; a hot path that publishes only bytes skips that (docs/realtime.md).

    :param publisher: a publisher of the node; the returned callable must not outlive it.
    :returns: ``publish(data)``: the same ``publish_raw`` under the handle's guard.
    """
    handle = publisher.handle
    publish_raw = handle.publish_raw

    def publish(data: bytes) -> None:
        with handle:
            publish_raw(data)

    return publish


def _wants_info(callback: Callable[..., object]) -> bool:
    try:
        inspect.signature(callback).bind(object())
        return False
    except TypeError:
        return True


def spin_draining(
    node: Node,
    should_stop: Callable[[], bool],
    on_tick: Callable[[], None] | None = None,
    tick_s: float = 0.05,
    after_wake: Callable[[], None] | None = None,
    gather_s: float = 0.0,
) -> None:
    """Serve ``node``'s subscriptions until ``should_stop()`` returns true.

    :param node: the node whose subscriptions (present and future) are served.
    :param should_stop: checked after every wake-up (at least every ``tick_s``).
    :param on_tick: called about every ``tick_s`` seconds, on this thread (it may create
        subscriptions: the wait set is rebuilt when their number changes).
    :param tick_s: period of ``on_tick`` and longest wait [s].
    :param after_wake: called once all messages of a wake-up were handled (a node that wants
        to act on the newest of them only, not on each in turn).
    :param gather_s: after a wake-up that took messages, let the next ones gather in the
        middleware this long before waiting again [s]: a node that needs no low latency (the
        recorder) pays the wait's fixed cost once per batch instead of once per message.
    """
    context = node.context
    wait_set = None
    known: list[Subscription] = []
    # Per subscription, looked up once (at 2 kHz the attribute lookups cost as much as a take):
    # (handle, its pointer, message type, raw, callback, whether it takes the message info).
    entries: list[tuple[Any, int, Any, bool, Callable[..., None], bool]] = []
    next_tick = time.monotonic()
    while not should_stop() and context.ok():
        now = time.monotonic()
        if now >= next_tick:
            if on_tick is not None:
                on_tick()
            next_tick = now + tick_s
        subs: list[Subscription] = list(node.subscriptions)
        if not subs:
            time.sleep(max(0.0, min(tick_s, next_tick - time.monotonic())))
            continue
        if subs != known:  # (list equality tests identity first: cheap when unchanged)
            if len(subs) != len(known):
                wait_set = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
            known = subs
            entries = [
                (s.handle, s.handle.pointer, s.msg_type, s.raw, s.callback, _wants_info(s.callback))
                for s in subs
            ]
        assert wait_set is not None
        wait_set.clear_entities()
        for entry in entries:
            wait_set.add_subscription(entry[0])
        timeout_ns = max(0, int((next_tick - time.monotonic()) * 1e9))
        wait_set.wait(timeout_ns)
        ready: Container[int] = wait_set.get_ready_entities("subscription")
        if ready and gather_s:
            time.sleep(gather_s)
        # Every subscription, not only the ready ones, as the floor does: the other half of a
        # sample (the plant publishes its two topics back to back) has often arrived since the
        # wait returned, and a take that finds nothing costs far less than another wake-up.
        for handle, _pointer, msg_type, raw, callback, with_info in entries if ready else ():
            with handle:
                for _ in range(MAX_TAKE_PER_WAKE):
                    taken = handle.take_message(msg_type, raw)
                    if taken is None:
                        break
                    if with_info:
                        callback(taken[0], taken[1])
                    else:
                        callback(taken[0])
        if after_wake is not None:  # also after a tick: its executor may have taken a message
            after_wake()
