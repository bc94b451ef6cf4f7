"""Files efw_ros reads and writes outside the code: the installed ``config/`` files (the paper's
wing, its tables and scenario, the nodes' parameter files) and the output directories of the
tools.

``installed_config(name)`` looks in ``share/efw_ros/config`` of every prefix on
``AMENT_PREFIX_PATH`` that has the efw_ros ament index entry (what colcon and ``make setup``
install, what ``ros2 run`` finds), then in the source tree's ``config/`` (running from a
checkout), then in ``share/efw_ros/config`` of this Python's prefix (a pip install without the
index on the path). The ament index is read as the files it is (no ament_index_python import).
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import List

from .errors import InputError

PACKAGE = "efw_ros"
SOURCE_CONFIG = Path(__file__).resolve().parents[2] / "config"


def config_dirs() -> List[Path]:
    """The candidate config directories, in the order ``installed_config`` searches them."""
    dirs = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file():
            dirs.append(Path(prefix) / "share" / PACKAGE / "config")
    dirs.append(SOURCE_CONFIG)
    dirs.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    return list(dict.fromkeys(dirs))


def installed_config(name: str) -> Path:
    """Path of the file ``name`` under the package's config/ (search order: module docstring);
    InputError('config', ...) listing the places searched if it is nowhere."""
    candidates = [d / name for d in config_dirs()]
    for c in candidates:
        if c.is_file():
            return c
    raise InputError("config", f"{name} not found in {[str(c) for c in candidates]}")


def writable_dir(out) -> Path:
    """``out`` created if needed and checked writable (InputError('out', ...) otherwise): the
    output directory of ``efw analyze``, ``efw figures`` and ``efw demo``."""
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".efw_write_test")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError("out", f"cannot write into {d}: {exc.strerror or exc}") from None
    return d
