"""How much the paper's glide switch (servo restarted from rest, Eq. 30–33 + 56–57) differs from the
exact chaining (γ, γ̇, η, η̇ all carried over: efw_ros.core.timeline) over the paper's scenario:
sine γ_max = 30°, f = 1 Hz from rest, hold γ_glide = 5° from t_glide = 4.2 s, 10 s, Table 1/2 modes,
servo ζ_c = 0.5, ω_c = 6 rad/s, ζ_r = 0.07 (Table 3).

Two readings of the paper's restart (both with the closed forms' errata fixed, so that only the
restart differs): "table4" Δγ = γ_glide (Table 4's B11 = 0.1008: γ restarts at 0) and "eq30"
Δγ = γ_glide − γ(t_glide) (Eq. 30: γ continuous, γ̇ reset to 0). Prints max differences after
t_glide for γ, γ̈ and η_1 (absolute, and relative to max|exact| after t_glide), checks the
timeline against solve_ivp (rtol 1e-12), and writes docs/figures/glide_restart.png
(efw_ros.paper.paper_solution.glide_restart / plot_glide_restart).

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

from efw_ros.core.model_sources import load_modal_model  # noqa: E402
from efw_ros.paper import paper_solution as ps  # noqa: E402

ZC, WC, GMAX, F_HZ, TG, GG = 0.5, 6.0, math.radians(30.0), 1.0, 4.2, math.radians(5.0)


def exact_ivp(model, t):
    """Independent check of the timeline: the scenario integrated (DOP853, rtol 1e-12), split at t_glide."""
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
    return y[0], WC * WC * (u - y[0]) - 2 * ZC * WC * y[1], y[2:2 + n].T


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "glide_restart.png"))
    args = ap.parse_args(argv)
    model = load_modal_model(ROOT / "config" / "paper_modes.yaml")
    c0 = time.perf_counter()
    res = ps.glide_restart(model, zeta_c=ZC, omega_c=WC, gamma_max=GMAX, frequency_hz=F_HZ, t_glide=TG,
                           gamma_glide=GG, t_end=10.0, dt=1e-3)
    c1 = time.perf_counter()
    g_iv, gdd_iv, eta_iv = exact_ivp(model, res.t)
    c2 = time.perf_counter()
    ex = res.exact
    print(f"glide_restart: {res.t.size} samples x {model.n_modes} modes (exact + 2 restarts) in {c1 - c0:.3f} s; "
          f"solve_ivp {c2 - c1:.2f} s")
    print(f"timeline vs solve_ivp (max abs): gamma {np.max(np.abs(ex.gamma - g_iv)):.1e} rad, "
          f"gamma_ddot {np.max(np.abs(ex.gamma_ddot - gdd_iv)):.1e} rad/s^2, eta {np.max(np.abs(ex.eta - eta_iv)):.1e}")
    k = int(np.argmax(res.t >= TG))
    print(f"\nexact state at t_glide = {TG} s: gamma = {ex.gamma[k]:+.5f} rad ({math.degrees(ex.gamma[k]):+.2f} deg), "
          f"gamma_dot = {ex.gamma_dot[k]:+.4f} rad/s, gamma_ddot(t_glide+) = {ex.gamma_ddot[k]:+.4f} rad/s^2, "
          f"eta_1 = {ex.eta[k, 0]:+.6f}")
    for restart, p in res.paper.items():
        print(f"\nrestart={restart!r}: gamma(t_glide+) = {p.gamma[k]:+.5f} rad, gamma_dot(t_glide+) = "
              f"{p.gamma_dot[k]:+.4f} rad/s, gamma_ddot(t_glide+) = {p.gamma_ddot[k]:+.4f} rad/s^2")
        print(f"  {'signal':<11}{'max|diff| t>=4.2':>18}{'relative':>10}{'max|diff| t>=6.2':>18}{'relative':>10}")
        d1, d2 = res.differences(restart), res.differences(restart, TG + 2.0)
        for name in d1:
            print(f"  {name:<11}{d1[name][0]:18.4e}{d1[name][1]:10.3f}{d2[name][0]:18.4e}{d2[name][1]:10.3f}")
    ps.plot_glide_restart(res, args.out)
    print(f"\nwrote {args.out} ({Path(args.out).stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
