"""Exact closed-form response of the servo and the wing modes over one command segment.

Within a segment (τ = time since the segment started) the command generator, the servo (Eq. 17)
and every mode (Eq. 9 with the inertial forcing of Eq. 15, N_r = Γ_r γ̈) form a linear,
time-invariant system ẋ = A x. Its solution x(τ) = e^{Aτ} x0 is written in spectral form,

    y(τ) = c + Re( Σ_k R_k e^{λ_k τ} ) + Re( Σ_b L_b e^{T_b τ} w_b ),

the closed form Σ residue·e^{pole·τ} that the paper's Eq. 21, 32, 38 and 50 write out by partial
fractions, computed without dividing by small pole differences. c is the exact equilibrium under
the command's constant part. The driver (sine generator [s, k] + servo [γ − c, γ̇]) is put in
complex Schur form once; each mode is a separate subsystem driven by it. Well-separated poles:
the mode's residues follow from factored denominators (vectorised over modes). Poles closer than
``CLUSTER_TOL``·max(1, |λ|) (resonance, ζ_c = 1, ω_r = ω_c with ζ_r = ζ_c, ζ_r ≈ 1, ...): the
mode's own Schur form is reordered (``ztrsen``) so that each cluster is a contiguous triangular
block, the blocks are decoupled by Sylvester equations (``ztrsyl``, well conditioned since the
blocks are separated) and each cluster block T_b keeps its exact exponential. See
docs/dynamics.md for the derivation, the exactness argument and the measured accuracy.

Output rows: γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n (``ROW_*`` and ``eta_rows``/``eta_dot_rows``).

Point-force variant (the paper's Fig. 8 check): with ``generalised_force_coeff`` = φ_r(node) the
modes obey η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = φ_r(node)·F(τ), F(τ) = the command's value [N]; there
is no servo and the γ rows are zero.
"""
from __future__ import annotations

import math
from typing import List, Optional

import numpy as np
from scipy.linalg import lapack, matrix_balance, schur

from .errors import InputError, require_finite
from .servo import FlapCommand, Servo, require_command, require_servo

ROW_GAMMA, ROW_GAMMA_DOT, ROW_GAMMA_DDOT = 0, 1, 2
#: poles closer than CLUSTER_TOL·max(1, |λ_i|, |λ_j|) [rad/s] are treated as one cluster block
CLUSTER_TOL = 3e-2


def _float_vector(field: str, value, n: Optional[int], *, nonnegative=False, positive=False) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"expected numbers, got {value!r}") from None
    if a.ndim == 0 and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1:
        raise InputError(field, f"expected a 1-D array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(field, f"expected {n} values (one per mode), got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise InputError(field, "must be finite")
    if nonnegative and not np.all(a >= 0):
        raise InputError(field, "must be >= 0")
    if positive and not np.all(a > 0):
        raise InputError(field, "must be > 0")
    return a


# -- spectral form of e^{Aτ} ------------------------------------------------------------------------
def _clusters(lam: np.ndarray, tol: float) -> np.ndarray:
    """Cluster label per pole: connected components of |λ_i − λ_j| ≤ tol·max(1, |λ_i|, |λ_j|)."""
    n = lam.shape[0]
    mag = np.abs(lam)
    near = np.abs(lam[:, None] - lam[None, :]) <= tol * np.maximum(1.0, np.maximum(mag[:, None], mag[None, :]))
    labels = np.full(n, -1)
    k = 0
    for i in range(n):
        if labels[i] >= 0:
            continue
        stack = [i]
        labels[i] = k
        while stack:
            j = stack.pop()
            for m in np.nonzero(near[j] & (labels < 0))[0]:
                labels[m] = k
                stack.append(m)
        k += 1
    return labels


def _contiguous(U: np.ndarray, Z: np.ndarray, labels: np.ndarray):
    """Reorder the Schur form (ztrsen) so that each cluster occupies consecutive positions."""
    order = list(dict.fromkeys(labels.tolist()))
    for k in range(len(order) - 1):
        sel = np.isin(labels, order[: k + 1])
        if np.all(sel[: sel.sum()]):
            continue
        U, Z, _, _, _, _, info = lapack.ztrsen(sel.astype(np.int32), U, Z, job="N")
        if info != 0:  # pragma: no cover - LAPACK failure
            raise RuntimeError(f"ztrsen failed (info={info})")
        labels = np.concatenate([labels[sel], labels[~sel]])
    return U, Z, labels


def _expm_stack(M: np.ndarray) -> np.ndarray:
    """e^{M[i]} for a stack of small matrices (scaling and squaring, Taylor degree 14, ‖M/2^s‖₁ ≤ 1/4)."""
    norm = np.abs(M).sum(axis=-2).max(axis=-1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.25))).astype(int)
    eye = np.eye(M.shape[-1], dtype=M.dtype)
    out = np.empty_like(M)
    for sv in np.unique(s):
        idx = s == sv
        X = M[idx] * (0.5 ** sv)
        E = eye + X / 14.0
        for k in range(13, 0, -1):
            E = eye + (X @ E) / k
        for _ in range(sv):
            E = E @ E
        out[idx] = E
    return out


def _balanced_schur(A: np.ndarray):
    """(U, Z, d) with A = D Z U Zᴴ D⁻¹, D = diag(d) a power-of-2 balancing, U upper triangular."""
    Bm, (d, _) = matrix_balance(A, permute=False, separate=True)
    U, Z = schur(Bm.astype(complex), output="complex", check_finite=False)
    return U, Z, d


class _Spectral:
    """y(τ) = C e^{Aτ} x0 as single-pole terms (lam, R) plus cluster blocks (see module docstring),
    from a Schur form A = D Z U Zᴴ D⁻¹ (``_balanced_schur``)."""

    __slots__ = ("lam", "R", "clusters")

    def __init__(self, U: np.ndarray, Z: np.ndarray, d: np.ndarray, C: np.ndarray, x0: np.ndarray,
                 tol: float = CLUSTER_TOL):
        n = U.shape[0]
        labels = _clusters(np.diag(U), tol)
        if len(set(labels.tolist())) < n:
            U, Z, labels = _contiguous(U, Z, labels)
        U = np.array(U, dtype=complex)
        starts = [0] + [i for i in range(1, n) if labels[i] != labels[i - 1]] + [n]
        blocks = list(zip(starts[:-1], starts[1:]))
        Y = np.eye(n, dtype=complex)
        Yinv = np.eye(n, dtype=complex)
        for i0, i1 in blocks[:-1]:
            # decouple block [i0, i1) from the trailing part: U11 X − X U22 = −U12 (Sylvester)
            X, sc, info = lapack.ztrsyl(U[i0:i1, i0:i1], U[i1:, i1:], -U[i0:i1, i1:], isgn=-1)
            if info < 0:  # pragma: no cover - LAPACK argument error
                raise RuntimeError(f"ztrsyl failed (info={info})")
            X = X / sc
            U[i0:i1, i1:] = 0.0
            Y[:, i1:] += Y[:, i0:i1] @ X
            Yinv[i0:i1, :] -= X @ Yinv[i1:, :]
        L = (C * d[None, :]) @ (Z @ Y)
        w = Yinv @ (Z.conj().T @ (x0 / d))
        single = [i0 for i0, i1 in blocks if i1 - i0 == 1]
        keep = [i for i in single if w[i] != 0.0]
        self.lam = np.diag(U)[keep].copy()
        self.R = L[:, keep] * w[keep][None, :]
        self.clusters = []
        for i0, i1 in blocks:
            if i1 - i0 > 1 and np.any(w[i0:i1] != 0.0):
                T = U[i0:i1, i0:i1]
                d = np.diag(T)
                # shift by the least damped member: Re diag(N) ≤ 0, so e^{Nτ} cannot overflow
                lam_bar = complex(d.real.max(), d.imag.mean())
                self.clusters.append((lam_bar, T - lam_bar * np.eye(i1 - i0), L[:, i0:i1], w[i0:i1]))


def _fold_conjugates(lam: np.ndarray, R: np.ndarray, rtol: float = 1e-12):
    """A is real, so Re(R' e^{λ'τ}) = Re(conj(R') e^{conj(λ')τ}): the term of a lower-half-plane
    pole λ' whose conjugate is (to rounding, ``rtol``) an upper-half-plane pole λ joins λ's
    residue. Halves the exponentials to evaluate; unpaired and real poles stay as they are."""
    upper = np.nonzero(lam.imag > 0)[0]
    lower = np.nonzero(lam.imag < 0)[0]
    if not upper.size or not lower.size:
        return lam, R
    used = np.zeros(lam.shape[0], dtype=bool)
    R = R.copy()
    for i in upper:
        d = np.abs(lam[lower] - np.conj(lam[i]))
        k = int(np.argmin(d))
        j = lower[k]
        if not used[j] and d[k] <= rtol * max(1.0, abs(lam[i])):
            R[:, i] += np.conj(R[:, j])
            used[j] = True
    keep = ~used
    return lam[keep].copy(), R[:, keep]


def _sinhc(z: np.ndarray) -> np.ndarray:
    """sinh(z)/z for complex z, |z| ≤ 1/2 (series below 1e-2, where sinh(z)/z would cancel)."""
    z2 = z * z
    series = 1.0 + z2 / 6.0 * (1.0 + z2 / 20.0)
    big = np.abs(z) >= 1e-2
    out = series
    if big.any():
        zb = z[big]
        out = series.copy()
        out[big] = np.sinh(zb) / zb
    return out


class _ClusterTerms:
    """All cluster blocks of a segment, evaluated together: y += Re(L e^{Tτ} w) per block.

    2×2 blocks T = [[a, b], [0, d]] (the usual case: one double or nearly double pole) use
    e^{Tτ} = [[e^{aτ}, b·φ], [0, e^{dτ}]] with φ = (e^{aτ} − e^{dτ})/(a − d) written as
    τ·e^{(a+d)τ/2}·sinh(hτ)/(hτ), h = (a − d)/2, where |hτ| ≤ 1/2 (no cancellation, exact at a = d).
    Larger blocks: e^{λ̄τ}·e^{Nτ} by scaling and squaring, batched over blocks of equal size."""

    def __init__(self, rows: int, blocks):
        two = [(idx, cl) for idx, cl in blocks if cl[1].shape[0] == 2]
        self.empty = not blocks
        K = len(two)
        self.k2 = K
        if K:
            T = np.array([cl[1] + cl[0] * np.eye(2) for _, cl in two])
            self.a, self.b, self.d = T[:, 0, 0], T[:, 0, 1], T[:, 1, 1]
            W = np.array([cl[3] for _, cl in two])
            self.w0, self.w1 = W[:, 0], W[:, 1]
            self.M0 = np.zeros((rows, K), dtype=complex)
            self.M1 = np.zeros((rows, K), dtype=complex)
            for k, (idx, cl) in enumerate(two):
                self.M0[idx, k] = cl[2][:, 0]
                self.M1[idx, k] = cl[2][:, 1]
            diff = self.a - self.d
            self.inv_diff = np.where(diff != 0, 1.0 / np.where(diff != 0, diff, 1.0), 0.0)
            self.h = diff / 2.0
            self.m = (self.a + self.d) / 2.0
        self.groups = []
        sizes = sorted({cl[1].shape[0] for _, cl in blocks} - {2})
        for p in sizes:
            sel = [(idx, cl) for idx, cl in blocks if cl[1].shape[0] == p]
            N = np.array([cl[1] for _, cl in sel])
            lam_bar = np.array([cl[0] for _, cl in sel])
            W = np.array([cl[3] for _, cl in sel])
            Lf = np.zeros((rows, len(sel), p), dtype=complex)
            for k, (idx, cl) in enumerate(sel):
                Lf[idx, k, :] = cl[2]
            self.groups.append((N, lam_bar, W, Lf))

    def add(self, y: np.ndarray, t: np.ndarray) -> None:
        if self.k2:
            ht = np.multiply.outer(self.h, t)
            ea = np.exp(np.multiply.outer(self.a, t))
            ed = np.exp(np.multiply.outer(self.d, t))
            small = np.abs(ht) <= 0.5
            phi = (ea - ed) * self.inv_diff[:, None]
            if small.any():
                tt = np.broadcast_to(t, ht.shape)[small]
                mt = (np.broadcast_to(self.m[:, None], ht.shape)[small]) * tt
                phi[small] = tt * np.exp(mt) * _sinhc(ht[small])
            v0 = ea * self.w0[:, None] + (self.b * self.w1)[:, None] * phi
            v1 = ed * self.w1[:, None]
            y += (self.M0 @ v0 + self.M1 @ v1).real
        for N, lam_bar, W, Lf in self.groups:
            K, p = N.shape[0], N.shape[1]
            E = _expm_stack(N[:, None, :, :] * t[None, :, None, None])        # (K, nt, p, p)
            v = np.einsum("ktij,kj->kti", E, W) * np.exp(np.multiply.outer(lam_bar, t))[:, :, None]
            y += np.einsum("rkp,ktp->rt", Lf, v).real


class SegmentResponse:
    """Exact response over one segment with command ``command`` from the initial state
    (γ0, γ̇0, η0, η̇0) at τ = 0.

    Servo forcing (default): Eq. 17 for γ and Eq. 9/15 η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_r γ̈.
    Point force: pass ``generalised_force_coeff`` (φ_r at the loaded node); then the modes obey
    η_r'' + ... = φ_r F(τ) with F(τ) = command value [N], ``servo``/``gim`` are ignored and the
    γ rows are zero.
    """

    def __init__(self, servo: Optional[Servo], command: FlapCommand, gamma0: float = 0.0,
                 gamma_dot0: float = 0.0, omega=(), zeta=0.0, gim=None, eta0=None, eta_dot0=None,
                 *, generalised_force_coeff=None):
        self.command = require_command("command", command)
        self.omega = _float_vector("omega", omega, None, positive=True)
        n = self.omega.shape[0]
        self.zeta = _float_vector("zeta", zeta, n, nonnegative=True)
        self.force_mode = generalised_force_coeff is not None
        if self.force_mode:
            coupling = _float_vector("generalised_force_coeff", generalised_force_coeff, n)
            self.servo = None
            self.gim = None
            self.gamma0 = self.gamma_dot0 = 0.0
        else:
            self.servo = require_servo("servo", servo)
            if gim is None:
                raise InputError("gim", "needed (one Γ_r per mode) unless generalised_force_coeff is given")
            coupling = self.gim = _float_vector("gim", gim, n)
            self.gamma0 = require_finite("gamma0", gamma0)
            self.gamma_dot0 = require_finite("gamma_dot0", gamma_dot0)
        self.coupling = coupling
        self.eta0 = np.zeros(n) if eta0 is None else _float_vector("eta0", eta0, n)
        self.eta_dot0 = np.zeros(n) if eta_dot0 is None else _float_vector("eta_dot0", eta_dot0, n)
        self.n_modes = n
        self.n_rows = 3 + 2 * n
        self.eta_rows = slice(3, 3 + n)
        self.eta_dot_rows = slice(3 + n, 3 + 2 * n)
        self._build()

    # -- construction ------------------------------------------------------------------------
    def _build(self) -> None:
        """Spectral form per subsystem, sharing the driver's poles exactly.

        The command's constant part c is taken out exactly: the servo's equilibrium under c is
        γ = c (γ̈ = 0), a point force c deflects mode r statically by φ_r c/ω_r². The remaining
        driver G = sine generator [s, k] (+ servo [γ − c, γ̇]) gets its Schur form once. Mode r:
        the 2 + n_G system [[M_r, K_r], [0, G]] (M_r the mode, K_r its forcing by the driver) has
        the Schur form [[T_M, Z_Mᴴ K_r Z_G], [0, U_G]] assembled from the two parts, so every mode
        sees bitwise the same driver poles, no mode's rows mix with another's, and the terms of
        equal poles are summed into one column. An unforced mode is a free oscillator; a system
        at rest contributes exactly nothing."""
        n, cmd = self.n_modes, self.command
        rows = self.n_rows
        if cmd.is_constant:
            c = cmd.constant_value
            gen_A = np.zeros((0, 0))
            gen_x0 = np.zeros(0)
            gen_in = np.zeros(0)
        else:
            c = cmd.offset
            W = cmd.omega
            gen_A = np.array([[0.0, W], [-W, 0.0]])
            gen_x0 = np.array([cmd.amplitude * math.sin(cmd.phase), cmd.amplitude * math.cos(cmd.phase)])
            gen_in = np.array([1.0, 0.0])               # γ_in − c (or F − c) = s
        ng = gen_A.shape[0]
        const = np.zeros(rows)                          # the exact equilibrium under c
        eta0, eta_dot0 = self.eta0, self.eta_dot0
        if self.force_mode:
            G, xg0, u = gen_A, gen_x0, gen_in           # F(τ) − c = u·x_G
            Cg = np.zeros((0, ng))
            const[self.eta_rows] = self.coupling * c / self.omega ** 2
            eta0 = eta0 - const[self.eta_rows]
        else:
            zc, wc = self.servo.zeta_c, self.servo.omega_c
            N = ng + 2
            G = np.zeros((N, N))
            G[:ng, :ng] = gen_A
            u = np.zeros(N)                             # γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ (Eq. 17)
            u[:ng] = wc * wc * gen_in
            u[ng] = -wc * wc
            u[ng + 1] = -2.0 * zc * wc
            G[ng, ng + 1] = 1.0
            G[ng + 1] = u
            xg0 = np.concatenate([gen_x0, [self.gamma0 - c, self.gamma_dot0]])
            Cg = np.zeros((3, N))
            Cg[ROW_GAMMA, ng] = 1.0
            Cg[ROW_GAMMA_DOT, ng + 1] = 1.0
            Cg[ROW_GAMMA_DDOT] = u
            const[ROW_GAMMA] = c
        y0 = const.copy()
        y0[:Cg.shape[0]] += Cg @ xg0
        if not self.force_mode:
            y0[ROW_GAMMA] = self.gamma0
        y0[self.eta_rows] = self.eta0
        y0[self.eta_dot_rows] = self.eta_dot0
        self._y0 = y0
        self._const = const
        driver_at_rest = not np.any(xg0 != 0.0)
        tol = CLUSTER_TOL
        nG = G.shape[0]
        parts = []                                      # (rows, poles, residues, cluster blocks)
        lamG = np.zeros(0, dtype=complex)
        V = np.zeros((nG, 0), dtype=complex)
        g_clustered = False
        if not driver_at_rest:
            Ug, Zg, dg = _balanced_schur(G)
            spG = _Spectral(Ug, Zg, dg, np.eye(nG), xg0)  # the driver's state: Σ V_j e^{λ_j τ} + blocks
            lamG, V = spG.lam, spG.R
            g_clustered = bool(spG.clusters)
            if Cg.shape[0]:
                parts.append((np.arange(3), lamG, Cg @ V, [(lb, Nc, Cg @ Lc, wc_) for lb, Nc, Lc, wc_ in spG.clusters]))
        # mode poles μ± = −ζω ± ω√(ζ² − 1), without cancellation
        zeta, om = self.zeta, self.omega
        under = zeta < 1.0
        root = np.sqrt(np.abs(zeta * zeta - 1.0))
        mu_p = np.where(under, -zeta * om + 1j * om * root, -om / (zeta + root))
        mu_m = np.where(under, -zeta * om - 1j * om * root, -om * (zeta + root))
        mag = np.maximum(1.0, np.abs(mu_m))
        forced = (self.coupling != 0.0) & (not driver_at_rest)
        active = forced | (eta0 != 0.0) | (eta_dot0 != 0.0)
        fast = active & (np.abs(mu_p - mu_m) > tol * mag)            # not a (nearly) double mode pole
        if lamG.size:
            near = np.abs(lamG[None, :] - mu_p[:, None]) <= tol * np.maximum(mag[:, None], np.abs(lamG)[None, :])
            near |= np.abs(lamG[None, :] - mu_m[:, None]) <= tol * np.maximum(mag[:, None], np.abs(lamG)[None, :])
            fast &= ~(forced & near.any(axis=1))
        if g_clustered:                                  # the driver itself has a cluster block
            fast &= ~forced
        F = np.nonzero(fast)[0]
        if F.size:
            # Fast path (all poles well separated): particular part at the driver's poles, residue
            # Γ_r(u·V_j)/((λ_j − μ+)(λ_j − μ−)), plus the free modes fitted to (η0, η̇0).
            q = self.coupling[F, None] * (u @ V)[None, :] if lamG.size else np.zeros((F.size, 0))
            den = (lamG[None, :] - mu_p[F, None]) * (lamG[None, :] - mu_m[F, None])
            P = q / np.where(den == 0, 1.0, den)          # den = 0 only for unforced modes (q = 0)
            e0 = eta0[F] - P.sum(axis=1)
            e1 = eta_dot0[F] - (P * lamG[None, :]).sum(axis=1)
            mp, mm = mu_p[F], mu_m[F]
            cp = (e1 - mm * e0) / (mp - mm)
            cm = (mp * e0 - e1) / (mp - mm)
            rows_F = np.concatenate([3 + F, 3 + n + F])
            if lamG.size:
                parts.append((rows_F, lamG, np.vstack([P, P * lamG[None, :]]), []))
            k = F.size
            Rm = np.zeros((2 * k, 2 * k), dtype=complex)
            i = np.arange(k)
            Rm[i, i], Rm[i, k + i] = cp, cm
            Rm[k + i, i], Rm[k + i, k + i] = cp * mp, cm * mm
            parts.append((rows_F, np.concatenate([mp, mm]), Rm, []))
        for r in np.nonzero(active & ~fast)[0]:
            # General path (repeated or nearly repeated poles): the mode's own Schur form
            w, z, g = om[r], zeta[r], self.coupling[r]
            xm0 = np.array([eta0[r], eta_dot0[r]])
            idx = np.array([3 + r, 3 + n + r])
            dm = np.array([1.0, 2.0 ** round(math.log2(w))])
            Mh = np.array([[0.0, dm[1]], [-w * w / dm[1], -2.0 * z * w]])
            Tm, Zm = schur(Mh.astype(complex), output="complex", check_finite=False)
            if not forced[r]:
                sp = _Spectral(Tm, Zm, dm, np.eye(2), xm0)
                parts.append((idx, sp.lam, sp.R, sp.clusters))
                continue
            K = np.zeros((2, nG))
            K[1] = g * u                                 # Γ_r γ̈ (Eq. 15) or φ_r F
            Kh = (K / dm[:, None]) * dg[None, :]
            U = np.zeros((2 + nG, 2 + nG), dtype=complex)
            U[:2, :2] = Tm
            U[:2, 2:] = Zm.conj().T @ Kh @ Zg
            U[2:, 2:] = Ug
            Zr = np.zeros_like(U)
            Zr[:2, :2] = Zm
            Zr[2:, 2:] = Zg
            Cr = np.zeros((2, 2 + nG))
            Cr[0, 0] = Cr[1, 1] = 1.0
            sp = _Spectral(U, Zr, np.concatenate([dm, dg]), Cr, np.concatenate([xm0, xg0]))
            parts.append((idx, sp.lam, sp.R, sp.clusters))
        # one column per distinct pole (driver poles are bitwise shared between the subsystems)
        col = {}
        lam: List[complex] = []
        for _, pl, _, _ in parts:
            for v in pl.tolist():
                if v not in col:
                    col[v] = len(lam)
                    lam.append(v)
        R = np.zeros((rows, len(lam)), dtype=complex)
        self._clusters = []
        for idx, pl, Rp, cls in parts:
            cols = np.array([col[v] for v in pl.tolist()], dtype=int)
            if cols.size:
                np.add.at(R, (idx[:, None], cols[None, :]), Rp)
            for cl in cls:
                self._clusters.append((idx, cl))
        self._cluster_terms = _ClusterTerms(rows, self._clusters)
        self.poles, self.residues = _fold_conjugates(np.array(lam, dtype=complex), R)
        # real form for many instants: Re(R e^{λτ}) = e^{aτ}(Re R cos bτ − Im R sin bτ)
        self._a = self.poles.real.copy()
        self._b = self.poles.imag.copy()
        self._RR = np.ascontiguousarray(np.hstack([self.residues.real, -self.residues.imag]))
        work = max(1, self._RR.shape[0] * self._RR.shape[1])
        self._chunk = int(min(4096, max(64, 2 ** math.floor(math.log2(240_000 / work)))))

    # -- evaluation --------------------------------------------------------------------------
    def evaluate(self, tau) -> np.ndarray:
        """Rows γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n at ``tau`` [s] (scalar or 1-D): shape (3+2n, len(tau))."""
        t = np.atleast_1d(np.asarray(tau, dtype=float))
        if t.ndim != 1:
            raise InputError("tau", f"expected a scalar or 1-D array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise InputError("tau", "must be finite")
        y = np.empty((self.n_rows, t.shape[0]))
        # blocks of instants: bounded temporaries, and products small enough that BLAS stays on
        # one thread (a threaded GEMM is several times slower on a loaded machine)
        chunk = self._chunk
        for i0 in range(0, t.shape[0], chunk):
            tc = t[i0:i0 + chunk]
            yc = y[:, i0:i0 + chunk]
            yc[...] = self._single_terms(tc)
            if self._clusters:
                self._cluster_terms.add(yc, tc)
        y += self._const[:, None]
        zero = t == 0.0
        if zero.any():
            y[:, zero] = self._y0[:, None]               # the initial state itself, exactly
        return y

    def _single_terms(self, t: np.ndarray) -> np.ndarray:
        """Re Σ R_k e^{λ_k τ} in real form: [Re R, −Im R]·[e^{aτ}cos bτ; e^{aτ}sin bτ]."""
        m = self._a.shape[0]
        E = np.empty((2 * m, t.shape[0]))
        ph = np.multiply.outer(self._b, t)
        ea = np.exp(np.multiply.outer(self._a, t))
        np.cos(ph, out=E[:m])
        np.sin(ph, out=E[m:])
        E[:m] *= ea
        E[m:] *= ea
        return self._RR @ E

    def evaluate_one(self, tau: float) -> np.ndarray:
        """Rows at one instant τ [s] (the fast path): shape (3+2n,)."""
        if tau == 0.0:
            return self._y0.copy()
        y = (self.residues @ np.exp(self.poles * tau)).real + self._const
        if self._clusters:
            y = y[:, None]
            self._cluster_terms.add(y, np.array([float(tau)]))
            y = y[:, 0]
        return y

    def state_at(self, tau: float):
        """(γ, γ̇, η, η̇) at τ [s]: the initial state of a segment that starts there."""
        y = self.evaluate_one(require_finite("tau", tau))
        return float(y[ROW_GAMMA]), float(y[ROW_GAMMA_DOT]), y[self.eta_rows].copy(), y[self.eta_dot_rows].copy()
