"""Evidence for docs/errata.md: each printed formula of the paper (Eq. 21–54) against the exact
solution (solve_ivp, rtol 1e-12) of the same problem, one erratum at a time.

For each erratum X: the closed forms with every *other* erratum fixed (efw_ros.paper.paper_solution,
fixes = FIXES − {X}) against the exact solution; "all fixed" is the floor. The glide is chained as
the paper does (servo restarted from rest, restart="table4"), in the closed forms *and* in the
reference, so only the formulas are compared here (bench/glide_restart.py measures the restart).

Run: .venv/bin/python bench/errata_evidence.py
"""
import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from efw_ros.paper import paper_solution as ps  # noqa: E402

TABLE1_HZ = [2.56, 6.81, 16.57, 27.11, 44.33, 57.50, 59.24, 68.65, 71.97, 102.52]
TABLE2 = [0.1837, -0.0334, -0.0178, 0.0092, 0.0064, 0.0000, 0.0007, 0.0027, -0.0011, -0.0032]


def exact(t, wr, zr, gim, zc, wc, u, y0):
    """γ, γ̈, η on t (t[0] = start) for servo input u(t) from state y0 = [γ, γ̇, η..., η̇...]."""
    wr, gim = np.asarray(wr, float), np.asarray(gim, float)
    n = wr.size

    def rhs(tt, y):
        gdd = wc * wc * (u(tt) - y[0]) - 2 * zc * wc * y[1]
        e, ed = y[2:2 + n], y[2 + n:]
        return np.concatenate([[y[1], gdd], ed, gim * gdd - 2 * zr * wr * ed - wr * wr * e])

    s = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-15, t_eval=t)
    gdd = wc * wc * (np.array([u(x) for x in t]) - s.y[0]) - 2 * zc * wc * s.y[1]
    return s.y[0], gdd, s.y[2:2 + n].T, s.y[2 + n:].T


def scenario_exact_restart(t, wr, zr, gim, zc=0.5, wc=6.0, gmax=math.radians(30), wf=2 * math.pi,
                           tg=4.2, gg=math.radians(5)):
    """The paper's chaining, integrated: sine from rest, then at tg the servo restarted from rest
    at γ = 0 with input γ_glide (Δγ = γ_glide), η carried over."""
    n = np.size(wr)
    a, b = t[t < tg], t[t >= tg]
    g1, a1, e1, v1 = exact(np.append(a, tg), wr, zr, gim, zc, wc, lambda x: gmax * math.sin(wf * x), np.zeros(2 + 2 * n))
    y0 = np.concatenate([[0.0, 0.0], e1[-1], v1[-1]])
    g2, a2, e2, _ = exact(b, wr, zr, gim, zc, wc, lambda x: gg, y0)
    return np.concatenate([g1[:-1], g2]), np.concatenate([a1[:-1], a2]), np.vstack([e1[:-1], e2])


def rel(x, ref):
    return float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))


def main():
    t = np.linspace(0.0, 10.0, 4001)
    wr = 2 * math.pi * np.array(TABLE1_HZ[:3])
    gim = np.array(TABLE2[:3])
    zr = 0.07
    g, gdd, eta = scenario_exact_restart(t, wr, zr, gim)
    print("Paper scenario (Table 3, modes 1-3 of Table 1/2), 0..10 s, paper's restart chaining;")
    print("max|error| / max|exact| of the closed form with all errata fixed except the named one:")
    print(f"{'left as printed':>18} {'gamma':>10} {'gamma_ddot':>11} {'eta_1':>10} {'eta_2':>10} {'eta_3':>10}")
    for name in ("(none: all fixed)", "(all: printed)") + ps.FIXES:
        fx = {"(none: all fixed)": ps.FIXES, "(all: printed)": ()}.get(name, set(ps.FIXES) - {name})
        p = ps.paper_scenario(t, wr, zr, gim, fixes=fx)
        errs = [rel(p.gamma, g), rel(p.gamma_ddot, gdd)] + [rel(p.eta[:, m], eta[:, m]) for m in range(3)]
        print(f"{name:>18} " + " ".join(f"{e:10.2e}" for e in errs))

    print("\nSingle segments where an erratum that is silent in the scenario shows (one mode, rel. error of η):")
    tt = np.linspace(0.0, 4.0, 2001)
    cases = [
        # name, fix, segment kwargs
        ("Eq. 26 quadrant (ω_f/ω_c=1/3)", "quadrants", dict(kind="sine", wf=2.0, wc=6.0, zc=0.5, wr=16.0, e0=0.0, v0=0.0)),
        ("Eq. 36 quadrant (ζ_c=0.8)", "quadrants", dict(kind="sine", wf=2 * math.pi, wc=6.0, zc=0.8, wr=16.0, e0=0.0, v0=0.0)),
        ("Eq. 45 quadrant (ω_f/ω_r=2)", "quadrants", dict(kind="sine", wf=2 * math.pi, wc=20.0, zc=0.5, wr=math.pi, e0=0.0, v0=0.0)),
        ("Eq. 44 quadrant (ω_r/ω_c=0.42)", "quadrants", dict(kind="sine", wf=4.0, wc=10.0, zc=0.65, wr=4.2, e0=0.0, v0=0.0)),
        ("Eq. 48 quadrant (ζ_c=0.8)", "quadrants", dict(kind="glide", wc=6.0, zc=0.8, wr=16.0, e0=0.0, v0=0.0)),
        ("Eq. 54 quadrant (ω_r/ω_c=0.5)", "quadrants", dict(kind="glide", wc=6.0, zc=0.5, wr=3.0, e0=0.0, v0=0.0)),
        ("Eq. 41 η̇_r0 (η_r0=0.01, η̇_r0=0)", "eq41_eta_dot", dict(kind="sine", wf=2 * math.pi, wc=6.0, zc=0.5, wr=16.0, e0=0.01, v0=0.0)),
        ("Eq. 51 η̇_r0 (η_r0=0, η̇_r0=0.1)", "eq51_eta_dot", dict(kind="glide", wc=6.0, zc=0.5, wr=16.0, e0=0.0, v0=0.1)),
    ]
    for name, fix, c in cases:
        gmax, zr1, gim1 = math.radians(30), 0.07, 0.18
        if c["kind"] == "sine":
            u = lambda x, wf=c["wf"]: gmax * math.sin(wf * x)  # noqa: E731
            _, _, e_ex, _ = exact(tt, [c["wr"]], zr1, [gim1], c["zc"], c["wc"], u, np.array([0, 0, c["e0"], c["v0"]]))
            f = lambda fx: ps.modal_sine(tt, c["wr"], zr1, gim1, c["zc"], c["wc"], gmax, c["wf"], c["e0"], c["v0"], fixes=fx)  # noqa: E731
        else:
            dg = math.radians(5)
            _, _, e_ex, _ = exact(tt, [c["wr"]], zr1, [gim1], c["zc"], c["wc"], lambda x: dg, np.array([0, 0, c["e0"], c["v0"]]))
            f = lambda fx: ps.modal_glide(tt, c["wr"], zr1, gim1, c["zc"], c["wc"], dg, c["e0"], c["v0"], fixes=fx)  # noqa: E731
        e_ex = e_ex[:, 0]
        print(f"  {name:36s} printed-minus-this-fix {rel(f(set(ps.FIXES) - {fix}), e_ex):9.2e}   all fixed {rel(f(ps.FIXES), e_ex):9.2e}")


if __name__ == "__main__":
    main()
