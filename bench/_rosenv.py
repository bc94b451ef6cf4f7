"""What every node benchmark sets up before it imports rclpy: the repository and test/ on
sys.path (for ``nodetools``), discovery on this machine only, its own domain and log directory.
``import _rosenv`` first (bench/ is the script's directory, so it is on sys.path); ``make bench``
skips files starting with ``_``."""
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (str(ROOT / "test"), str(ROOT)):
    if _p not in sys.path:
        sys.path.insert(0, _p)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(int.from_bytes(os.urandom(1), "little") % 100 + 1))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="efw_bench_log_"))
