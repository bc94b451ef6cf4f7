"""Taking every message a subscription has waiting, in one callback.

The executor hands a subscription's callback one message at a time and may run a timer in
between. ``take_pending`` takes the rest of the reader's queue at once, so a burst that arrived
together (a late joiner's transient-local history, a burst of commands) is applied together:
no timer callback sees half of it."""
from __future__ import annotations

from typing import Iterator


def take_pending(subscription) -> Iterator[object]:
    """The messages waiting in ``subscription``'s reader queue now, oldest first (raw bytes if
    the subscription is raw), without waiting for more."""
    while True:
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return
        yield taken[0]
