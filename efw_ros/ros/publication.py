"""When the nodes publish: the publication grid (``SampleGrid``: stamps on a fixed grid of the node
clock, missed samples caught up, each the exact closed form at its own stamp) and the history of
segments each node's Timeline keeps for late samples and clock jumps (``HISTORY``)."""
from __future__ import annotations

import math

#: segments each node's Timeline keeps (servo_node and wing_node alike) of those started by the
#: present: late samples (0.25 s of SampleGrid catch-up) and a clock jump back are evaluated from
#: them. A trajectory's pieces scheduled ahead are kept besides (``Timeline._trim``; the wing
#: knows the servo's present from each segment's issue time)
HISTORY = 512
#: segments servo_node schedules ahead at most (trajectory pieces not begun yet): a trajectory of
#: the largest max_trajectory_points (1000) and a few more; this bounds what both nodes keep
#: beyond HISTORY
MAX_SCHEDULED = 1024

class SampleGrid:
    """Publication times on a fixed grid t_k = anchor + k·period [integer ns of the node clock].

    ``due(now)`` returns the grid times in (last published, now], at most ``max_burst`` (the
    newest): a timer callback that comes late (a busy CPU) publishes the samples it missed, each
    the exact closed form at its own stamp, so the stamps keep the nominal rate."""

    def __init__(self, rate_hz: float, anchor_ns: int, max_burst: int):
        self.period_ns = max(1, int(round(1e9 / rate_hz)))
        self.max_burst = max(1, int(max_burst))
        self.restart(anchor_ns)

    def restart(self, anchor_ns: int) -> None:
        """Start the grid afresh at ``anchor_ns`` (after the clock jumped back)."""
        self.anchor_ns = int(anchor_ns)
        self.last_ns = None

    def due(self, now_ns: int) -> list:
        if now_ns < self.anchor_ns:
            return []
        p = self.period_ns
        newest = self.anchor_ns + (now_ns - self.anchor_ns) // p * p
        first = newest if self.last_ns is None else max(self.last_ns + p, newest - (self.max_burst - 1) * p)
        if first > newest:
            return []
        self.last_ns = newest
        return list(range(first, newest + 1, p))


def sample_grid(node, rate_hz: float, catch_up_s: float = 0.25, lead_ns: int = 0) -> SampleGrid:
    """A SampleGrid at ``rate_hz`` anchored just before now (the node's timer starts now), catching
    up at most ``catch_up_s`` of missed samples; ``lead_ns`` earlier for a node that evaluates a
    sample ``lead_ns`` after its stamp (wing_node's ``publish_delay_ms``)."""
    now = int(node.get_clock().now().nanoseconds)
    return SampleGrid(rate_hz, max(0, now - 50_000 - int(lead_ns)), max(1, int(math.ceil(catch_up_s * rate_hz))))
