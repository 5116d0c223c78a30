"""Subscriptions read in batches on a timer, not one executor wake-up per message.

rclpy's executor rebuilds its wait set and runs one callback per message. At the twin's
~200 Hz of /joint_states and as many /clock messages, that per-message overhead was most of
what recorder_node cost the machine (the twin's competitor for the CPU). A subscription in
`PolledGroup` is never waited on: the node's own timer takes whatever is queued (`drain`),
one wake-up per period however many messages arrived. The middleware keeps the queue (the
subscription's QoS depth), and each message keeps its own receive time (the info's
`received_timestamp`), so nothing is lost but the latency of one period.
"""
from __future__ import annotations

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle

DRAIN_LIMIT = 10_000      # messages taken from one subscription at one drain, at most


class PolledGroup(CallbackGroup):
    """A callback group the executor never waits on or runs: its subscriptions are drained."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _never(_msg) -> None:
    raise RuntimeError('a polled subscription is drained, never called back')


def subscribe(node, msg_type, topic: str, qos, group: PolledGroup, raw: bool = False):
    """A subscription of `node` that only `drain` reads (no QoS-event handlers either)."""
    return node.create_subscription(
        msg_type, topic, _never, qos, callback_group=group, raw=raw,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))


def drain(subscription, limit: int = DRAIN_LIMIT) -> list:
    """Everything queued on `subscription` -> [(message, info)], oldest first.

    message: the message (its CDR bytes if the subscription is raw); info: rmw's message
    info, `received_timestamp` and `source_timestamp` in ns of the system clock.
    """
    taken = []
    try:
        with subscription.handle:
            while len(taken) < limit:
                got = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                if got is None:
                    break
                taken.append(got)
    except InvalidHandle:           # destroyed meanwhile (the node is stopping)
        pass
    return taken
