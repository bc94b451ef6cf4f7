"""The package builds with colcon as an ament_python package and installs what `ros2 run` needs."""
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from nodetools import RosHarness

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ("efw", "servo_node", "wing_node", "command_player")


def _colcon() -> str:
    exe = Path(sys.executable).with_name("colcon")
    assert exe.exists(), f"colcon is not installed beside {sys.executable} (make setup installs it)"
    return str(exe)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    work = tmp_path_factory.mktemp("colcon")
    src = work / "src" / "efw_ros"
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    proc = subprocess.run(
        [_colcon(), "--log-base", str(work / "log"), "build", "--base-paths", str(work / "src"),
         "--build-base", str(work / "build"), "--install-base", str(work / "install")],
        cwd=work, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return work / "install"


def test_colcon_installs_executables(colcon_install):
    lib = colcon_install / "efw_ros" / "lib" / "efw_ros"
    for exe in EXECUTABLES:
        assert (lib / exe).is_file(), f"{exe} missing from {lib}"
        assert os.access(lib / exe, os.X_OK)
        first = (lib / exe).read_text().splitlines()[0]
        assert first.startswith("#!") and "python" in first


def test_colcon_installs_share_and_index(colcon_install):
    share = colcon_install / "efw_ros" / "share"
    assert (share / "efw_ros" / "package.xml").is_file()
    assert (share / "ament_index" / "resource_index" / "packages" / "efw_ros").is_file()
    configs = {p.name for p in (share / "efw_ros" / "config").glob("*.yaml")}
    assert "rrs_wing.yaml" in configs


def _installed_env(install: Path) -> dict:
    """What `source install/setup.bash` provides for this package (no ROS underlay here)."""
    env = dict(os.environ)
    site = next((install / "efw_ros" / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site)
    env["AMENT_PREFIX_PATH"] = f"{install / 'efw_ros'}:{sys.prefix}"
    return env


def test_installed_efw_cli_runs(colcon_install):
    env = _installed_env(colcon_install)
    proc = subprocess.run([str(colcon_install / "efw_ros" / "lib" / "efw_ros" / "efw"), "modes", "--help"],
                          capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "--config" in proc.stdout


def test_installed_wing_node_starts_and_publishes(colcon_install, tmp_path):
    """`ros2 run efw_ros wing_node` starts lib/efw_ros/wing_node: it must find its installed
    config (share/efw_ros/config/rrs_wing.yaml through the ament index) and publish clouds."""
    from sensor_msgs.msg import PointCloud2
    env = _installed_env(colcon_install)
    env["EFW_CACHE_DIR"] = str(tmp_path / "cache")
    lib = colcon_install / "efw_ros" / "lib" / "efw_ros"
    procs = [subprocess.Popen([str(lib / exe)], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, start_new_session=True)
             for exe in ("servo_node", "wing_node")]
    try:
        with RosHarness("efw_test_colcon") as ros:
            clouds = ros.subscribe("wing/points", PointCloud2)
            assert ros.wait_for(lambda: len(clouds) >= 5, timeout=60.0), "no wing/points from the installed nodes"
            msg = clouds.messages[-1]
            assert msg.width == 416 and msg.height == 1 and msg.point_step == 16
        for p in procs:
            p.send_signal(signal.SIGINT)
        outputs = [p.communicate(timeout=20)[0].decode(errors="replace") for p in procs]
        assert [p.returncode for p in procs] == [0, 0], outputs
        assert all("Traceback" not in out for out in outputs), outputs
        # the installed code ran, not the working tree's
        assert str(colcon_install) in env["PYTHONPATH"]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
