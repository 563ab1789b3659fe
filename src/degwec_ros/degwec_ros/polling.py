"""Subscriptions read from a timer instead of an executor wake-up per message.

An executor wake-up costs more than handling one message here (some hundred microseconds
with rclpy's own executor), and the recorder and the run monitor receive many messages per
control step without having to react to any one of them at once.  Their subscriptions
belong to a :class:`PolledGroup` (the executor never waits on them) and a steady timer takes
everything queued with :func:`take_all`.  The subscription's queue (its QoS depth) holds
what arrives between two polls.
"""

from __future__ import annotations

from typing import Iterator

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle

from degwec_ros._rclpy_private import take_message

__all__ = ["PolledGroup", "never_called", "take_all", "DRAIN_LIMIT"]

#: Messages taken from one subscription per poll at most (queue depths are lower).
DRAIN_LIMIT = 100_000


class PolledGroup(CallbackGroup):
    """Callback group whose entities the executor never waits on nor executes."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def never_called(_msg) -> None:
    """Placeholder callback of a polled subscription (see :class:`PolledGroup`)."""


def take_all(subscription, raw: bool = False) -> Iterator[tuple]:
    """``(message, message_info)`` of every message queued on ``subscription``, oldest first.

    ``raw=True`` gives the serialized bytes.  Stops quietly when the subscription has been
    destroyed (e.g. while the node stops).
    """
    try:
        with subscription.handle:
            for _ in range(DRAIN_LIMIT):
                taken = take_message(subscription, raw)
                if taken is None:
                    return
                yield taken
    except InvalidHandle:
        return
