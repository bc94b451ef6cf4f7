"""A frequency sweep commanded as ``flap_sine_cmd`` requests at 50 Hz (1 → 6 Hz and 0.2 → 0.4 rad
over 4 s): the commanded angle γ_in and the servo's γ (ζ_c = 0.5, ω_c = 6 rad/s) under servo_node's
rule (``Timeline.sine``: the running phase kept, phase-continuous modulation) and under the rule
of restarting every request at phase 0 (the behaviour before: γ_in jumps at every request).
Prints the largest jump of γ_in at a request under both rules and writes
docs/figures/sine_sweep.png.

Run: .venv/bin/python bench/sine_sweep.py [--out docs/figures/sine_sweep.png]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros.core.servo import FlapCommand, Servo  # noqa: E402
from efw_ros.core.timeline import Timeline  # noqa: E402
from efw_ros.plotting import pyplot, save_figure  # noqa: E402

S = 1_000_000_000
RATE_HZ, T_SWEEP, F0, F1, A0, A1 = 50.0, 4.0, 1.0, 6.0, 0.2, 0.4
SERVO = Servo(0.5, 6.0)


def requests():
    n = int(round(T_SWEEP * RATE_HZ))
    dt = int(round(S / RATE_HZ))
    return [(k * dt, A0 + (A1 - A0) * k / n, F0 + (F1 - F0) * k / n) for k in range(n)]


def timelines():
    e = np.zeros(0)
    kept, restarted = Timeline(SERVO, e, e, e), Timeline(SERVO, e, e, e)
    for t, a, f in requests():
        kept.sine(t, a, f)
        restarted.command(t, FlapCommand.sine(a, f))
    return kept, restarted


def input_angle(tl, t_ns):
    """γ_in [rad] at each time: the command of the segment in force there."""
    out = []
    for t in t_ns:
        seg = tl.segment_at(int(t))
        out.append(float(seg.command.angle((int(t) - seg.t0_ns) * 1e-9)))
    return np.array(out)


def largest_jump(tl):
    segs = tl.segments[1:]
    return max(abs(float(b.command.angle(0.0)) - float(a.command.angle((b.t0_ns - a.t0_ns) * 1e-9)))
               for a, b in zip(segs[:-1], segs[1:]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "sine_sweep.png"))
    args = ap.parse_args(argv)
    kept, restarted = timelines()
    t = np.arange(0, int((T_SWEEP + 1.0) * S), 1_000_000, dtype=np.int64)
    print(f"{len(requests())} requests at {RATE_HZ:g} Hz, {F0:g} -> {F1:g} Hz, {A0:g} -> {A1:g} rad")
    print(f"largest jump of gamma_in at a request: running phase kept {largest_jump(kept):.3g} rad, "
          f"restarted at phase 0 {largest_jump(restarted):.3g} rad")
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for ax, tl, title in ((axes[0], kept, "servo_node: each request keeps the running phase"),
                          (axes[1], restarted, "restarting every request at phase 0 (before)")):
        ax.plot(t * 1e-9, input_angle(tl, t), lw=0.8, label="γ_in (commanded)")
        ax.plot(t * 1e-9, tl.state(t).gamma, lw=1.2, label="γ (servo, ζ_c = 0.5, ω_c = 6 rad/s)")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("angle [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(f"flap_sine_cmd at {RATE_HZ:g} Hz: {F0:g} → {F1:g} Hz, {A0:g} → {A1:g} rad in {T_SWEEP:g} s",
                 fontsize=11)
    fig.tight_layout()
    print(f"wrote {save_figure(fig, args.out, dpi=110)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
