"""Steady amplitude A1 of a mode under sinusoidal flapping through the servo (Eq. 43, Fig. 2–3).

For γ_in = γ_max sin(ω_f t), the steady servo output is γ = |G(iω_f)|γ_max sin(ω_f t + arg G) with
G(s) = ω_c²/(s² + 2ζ_cω_c s + ω_c²) (Eq. 17), the forcing is Γ_r γ̈ (Eq. 15), so the steady modal
response is η_r = A1 sin(ω_f t + φ1) with

    |A1| = |Γ_r| γ_max ω_f² |G(iω_f)| |H_r(iω_f)|,   H_r(s) = 1/(s² + 2ζ_rω_r s + ω_r²).

In the paper's ratios (q = ω_f/ω_r, r = ω_f/ω_c) this is exactly Eq. 43,
A1 = −Γ_r q² A11/√((1−q²)² + (2ζ_r q)²) with A11 = γ_max/√((1−r²)² + (2ζ_c r)²) (Eq. 25): the paper's
A1 is signed (sign −Γ_rγ_max, the phase φ1 of Eq. 45 goes with it); here the magnitude is returned.
At ω_f = ω_r = ω_c: |A1| = |Γ_r|γ_max/(4ζ_cζ_r) (Fig. 3).

A1 depends only on the two ratios ω_f/ω_r and ω_r/ω_c (and ζ_r, ζ_c, Γ_r γ_max), which are the axes
of the paper's Fig. 2 (SFFR and SAFR).
"""
from __future__ import annotations

from pathlib import Path
from typing import List

import numpy as np

from ..core.errors import require_array
from ..plotting import pyplot, save_figure


def steady_amplitude(omega_f, omega_r, omega_c, zeta_r, zeta_c, gim=1.0, gamma_max=1.0) -> np.ndarray:
    """|A1| of Eq. 43: the steady amplitude of η_r for γ_in = γ_max sin(ω_f t) (broadcast; inf at
    an undamped resonance)."""
    wf = require_array("omega_f", omega_f, vector=False, positive=True)
    wr = require_array("omega_r", omega_r, vector=False, positive=True)
    wc = require_array("omega_c", omega_c, vector=False, positive=True)
    zr = require_array("zeta_r", zeta_r, vector=False, nonnegative=True)
    zc = require_array("zeta_c", zeta_c, vector=False, nonnegative=True)
    g = require_array("gim", gim, vector=False)
    gmax = require_array("gamma_max", gamma_max, vector=False)
    num = np.abs(g * gmax) * wf ** 2 * wc ** 2
    with np.errstate(divide="ignore"):
        return num / (np.hypot(wc ** 2 - wf ** 2, 2 * zc * wc * wf) * np.hypot(wr ** 2 - wf ** 2, 2 * zr * wr * wf))


def amplitude_map(sffr, safr, zeta_r, zeta_c=0.5) -> np.ndarray:
    """|A1|/(|Γ_r|γ_max) on the grid SFFR = ω_f/ω_r (columns) × SAFR = ω_r/ω_c (rows), Fig. 2."""
    q = require_array("sffr", sffr, vector=False, positive=True)
    rho = require_array("safr", safr, vector=False, positive=True)
    qq, rr = np.meshgrid(q, rho)
    return steady_amplitude(qq * rr, rr, 1.0, zeta_r, zeta_c)


def resonance_amplitude(zeta_r, zeta_c=0.5) -> np.ndarray:
    """|A1|/(|Γ_r|γ_max) at ω_f = ω_r = ω_c (Fig. 3), from the transfer functions."""
    return steady_amplitude(1.0, 1.0, 1.0, zeta_r, zeta_c)


def plot_sensitivity(out_dir, zeta_c: float = 0.5) -> List[Path]:
    """Draw the paper's Fig. 2 (|A1| over ω_f/ω_r and ω_r/ω_c at ζ_r = 0.07 and 1e-5) and Fig. 3
    (|A1| at ω_f = ω_r = ω_c over ζ_r) into ``out_dir``; returns the two PNG paths."""
    from matplotlib.colors import LogNorm

    plt = pyplot()
    out = Path(out_dir)
    q = np.linspace(0.02, 2.0, 397)
    rho = np.linspace(0.02, 2.0, 397)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, zr, tag in zip(axes, (0.07, 1e-5), ("a", "b")):
        a1 = amplitude_map(q, rho, zr, zeta_c)
        pm = ax.pcolormesh(q, rho, a1, shading="auto", cmap="viridis",
                           norm=LogNorm(vmin=1e-3, vmax=float(np.nanmax(a1))))
        ax.contour(q, rho, a1, levels=[0.1, 1.0, 10.0, 100.0], colors="w", linewidths=0.6)
        ax.set_xlabel("SFFR  ω_f/ω_r")
        ax.set_ylabel("SAFR  ω_r/ω_c")
        ax.set_title(f"({tag}) ζ_r = {zr:g}, ζ_c = {zeta_c:g}", fontsize=10)
        fig.colorbar(pm, ax=ax, label="|A1| / (|Γ_r| γ_max)")
    fig.suptitle("Steady modal amplitude A1 (Eq. 43), cf. the paper's Fig. 2", fontsize=10)
    fig.tight_layout()
    p2 = save_figure(fig, out / "fig2_sensitivity.png", dpi=90)

    zr = np.logspace(-3, np.log10(0.99), 200)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.loglog(zr, resonance_amplitude(zr, zeta_c), lw=2, label="|A1|, ω_f = ω_r = ω_c")
    if zeta_c ** 2 < 0.5:   # |G| peaks at ω = ω_c√(1−2ζ_c²): the larger |A1| there (docs/errata.md E7)
        rho = np.sqrt(1.0 - 2.0 * zeta_c ** 2)
        ax.loglog(zr, steady_amplitude(rho, rho, 1.0, zr, zeta_c), "--", lw=1.2,
                  label=f"|A1|, ω_f = ω_r = {rho:.3f} ω_c")
    ax.set_xlabel("structural damping ratio ζ_r")
    ax.set_ylabel("|A1| / (|Γ_r| γ_max)")
    ax.set_title(f"Steady amplitude at resonance (ζ_c = {zeta_c:g}), cf. Fig. 3\n|A1| = |Γ_r|γ_max/(4ζ_cζ_r)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    p3 = save_figure(fig, out / "fig3_sensitivity_resonance.png", dpi=90)
    return [p2, p3]
