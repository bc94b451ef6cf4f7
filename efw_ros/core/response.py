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

The initial state and the command's amplitude, phase and offset enter linearly (through x0): all
of the above that does not depend on them is a ``_Plan``, cached per (servo, command frequency or
constant, modes, parts at rest) in a small LRU, so chaining a segment costs the projection of x0.

Output rows: γ, γ̇, γ̈, η_1..η_n, η̇_1..η̇_n (``ROW_*`` and ``eta_rows``/``eta_dot_rows``).

Point-force variant (the paper's Fig. 8 check): with ``generalised_force_coeff`` = φ_r(node) the
modes obey η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = φ_r(node)·F(τ), F(τ) = the command's value [N]; there
is no servo and the γ rows are zero.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from typing import List, Optional

import numpy as np
from scipy.linalg import lapack, matrix_balance, schur

from .errors import InputError, require_array, require_finite
from .servo import FlapCommand, Servo, require_command, require_servo

ROW_GAMMA, ROW_GAMMA_DOT, ROW_GAMMA_DDOT = 0, 1, 2
#: poles closer than CLUSTER_TOL·max(1, |λ_i|, |λ_j|) [rad/s] are treated as one cluster block
CLUSTER_TOL = 3e-2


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
    """C e^{Aτ} x0 as a linear map of x0, from a Schur form A = D Z U Zᴴ D⁻¹ (``_balanced_schur``):
    single poles ``lam`` with C-columns ``L`` and weight rows ``W`` (the term of pole k is
    L[:, k]·(W[k]·x0) e^{λ_k τ}), and cluster blocks (λ̄, N = T_b − λ̄, L_b, W_b) whose term is
    L_b e^{λ̄τ} e^{Nτ} (W_b x0). Nothing here depends on x0 (see the module docstring)."""

    __slots__ = ("lam", "L", "W", "clusters")

    def __init__(self, U: np.ndarray, Z: np.ndarray, d: np.ndarray, C: np.ndarray, tol: float = CLUSTER_TOL):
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
        W = (Yinv @ Z.conj().T) / d[None, :]          # w = W x0 = Yinv Zᴴ D⁻¹ x0
        single = [i0 for i0, i1 in blocks if i1 - i0 == 1]
        self.lam = np.diag(U)[single].copy()
        self.L = L[:, single]
        self.W = W[single]
        self.clusters = []
        for i0, i1 in blocks:
            if i1 - i0 > 1:
                T = U[i0:i1, i0:i1]
                dg = np.diag(T)
                # shift by the least damped member: Re diag(N) ≤ 0, so e^{Nτ} cannot overflow
                lam_bar = complex(dg.real.max(), dg.imag.mean())
                self.clusters.append((lam_bar, T - lam_bar * np.eye(i1 - i0), L[:, i0:i1], W[i0:i1]))


def _fold_map(lam: np.ndarray, rtol: float = 1e-12):
    """A is real, so Re(R' e^{λ'τ}) = Re(conj(R') e^{conj(λ')τ}): the term of a lower-half-plane
    pole λ' whose conjugate is (to rounding, ``rtol``) an upper-half-plane pole λ joins λ's
    column, conjugated. Halves the exponentials to evaluate; unpaired and real poles stay.
    Returns (kept poles, folded column of every pole, conjugated flag of every pole)."""
    m = lam.shape[0]
    target = np.arange(m)
    conj = np.zeros(m, dtype=bool)
    upper = np.nonzero(lam.imag > 0)[0]
    lower = np.nonzero(lam.imag < 0)[0]
    if upper.size and lower.size:
        d = np.abs(lam[lower][None, :] - np.conj(lam[upper])[:, None])      # (upper, lower)
        best = np.argmin(d, axis=1)
        ok = d[np.arange(upper.size), best] <= rtol * np.maximum(1.0, np.abs(lam[upper]))
        for i, k in zip(upper[ok].tolist(), best[ok].tolist()):            # first upper pole wins a lower one
            j = lower[k]
            if not conj[j]:
                target[j] = i
                conj[j] = True
    keep = np.nonzero(~conj)[0]
    new_index = np.full(m, -1)
    new_index[keep] = np.arange(keep.size)
    return lam[keep].copy(), new_index[target], conj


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


class _ClusterPlan:
    """All cluster blocks of a segment, evaluated together: y += Re(L e^{Tτ} w) per block, with the
    weights w linear in the segment's input vector x (w = W x, W per block from ``_Spectral``).

    2×2 blocks T = [[a, b], [0, d]] (the usual case: one double or nearly double pole) use
    e^{Tτ} = [[e^{aτ}, b·φ], [0, e^{dτ}]] with φ = (e^{aτ} − e^{dτ})/(a − d) written as
    τ·e^{(a+d)τ/2}·sinh(hτ)/(hτ), h = (a − d)/2, where |hτ| ≤ 1/2 (no cancellation, exact at a = d).
    Larger blocks: e^{λ̄τ}·e^{Nτ} by scaling and squaring, batched over blocks of equal size."""

    def __init__(self, rows: int, blocks):
        two = [(idx, cl) for idx, cl in blocks if cl[1].shape[0] == 2]
        K = len(two)
        self.k2 = K
        if K:
            T = np.array([cl[1] + cl[0] * np.eye(2) for _, cl in two])
            self.a, self.b, self.d = T[:, 0, 0], T[:, 0, 1], T[:, 1, 1]
            Wm = np.array([cl[3] for _, cl in two])            # (K, 2, n_in)
            self.W0, self.W1 = np.ascontiguousarray(Wm[:, 0]), np.ascontiguousarray(Wm[:, 1])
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
            Wm = np.array([cl[3] for _, cl in sel])            # (K, p, n_in)
            Lf = np.zeros((rows, len(sel), p), dtype=complex)
            for k, (idx, cl) in enumerate(sel):
                Lf[idx, k, :] = cl[2]
            self.groups.append((N, lam_bar, Wm, Lf))

    def weights(self, x: np.ndarray) -> "_ClusterTerms":
        """The blocks with their weights for input vector ``x``."""
        if self.k2:
            w0, w1 = self.W0 @ x, self.W1 @ x
        else:
            w0 = w1 = None
        return _ClusterTerms(self, w0, w1, [Wm @ x for _, _, Wm, _ in self.groups])


class _ClusterTerms:
    """The cluster blocks of one segment (a ``_ClusterPlan`` and the weights of its input)."""

    __slots__ = ("plan", "w0", "w1", "gw")

    def __init__(self, plan: _ClusterPlan, w0, w1, gw):
        self.plan, self.w0, self.w1, self.gw = plan, w0, w1, gw

    def add(self, y: np.ndarray, t: np.ndarray) -> None:
        P = self.plan
        if P.k2:
            ht = np.multiply.outer(P.h, t)
            ea = np.exp(np.multiply.outer(P.a, t))
            ed = np.exp(np.multiply.outer(P.d, t))
            small = np.abs(ht) <= 0.5
            phi = (ea - ed) * P.inv_diff[:, None]
            if small.any():
                tt = np.broadcast_to(t, ht.shape)[small]
                mt = (np.broadcast_to(P.m[:, None], ht.shape)[small]) * tt
                phi[small] = tt * np.exp(mt) * _sinhc(ht[small])
            v0 = ea * self.w0[:, None] + (P.b * self.w1)[:, None] * phi
            v1 = ed * self.w1[:, None]
            y += (P.M0 @ v0 + P.M1 @ v1).real
        for (N, lam_bar, _, Lf), W in zip(P.groups, self.gw):
            E = _expm_stack(N[:, None, :, :] * t[None, :, None, None])        # (K, nt, p, p)
            v = np.einsum("ktij,kj->kti", E, W) * np.exp(np.multiply.outer(lam_bar, t))[:, :, None]
            y += np.einsum("rkp,ktp->rt", Lf, v).real


class _Plan:
    """Everything of a segment that does not depend on its input vector x (see
    ``SegmentResponse``): the driver's and every mode's spectral form, the folded poles, and the
    linear map x -> residues in real form, stored sparsely (``tgt``, ``src``, ``coef``: entry
    ``tgt`` of [Re R, −Im R] gains coef·x[src]). Built once per key and cached (``_plan``)."""

    def __init__(self, force_mode: bool, servo, W, omega: np.ndarray, zeta: np.ndarray, coupling: np.ndarray,
                 driver_at_rest: bool, active: np.ndarray):
        n = omega.shape[0]
        rows = 3 + 2 * n
        if W is None:
            gen_A = np.zeros((0, 0))
            gen_in = np.zeros(0)
        else:
            gen_A = np.array([[0.0, W], [-W, 0.0]])
            gen_in = np.array([1.0, 0.0])               # γ_in − c (or F − c) = s
        ng = gen_A.shape[0]
        if force_mode:
            G, u = gen_A, gen_in                        # F(τ) − c = u·x_G
            Cg = np.zeros((0, ng))
        else:
            zc, wc = servo
            N = ng + 2
            G = np.zeros((N, N))
            G[:ng, :ng] = gen_A
            u = np.zeros(N)                             # γ̈ = ω_c²(γ_in − γ) − 2ζ_cω_cγ̇ (Eq. 17)
            u[:ng] = wc * wc * gen_in
            u[ng] = -wc * wc
            u[ng + 1] = -2.0 * zc * wc
            G[ng, ng + 1] = 1.0
            G[ng + 1] = u
            Cg = np.zeros((3, N))
            Cg[ROW_GAMMA, ng] = 1.0
            Cg[ROW_GAMMA_DOT, ng + 1] = 1.0
            Cg[ROW_GAMMA_DDOT] = u
        nG = G.shape[0]
        self.u, self.Cg, self.nG = u, Cg, nG
        n_in = nG + 2 * n                               # x = [x_G, η0 (− static part), η̇0]
        inG = np.arange(nG)
        tol = CLUSTER_TOL
        parts = []                                      # (rows, poles, coef (rows, poles, inputs), inputs)
        blocks = []                                     # (rows, (λ̄, N, L_b, W_b over all n_in inputs))

        def add_spectral(idx, sp, inp):
            parts.append((idx[None], sp.lam[None], (sp.L[:, :, None] * sp.W[None, :, :])[None], inp[None]))
            for lb, Nc, Lc, Wc in sp.clusters:
                Wf = np.zeros((Wc.shape[0], n_in), dtype=complex)
                Wf[:, inp] = Wc
                blocks.append((idx, (lb, Nc, Lc, Wf)))

        lamG = np.zeros(0, dtype=complex)
        LG = np.zeros((nG, 0), dtype=complex)
        Wg = np.zeros((0, nG), dtype=complex)
        g_clustered = False
        if not driver_at_rest:
            Ug, Zg, dg = _balanced_schur(G)
            spG = _Spectral(Ug, Zg, dg, np.eye(nG))     # the driver's state: Σ V_j e^{λ_j τ} + blocks
            lamG, LG, Wg = spG.lam, spG.L, spG.W
            g_clustered = bool(spG.clusters)
            if Cg.shape[0]:
                add_spectral(np.arange(3), _Projected(spG, Cg), inG)
        # mode poles μ± = −ζω ± ω√(ζ² − 1), without cancellation
        om = omega
        under = zeta < 1.0
        root = np.sqrt(np.abs(zeta * zeta - 1.0))
        mu_p = np.where(under, -zeta * om + 1j * om * root, -om / (zeta + root))
        mu_m = np.where(under, -zeta * om - 1j * om * root, -om * (zeta + root))
        mag = np.maximum(1.0, np.abs(mu_m))
        forced = (coupling != 0.0) & (not driver_at_rest)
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
            k = F.size
            q = coupling[F, None] * (u @ LG)[None, :]
            mp, mm = mu_p[F], mu_m[F]
            dp = lamG[None, :] - mp[:, None]
            dm_ = lamG[None, :] - mm[:, None]
            den = dp * dm_
            A = q / np.where(den == 0, 1.0, den)          # den = 0 only for unforced modes (q = 0)
            rows_F = np.concatenate([3 + F, 3 + n + F])
            if lamG.size:
                parts.append((rows_F[None], lamG[None], (np.vstack([A, A * lamG[None, :]])[:, :, None] * Wg[None, :, :])[None],
                              inG[None]))
            # c± from η(0) = η0, η̇(0) = η̇0: c+ = (e1 − μ−e0)/(μ+ − μ−), c− = (μ+e0 − e1)/(μ+ − μ−) with
            # e0 = η0 − Σ_j P_j, e1 = η̇0 − Σ_j λ_j P_j; the driver's part of c± is ∓Σ_j q_j/(λ_j − μ±)
            # per mode (batched): rows η_r, η̇_r; poles μ+, μ−; inputs x_G, η0_r, η̇0_r
            dmu = mp - mm
            cp = np.zeros((k, nG + 2), dtype=complex)
            cm = np.zeros_like(cp)
            if lamG.size:
                cp[:, :nG] = (-(q / np.where(dp == 0, 1.0, dp)) @ Wg) / dmu[:, None]
                cm[:, :nG] = ((q / np.where(dm_ == 0, 1.0, dm_)) @ Wg) / dmu[:, None]
            cp[:, nG], cp[:, nG + 1] = -mm / dmu, 1.0 / dmu
            cm[:, nG], cm[:, nG + 1] = mp / dmu, -1.0 / dmu
            T = np.zeros((k, 2, 2, nG + 2), dtype=complex)
            T[:, 0, 0], T[:, 0, 1] = cp, cm
            T[:, 1, 0], T[:, 1, 1] = cp * mp[:, None], cm * mm[:, None]
            inp_F = np.concatenate([np.broadcast_to(inG, (k, nG)), (nG + F)[:, None], (nG + n + F)[:, None]], axis=1)
            parts.append((np.column_stack([3 + F, 3 + n + F]), np.column_stack([mp, mm]), T, inp_F))
        for r in np.nonzero(active & ~fast)[0]:
            # General path (repeated or nearly repeated poles): the mode's own Schur form
            w, z, g = om[r], zeta[r], coupling[r]
            idx = np.array([3 + r, 3 + n + r])
            inm = np.array([nG + r, nG + n + r])
            dm = np.array([1.0, 2.0 ** round(math.log2(w))])
            Mh = np.array([[0.0, dm[1]], [-w * w / dm[1], -2.0 * z * w]])
            Tm, Zm = schur(Mh.astype(complex), output="complex", check_finite=False)
            if not forced[r]:
                add_spectral(idx, _Spectral(Tm, Zm, dm, np.eye(2)), inm)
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
            add_spectral(idx, _Spectral(U, Zr, np.concatenate([dm, dg]), Cr), np.concatenate([inm, inG]))
        # one column per distinct pole (driver poles are bitwise shared between the subsystems),
        # conjugate pairs folded, then the real form [Re R, −Im R] as a sparse linear map of x
        col = {}
        lam: List[complex] = []
        for _, pl, _, _ in parts:
            for v in pl.ravel().tolist():
                if v not in col:
                    col[v] = len(lam)
                    lam.append(v)
        self.poles, fcol, fconj = _fold_map(np.array(lam, dtype=complex))
        m = self.poles.shape[0]
        tgt, srcs, coef = [], [], []
        for idx, pl, C, inp in parts:           # idx (B, R), pl (B, K), C (B, R, K, I), inp (B, I)
            if not pl.size:
                continue
            cols = np.array([col[v] for v in pl.ravel().tolist()], dtype=int).reshape(pl.shape)
            fc, sign = fcol[cols], np.where(fconj[cols], 1.0, -1.0)
            base = np.broadcast_to(idx[:, :, None, None] * (2 * m) + fc[:, None, :, None], C.shape)
            s = np.broadcast_to(inp[:, None, None, :], C.shape)
            tgt += [base.ravel(), (base + m).ravel()]
            srcs += [s.ravel(), s.ravel()]
            coef += [C.real.ravel(), (C.imag * sign[:, None, :, None]).ravel()]
        if tgt:
            tgt, srcs, coef = np.concatenate(tgt), np.concatenate(srcs), np.concatenate(coef)
            nz = coef != 0.0
            self.tgt, self.src, self.coef = tgt[nz], srcs[nz], coef[nz]
        else:
            self.tgt = self.src = np.zeros(0, dtype=int)
            self.coef = np.zeros(0)
        self.rows, self.m = rows, m
        self.a = self.poles.real.copy()
        self.b = self.poles.imag.copy()
        self.blocks = blocks
        self.cluster_plan = _ClusterPlan(rows, blocks) if blocks else None
        work = max(1, rows * 2 * m)
        self.chunk = int(min(4096, max(64, 2 ** math.floor(math.log2(240_000 / work)))))

    def residues(self, x: np.ndarray) -> np.ndarray:
        """[Re R, −Im R] (rows, 2m) for input vector ``x``."""
        RR = np.bincount(self.tgt, weights=self.coef * x[self.src], minlength=self.rows * 2 * self.m)
        return RR.reshape(self.rows, 2 * self.m)


class _Projected:
    """A ``_Spectral`` seen through output rows C (the driver's state -> γ, γ̇, γ̈)."""

    __slots__ = ("lam", "L", "W", "clusters")

    def __init__(self, sp: _Spectral, C: np.ndarray):
        self.lam, self.L, self.W = sp.lam, C @ sp.L, sp.W
        self.clusters = [(lb, Nc, C @ Lc, Wc) for lb, Nc, Lc, Wc in sp.clusters]


#: plans kept (least recently used dropped): a stream of commands with the same servo, command
#: frequency (or constant command) and modes reuses one
PLAN_CACHE_SIZE = 32
_PLANS: "OrderedDict[tuple, _Plan]" = OrderedDict()


def _plan(key: tuple, *args) -> _Plan:
    plan = _PLANS.get(key)
    if plan is None:
        plan = _Plan(*args)
        _PLANS[key] = plan
        if len(_PLANS) > PLAN_CACHE_SIZE:
            _PLANS.popitem(last=False)
    else:
        _PLANS.move_to_end(key)
    return plan


def model_key(omega: np.ndarray, zeta: np.ndarray, coupling: np.ndarray) -> tuple:
    """The modes' part of a plan's cache key (exact bytes of ω_r, ζ_r and Γ_r or φ_r)."""
    return (omega.tobytes(), zeta.tobytes(), coupling.tobytes())


class SegmentResponse:
    """Exact response over one segment with command ``command`` from the initial state
    (γ0, γ̇0, η0, η̇0) at τ = 0.

    Servo forcing (default): Eq. 17 for γ and Eq. 9/15 η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = Γ_r γ̈.
    Point force: pass ``generalised_force_coeff`` (φ_r at the loaded node); then the modes obey
    η_r'' + ... = φ_r F(τ) with F(τ) = command value [N], ``servo``/``gim`` are ignored and the
    γ rows are zero.

    The initial state and the command's amplitude, phase and offset enter the solution linearly,
    through the input vector x = [sine generator (a·sin φ, a·cos φ), γ0 − c, γ̇0, η0, η̇0]: the
    x-independent part (``_Plan``: Schur forms, clusters, residue maps) is cached per (servo,
    command frequency or constant, modes, which parts are at rest), so a segment costs the
    projection of its x.
    """

    def __init__(self, servo: Optional[Servo], command: FlapCommand, gamma0: float = 0.0,
                 gamma_dot0: float = 0.0, omega=(), zeta=0.0, gim=None, eta0=None, eta_dot0=None,
                 *, generalised_force_coeff=None):
        self.command = require_command("command", command)
        self.omega = require_array("omega", omega, None, positive=True)
        n = self.omega.shape[0]
        self.zeta = require_array("zeta", zeta, n, broadcast=True, nonnegative=True)
        self.force_mode = generalised_force_coeff is not None
        if self.force_mode:
            coupling = require_array("generalised_force_coeff", generalised_force_coeff, n, broadcast=True)
            self.servo = None
            self.gim = None
            self.gamma0 = self.gamma_dot0 = 0.0
        else:
            self.servo = require_servo("servo", servo)
            if gim is None:
                raise InputError("gim", "needed (one Γ_r per mode) unless generalised_force_coeff is given")
            coupling = self.gim = require_array("gim", gim, n, broadcast=True)
            self.gamma0 = require_finite("gamma0", gamma0)
            self.gamma_dot0 = require_finite("gamma_dot0", gamma_dot0)
        self.coupling = coupling
        self.eta0 = np.zeros(n) if eta0 is None else require_array("eta0", eta0, n, broadcast=True)
        self.eta_dot0 = np.zeros(n) if eta_dot0 is None else require_array("eta_dot0", eta_dot0, n, broadcast=True)
        self._setup(model_key(self.omega, self.zeta, coupling))

    @classmethod
    def _checked(cls, servo, command, gamma0, gamma_dot0, omega, zeta, gim, coupling, eta0, eta_dot0, force_mode,
                 key) -> "SegmentResponse":
        """Construction from already validated values (``Timeline``); ``key`` = ``model_key(...)``."""
        self = cls.__new__(cls)
        self.command, self.omega, self.zeta, self.force_mode = command, omega, zeta, force_mode
        self.coupling = coupling
        if force_mode:
            self.servo, self.gim, self.gamma0, self.gamma_dot0 = None, None, 0.0, 0.0
        else:
            self.servo, self.gim, self.gamma0, self.gamma_dot0 = servo, gim, float(gamma0), float(gamma_dot0)
        self.eta0, self.eta_dot0 = eta0, eta_dot0
        self._setup(key)
        return self

    # -- construction ------------------------------------------------------------------------
    def _setup(self, mkey) -> None:
        """The input vector x, the exact equilibrium c and the initial output row; the cached plan;
        the residues and cluster weights of this x.

        The command's constant part c is taken out exactly: the servo's equilibrium under c is
        γ = c (γ̈ = 0), a point force c deflects mode r statically by φ_r c/ω_r². The remaining
        driver G = sine generator [s, k] (+ servo [γ − c, γ̇]) gets its Schur form once. Mode r:
        the 2 + n_G system [[M_r, K_r], [0, G]] (M_r the mode, K_r its forcing by the driver) has
        the Schur form [[T_M, Z_Mᴴ K_r Z_G], [0, U_G]] assembled from the two parts, so every mode
        sees bitwise the same driver poles, no mode's rows mix with another's, and the terms of
        equal poles are summed into one column. An unforced mode is a free oscillator; a system
        at rest contributes exactly nothing."""
        n, cmd = self.omega.shape[0], self.command
        self.n_modes = n
        rows = self.n_rows = 3 + 2 * n
        self.eta_rows = slice(3, 3 + n)
        self.eta_dot_rows = slice(3 + n, 3 + 2 * n)
        if cmd.is_constant:
            c, W, gen_x0 = cmd.constant_value, None, []
        else:
            c, W = cmd.offset, cmd.omega
            gen_x0 = [cmd.amplitude * math.sin(cmd.phase), cmd.amplitude * math.cos(cmd.phase)]
        const = np.zeros(rows)                          # the exact equilibrium under c
        eta0 = self.eta0
        if self.force_mode:
            xg0 = np.array(gen_x0, dtype=float)
            const[self.eta_rows] = self.coupling * c / self.omega ** 2
            eta0 = eta0 - const[self.eta_rows]
            servo = None
        else:
            xg0 = np.array(gen_x0 + [self.gamma0 - c, self.gamma_dot0])
            const[ROW_GAMMA] = c
            servo = (self.servo.zeta_c, self.servo.omega_c)
        driver_at_rest = not np.any(xg0 != 0.0)
        forced = (self.coupling != 0.0) & (not driver_at_rest)
        active = forced | (eta0 != 0.0) | (self.eta_dot0 != 0.0)
        key = (self.force_mode, servo, W, mkey, driver_at_rest, active.tobytes())
        plan = _plan(key, self.force_mode, servo, W, self.omega, self.zeta, self.coupling, driver_at_rest, active)
        y0 = const.copy()
        y0[:plan.Cg.shape[0]] += plan.Cg @ xg0
        if not self.force_mode:
            y0[ROW_GAMMA] = self.gamma0
        y0[self.eta_rows] = self.eta0
        y0[self.eta_dot_rows] = self.eta_dot0
        self._y0 = y0
        self._const = const
        x = np.concatenate([xg0, eta0, self.eta_dot0])
        RR = plan.residues(x)
        m = plan.m
        self.poles = plan.poles
        self.residues = RR[:, :m] - 1j * RR[:, m:]
        # real form for many instants: Re(R e^{λτ}) = e^{aτ}(Re R cos bτ − Im R sin bτ)
        self._a, self._b, self._RR = plan.a, plan.b, RR
        self._clusters = plan.blocks
        self._cluster_terms = plan.cluster_plan.weights(x) if plan.blocks else None
        self._chunk = plan.chunk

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
