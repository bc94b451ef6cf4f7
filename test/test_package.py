"""The package builds with colcon as an ament_python package and installs what `ros2 run` needs."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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


def test_installed_efw_cli_runs(colcon_install):
    env = dict(os.environ)
    site = next((colcon_install / "efw_ros" / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site)
    env["AMENT_PREFIX_PATH"] = f"{colcon_install / 'efw_ros'}:{sys.prefix}"
    proc = subprocess.run([str(colcon_install / "efw_ros" / "lib" / "efw_ros" / "efw"), "modes", "--help"],
                          capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "--config" in proc.stdout
