"""efw figures: the figures that need no bag (Fig. 2-3, 7, 8, 11, glide restart)."""
import re
import subprocess
import sys

from PIL import Image


def efw(*args):
    return subprocess.run([sys.executable, "-m", "efw_ros.cli", *args], capture_output=True, text=True, timeout=600)


def test_figures_are_written_and_fig8_agrees(tmp_path):
    """~15 s: includes the Fig. 8 full-order transient (dense eigensolution for the damping)."""
    out = tmp_path / "figs"
    r = efw("figures", "--out", str(out), "--cache-dir", str(tmp_path / "cache"))
    assert r.returncode == 0, r.stderr
    written = {p.name for p in out.iterdir()}
    assert written >= {"fig7_mode_shapes.png", "fig8_point_force_check.png", "fig11_mode_convergence.png",
                       "glide_restart.png"}
    assert any(n.startswith("fig2") for n in written) and any(n.startswith("fig3") for n in written)
    for p in out.glob("*.png"):
        with Image.open(p) as im:
            assert im.size[0] > 300 and im.size[1] > 200
    m = re.search(r"Fig\. 8: 10-mode .* at node 415: largest difference \S+ mm = (\d+\.\d+) % of the (\d+\.\d+) mm peak",
                  r.stdout)
    assert m, r.stdout
    assert float(m.group(1)) <= 2.0 and 5.0 < float(m.group(2)) < 8.0


def test_unwritable_out_exits_2_with_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = efw("figures", "--out", str(blocker / "figs"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("efw figures: error: out:"), lines
