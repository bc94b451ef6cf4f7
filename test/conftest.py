"""Test-session environment: every process the suite starts discovers only on loopback, in its own
ROS domain, with logs in a temporary directory."""
import os
import random
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
if not os.environ.get("ROS_DOMAIN_ID"):
    os.environ["ROS_DOMAIN_ID"] = str(random.randint(1, 101))
if not os.environ.get("ROS_LOG_DIR"):
    os.environ["ROS_LOG_DIR"] = tempfile.mkdtemp(prefix="efw_test_log_")
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def config_dir() -> Path:
    return ROOT / "config"


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory) -> str:
    """A modal-solve cache of the test module's own (the nodes it starts get ``cache_dir``)."""
    return str(tmp_path_factory.mktemp("modes_cache"))


@pytest.fixture(scope="module")
def model(cache_dir):
    """The default wing's model as wing_node builds it (FEM solve of config/rrs_wing.yaml, cached
    in ``cache_dir``, so the nodes then load it). A module with another wing defines its own."""
    from efw_ros.core.model_sources import wing_modal_model
    return wing_modal_model(cache_dir=cache_dir)


# hypothesis profiles (test/test_fuzz_*.py): "efw" by default (each property < ~30 s on a busy
# machine), "efw_long" (HYPOTHESIS_PROFILE=efw_long, or bench/fuzz_long.py) for longer runs.
# "efw" is derandomised: make test draws the same examples on every run and machine, so a red CI
# run is a change's, not a new draw's; the random search is fuzz_long's (its finds become @example)
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("efw", max_examples=60, deadline=None, print_blob=True, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("efw_long", max_examples=2000, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "efw"))
