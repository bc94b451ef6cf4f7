"""``efw record``: record efw_ros topics into a rosbag2 bag (mcap or sqlite3) without rosbag2."""
from __future__ import annotations

import signal
import sys

from ..interfaces.topics import EFW_TOPICS
from ..ros.recorder import STORAGES, record

HELP = "record efw_ros topics into a rosbag2 bag (mcap or sqlite3) until --duration or Ctrl-C"


def add_arguments(p) -> None:
    p.add_argument("topics", nargs="*", metavar="TOPIC",
                   help=f"topics to record (default: {' '.join(EFW_TOPICS)})")
    p.add_argument("--out", "-o", required=True, help="bag directory to create (must not exist)")
    p.add_argument("--storage", choices=STORAGES, default="mcap", help="storage plugin (default mcap)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")


def run(args) -> int:
    def ready():
        print(f"efw record: recording into {args.out} (Ctrl-C to stop)", flush=True)

    def first(topic):
        print(f"efw record: first message on {topic}", flush=True)

    counts = record(args.out, args.topics or None, storage=args.storage, duration=args.duration,
                    ready=ready, on_first_message=first)
    # the bag is closed: a second Ctrl-C while the counts print changes nothing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    width = max((len(t) for t in counts), default=5)
    for topic, n in counts.items():
        print(f"  {topic:<{width}}  {n:8d} messages")
    print(f"efw record: wrote {sum(counts.values())} messages to {args.out}", flush=True)
    sys.stdout.flush()
    return 0
