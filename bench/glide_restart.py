"""How much the paper's glide switch (servo restarted from rest, Eq. 30–33 + 56–57) differs from the
exact chaining (γ, γ̇, η, η̇ all carried over: efw_ros.timeline) over the paper's scenario:
sine γ_max = 30°, f = 1 Hz from rest, hold γ_glide = 5° from t_glide = 4.2 s, 10 s, Table 1/2 modes,
servo ζ_c = 0.5, ω_c = 6 rad/s, ζ_r = 0.07 (Table 3).

Two readings of the paper's restart (both with the closed forms' errata fixed, so that only the
restart differs): "table4" Δγ = γ_glide (Table 4's B11 = 0.1008: γ restarts at 0) and "eq30"
Δγ = γ_glide − γ(t_glide) (Eq. 30: γ continuous, γ̇ reset to 0). Prints max differences after
t_glide for γ, γ̈ and η_1 (absolute, and relative to max|exact| after t_glide), checks the
timeline against solve_ivp (rtol 1e-12), and writes docs/figures/glide_restart.png.

Run: .venv/bin/python bench/glide_restart.py [--out docs/figures/glide_restart.png]
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from efw_ros import paper_solution as ps  # noqa: E402
from efw_ros.modal_model import load_modal_model  # noqa: E402
from efw_ros.servo import FlapCommand, Servo  # noqa: E402
from efw_ros.timeline import Timeline  # noqa: E402

ZC, WC, GMAX, F_HZ, TG, GG, T_END = 0.5, 6.0, math.radians(30.0), 1.0, 4.2, math.radians(5.0), 10.0


def exact_timeline(model, t_ns):
    tl = Timeline(Servo(ZC, WC), model.omega, model.zeta, model.gim)
    tl.command(0, FlapCommand.sine(GMAX, F_HZ))
    tl.command(int(round(TG * 1e9)), FlapCommand.hold(GG))
    y, _ = tl.evaluate(t_ns)
    n = model.n_modes
    return y[0], y[2], y[3:3 + n].T


def exact_ivp(model, t):
    """Independent check: the same scenario integrated (DOP853, rtol 1e-12), split at t_glide."""
    wr, zr, gim = model.omega, model.zeta, model.gim
    n = wr.size

    def rhs(tt, y, u):
        gdd = WC * WC * (u(tt) - y[0]) - 2 * ZC * WC * y[1]
        return np.concatenate([[y[1], gdd], y[2 + n:], gim * gdd - 2 * zr * wr * y[2 + n:] - wr * wr * y[2:2 + n]])

    sine = lambda x: GMAX * math.sin(2 * math.pi * F_HZ * x)  # noqa: E731
    a = np.append(t[t < TG], TG)
    s1 = solve_ivp(rhs, (0, TG), np.zeros(2 + 2 * n), args=(sine,), method="DOP853", rtol=1e-12, atol=1e-15, t_eval=a)
    s2 = solve_ivp(rhs, (TG, t[-1]), s1.y[:, -1], args=(lambda x: GG,), method="DOP853", rtol=1e-12, atol=1e-15,
                   t_eval=t[t >= TG])
    y = np.hstack([s1.y[:, :-1], s2.y])
    u = np.where(t < TG, GMAX * np.sin(2 * math.pi * F_HZ * t), GG)
    gdd = WC * WC * (u - y[0]) - 2 * ZC * WC * y[1]
    return y[0], gdd, y[2:2 + n].T


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "glide_restart.png"))
    args = ap.parse_args(argv)
    model = load_modal_model(ROOT / "config" / "paper_modes.yaml")
    t_ns = np.arange(0, int(T_END * 1e9) + 1, 1_000_000, dtype=np.int64)   # 1 ms
    t = t_ns * 1e-9
    c0 = time.perf_counter()
    g_ex, gdd_ex, eta_ex = exact_timeline(model, t_ns)
    c1 = time.perf_counter()
    g_iv, gdd_iv, eta_iv = exact_ivp(model, t)
    c2 = time.perf_counter()
    print(f"timeline: {t.size} samples x {model.n_modes} modes in {c1 - c0:.3f} s; solve_ivp {c2 - c1:.2f} s")
    print(f"timeline vs solve_ivp (max abs): gamma {np.max(np.abs(g_ex - g_iv)):.1e} rad, "
          f"gamma_ddot {np.max(np.abs(gdd_ex - gdd_iv)):.1e} rad/s^2, eta {np.max(np.abs(eta_ex - eta_iv)):.1e}")

    after = t >= TG
    later = t >= TG + 2.0
    k = np.argmax(after)
    print(f"\nexact state at t_glide = {TG} s: gamma = {g_ex[k]:+.5f} rad ({math.degrees(g_ex[k]):+.2f} deg), "
          f"gamma_ddot(t_glide+) = {gdd_ex[k]:+.4f} rad/s^2, eta_1 = {eta_ex[k, 0]:+.6f}")
    rows = {}
    for restart in ps.RESTARTS:
        p = ps.paper_scenario(t, model.omega, model.zeta, model.gim, zeta_c=ZC, omega_c=WC, gamma_max=GMAX,
                              omega_f=2 * math.pi * F_HZ, t_glide=TG, gamma_glide=GG, fixes="corrected",
                              restart=restart)
        rows[restart] = p
        print(f"\nrestart={restart!r}: gamma(t_glide+) = {p.gamma[k]:+.5f} rad, gamma_dot(t_glide+) = "
              f"{p.gamma_dot[k]:+.4f} rad/s, gamma_ddot(t_glide+) = {p.gamma_ddot[k]:+.4f} rad/s^2")
        print(f"  {'signal':<11}{'max|diff| t>=4.2':>18}{'max|exact| t>=4.2':>19}{'relative':>10}{'max|diff| t>=6.2':>18}")
        for name, a, b in (("gamma", p.gamma, g_ex), ("gamma_ddot", p.gamma_ddot, gdd_ex),
                           ("eta_1", p.eta[:, 0], eta_ex[:, 0])):
            d = np.abs(a - b)
            print(f"  {name:<11}{d[after].max():18.4e}{np.abs(b[after]).max():19.4e}"
                  f"{d[after].max() / np.abs(b[after]).max():10.3f}{d[later].max():18.4e}")
    plot(t, g_ex, gdd_ex, eta_ex[:, 0], rows, Path(args.out))
    print(f"\nwrote {args.out} ({Path(args.out).stat().st_size // 1024} kB)")


def plot(t, g, gdd, eta1, rows, out):
    from efw_ros.plotting import _pyplot

    plt = _pyplot()
    sel = (t >= 3.0) & (t <= 8.0)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    styles = {"table4": dict(color="C3", ls="--", label="paper: servo restarted from rest, Δγ = γ_glide (Table 4)"),
              "eq30": dict(color="C2", ls=":", lw=2, label="paper: servo restarted from rest, Δγ = γ_glide − γ(t_glide) (Eq. 30)")}
    for ax, exact, key, label in ((axes[0], g, "gamma", "γ [deg]"), (axes[1], gdd, "gamma_ddot", "γ̈ [rad/s²]"),
                                  (axes[2], eta1, "eta", "η_1 [√kg·m]")):
        scale = math.degrees(1.0) if key == "gamma" else 1.0
        ax.plot(t[sel], exact[sel] * scale, color="k", lw=1.5, label="exact chaining (γ, γ̇, η, η̇ carried over)")
        for restart, p in rows.items():
            val = p.eta[:, 0] if key == "eta" else getattr(p, key)
            ax.plot(t[sel], val[sel] * scale, **styles[restart])
        ax.axvline(TG, color="0.6", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[2].set_xlabel("t [s]")
    fig.suptitle("Glide switch at 4.2 s: the paper's servo restart vs exact chaining (Table 3, paper modes)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)


if __name__ == "__main__":
    main()
