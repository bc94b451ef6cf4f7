"""``efw record``: record efw_ros topics into a rosbag2 bag (mcap or sqlite3) without rosbag2.
``--namespace NS`` (repeatable) records them under each namespace: two wings of
efw_pair.launch.py are ``-n left_wing -n right_wing``."""
from __future__ import annotations

import sys

from ..interfaces.topics import EFW_TOPICS, namespaced
from ..ros.recorder import STORAGES, record

HELP = "record efw_ros topics into a rosbag2 bag (mcap or sqlite3) until --duration or Ctrl-C"


def add_arguments(p) -> None:
    p.add_argument("topics", nargs="*", metavar="TOPIC",
                   help=f"topics to record (default: {' '.join(EFW_TOPICS)})")
    p.add_argument("--out", "-o", required=True, help="bag directory to create (must not exist)")
    p.add_argument("--storage", choices=STORAGES, default="mcap", help="storage plugin (default mcap)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--namespace", "-n", action="append", default=[], metavar="NS",
                   help="record the topics (relative ones) under this namespace; repeat for several wings "
                        "(efw_pair.launch.py: -n left_wing -n right_wing)")


def run(args) -> int:
    def ready():
        print(f"efw record: recording into {args.out} (Ctrl-C to stop)", flush=True)

    def first(topic):
        print(f"efw record: first message on {topic}", flush=True)

    topics = args.topics or None
    if args.namespace:
        topics = [namespaced(ns, t) for ns in args.namespace for t in (args.topics or EFW_TOPICS)]
    counts = record(args.out, topics, storage=args.storage, duration=args.duration,
                    ready=ready, on_first_message=first)
    # the bag is closed and SIGINT/SIGTERM are ignored: a further Ctrl-C changes nothing
    width = max((len(t) for t in counts), default=5)
    for topic, n in counts.items():
        print(f"  {topic:<{width}}  {n:8d} messages")
    print(f"efw record: wrote {sum(counts.values())} messages to {args.out}", flush=True)
    sys.stdout.flush()
    return 0
