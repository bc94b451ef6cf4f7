"""Taking every message a subscription has waiting, in one callback, and counting the messages
lost before it.

The executor hands a subscription's callback one message at a time and may run a timer in
between (and every hand-over is a full executor wake-up, ~0.5 ms of rclpy's Python on a busy
machine). ``take_pending`` takes the rest of the reader's queue at once, so a burst that arrived
together (a late joiner's transient-local history, a burst of commands) is applied together: no
timer callback sees half of it, and a 1 kHz command stream costs one wake-up per burst.

``Intake`` is a subscription built that way: its callback receives the delivered message with
its message info, takes the waiting ones with theirs, counts the messages lost before they
could be taken from the publishers' publication sequence numbers (``SequenceGaps``: a keep-last
reader queue that overflowed drops the oldest, a writer's history that overflowed before its
reader acknowledged, a best-effort transport) and hands the node the batch and the count.
"""
from __future__ import annotations

from typing import Callable, Iterator, List, Optional, Tuple

#: publishers whose sequence numbers ``SequenceGaps`` follows at once (the least recently seen
#: is forgotten beyond that: a restarted publisher starts a new count)
MAX_PUBLISHERS = 16


def take_pending(subscription, with_info: bool = False) -> Iterator[object]:
    """The messages waiting in ``subscription``'s reader queue now, oldest first (raw bytes if
    the subscription is raw), without waiting for more; ``with_info``: (message, message info)
    pairs (rmw's info dict: 'publication_sequence_number', 'source_timestamp', ...)."""
    while True:
        taken = _take_one(subscription)
        if taken is None:
            return
        yield taken if with_info else taken[0]


def _take_one(subscription):
    """(message, message info) of the oldest message waiting in ``subscription``'s queue, or None."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, subscription.raw)


class SequenceGaps:
    """Messages lost between the publishers and this reader, from the publication sequence
    numbers in the message infos (each publisher numbers its publications 1, 2, 3, ...).

    rclpy's message info names no publisher, so ``see`` continues the publisher whose last
    number is the largest below the new one (a new publisher, or a number no publisher is
    below, starts a new count: what it published before this reader matched is not lost).
    Exact with one publisher per topic; with several, a gap may be counted against another
    publisher's count, and the total stays right as long as each publisher keeps publishing.
    Readers whose rmw gives no sequence number (None or 0) count nothing."""

    def __init__(self, max_publishers: int = MAX_PUBLISHERS):
        self.max_publishers = max(1, int(max_publishers))
        self._last: List[int] = []          # each publisher's last number, least recently seen first
        self.lost = 0

    def see(self, info) -> int:
        """Messages lost before the one of ``info`` (and added to ``lost``)."""
        seq = info.get("publication_sequence_number") if info else None
        if not seq or seq < 0:
            return 0
        last = self._last
        best = -1
        for i, s in enumerate(last):
            if s < seq and (best < 0 or s > last[best]):
                best = i
        if best < 0:                         # a new publisher (or a restarted one)
            if len(last) >= self.max_publishers:
                last.pop(0)
            last.append(seq)
            return 0
        gap = seq - last.pop(best) - 1
        last.append(seq)
        self.lost += gap
        return gap


class Intake:
    """A subscription whose callback takes every waiting message at once (at most ``max_batch``:
    then the executor runs the node's timers before the next batch, however long the queue) and
    counts the lost ones: ``on_messages(messages, infos, lost)`` gets the batch, oldest first, their
    message infos and the number of messages lost before it (``SequenceGaps``); ``lost`` is the
    total so far."""

    def __init__(self, node, msg_type, topic: str, qos, on_messages: Callable[[list, list, int], None], *,
                 raw: bool = False, gaps: Optional[SequenceGaps] = None, max_batch: Optional[int] = None):
        self._on_messages = on_messages
        self.max_batch = None if max_batch is None else max(1, int(max_batch))
        self.gaps = gaps if gaps is not None else SequenceGaps()
        self.subscription = node.create_subscription(msg_type, topic, self._callback, qos, raw=raw)

    @property
    def lost(self) -> int:
        return self.gaps.lost

    def take(self, msg=None, info=None) -> Tuple[list, list, int]:
        """(messages, infos, lost): ``msg`` (delivered with ``info``) if given and the messages
        waiting behind it, at most ``max_batch``, oldest first, their message infos, and the number
        lost before them. Every
        message goes through here (the callback, and a node's own take between callbacks), so
        the sequence numbers see them all."""
        if msg is None:       # a node's own take between callbacks: most often nothing waits
            first = _take_one(self.subscription)
            if first is None:
                return [], [], 0
            msg, info = first
        see = self.gaps.see
        batch, lost, infos = [], 0, []
        if msg is not None:
            batch.append(msg)
            infos.append(info)
            lost = see(info)
        room = self.max_batch
        if room is None or len(batch) < room:
            for m, i in take_pending(self.subscription, with_info=True):
                lost += see(i)
                batch.append(m)
                infos.append(i)
                if room is not None and len(batch) >= room:
                    break
        return batch, infos, lost

    def _callback(self, msg, info):
        self._on_messages(*self.take(msg, info))
