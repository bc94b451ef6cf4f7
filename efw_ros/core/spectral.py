"""Spectral form of the linear systems behind every closed form of efw_ros.

A segment's system is block triangular: a *driver* x_G' = G x_G (a command generator and/or the
servo of Eq. 17, or nothing) and modes η_r'' + 2ζ_rω_rη_r' + ω_r²η_r = κ_r (u·x_G) (Eq. 9, with
the inertial load of Eq. 15, κ_r = Γ_r, or a point force, κ_r = φ_r). ``Plan`` writes the free
response x(τ) = e^{Aτ} x0 as

    y(τ) = Re( Σ_c R_c b_c(τ) ) + Re( Σ_big L_b e^{T_b τ} w_b ),     R_c, w_b linear in x0,

with basis functions b_c(τ) = e^{λ_c τ} for single poles and τ·exp[aτ, dτ] (the divided
difference of exp, exact at a = d) for every 2×2 cluster block [[a, b], [0, d]] of (nearly)
repeated poles; larger cluster blocks keep their triangular exponential. ``closed_form`` evaluates
segments on a plan and adds the exact response from rest to a polynomial input through a fixed
input vector B (``closed_form.InputResponse``, with ``Plan.markov`` and the φ-functions of
``phi_functions``). docs/dynamics.md §2 has the derivations and the accuracy.

Nothing here depends on x0 or on the input's coefficients: a ``Plan`` is cached (``cached_plan``)
and a segment only projects its initial state (``Plan.residues``, one sparse product).
"""
from __future__ import annotations

import math
from collections import OrderedDict
from typing import Callable, List, Optional

import numpy as np
from scipy.linalg import lapack, matrix_balance, schur

ROW_GAMMA, ROW_GAMMA_DOT, ROW_GAMMA_DDOT = 0, 1, 2
#: poles closer than CLUSTER_TOL·max(1, |λ_i|, |λ_j|) [rad/s] are treated as one cluster block
CLUSTER_TOL = 3e-2


# -- Schur forms and clusters -------------------------------------------------------------------
def near_poles(a: np.ndarray, b, tol: float = CLUSTER_TOL) -> np.ndarray:
    """|a − b| ≤ tol·max(1, |a|, |b|): the clustering criterion, elementwise (broadcasting)."""
    return np.abs(a - b) <= tol * np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))


def _clusters(lam: np.ndarray, tol: float) -> np.ndarray:
    """Cluster label per pole: connected components of ``near_poles``."""
    n = lam.shape[0]
    near = near_poles(lam[:, None], lam[None, :], tol)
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


def expm_stack(M: np.ndarray) -> np.ndarray:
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


def balanced_schur(A: np.ndarray):
    """(U, Z, d) with A = D Z U Zᴴ D⁻¹, D = diag(d) a power-of-2 balancing, U upper triangular."""
    Bm, (d, _) = matrix_balance(A, permute=False, separate=True)
    U, Z = schur(Bm.astype(complex), output="complex", check_finite=False)
    return U, Z, d


class _Spectral:
    """C e^{Aτ} x0 as a linear map of x0, from a Schur form A = D Z U Zᴴ D⁻¹ (``balanced_schur``):
    single poles ``lam`` with C-columns ``L`` and weight rows ``W`` (the term of pole k is
    L[:, k]·(W[k]·x0) e^{λ_k τ}), and cluster blocks (λ̄, N = T_b − λ̄, L_b, W_b) whose term is
    L_b e^{λ̄τ} e^{Nτ} (W_b x0). Clusters are made contiguous (``ztrsen``) and decoupled from the
    rest by triangular Sylvester equations (``ztrsyl``, well conditioned: clusters are separated)."""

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


class _Projected:
    """A ``_Spectral`` seen through output rows C (the driver's state -> γ, γ̇, γ̈)."""

    __slots__ = ("lam", "L", "W", "clusters")

    def __init__(self, sp: _Spectral, C: np.ndarray):
        self.lam, self.L, self.W = sp.lam, C @ sp.L, sp.W
        self.clusters = [(lb, Nc, C @ Lc, Wc) for lb, Nc, Lc, Wc in sp.clusters]


def _fold_map(lam: np.ndarray, rtol: float = 1e-12):
    """A is real, so Re(R' e^{λ'τ}) = Re(conj(R') e^{conj(λ')τ}): the term of a lower-half-plane
    pole λ' whose conjugate is (to rounding, ``rtol``) an upper-half-plane pole λ joins λ's
    column, conjugated. Returns (kept poles, folded column of every pole, conjugated flag)."""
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


# -- the plan --------------------------------------------------------------------------------------
def mode_poles(omega: np.ndarray, zeta: np.ndarray):
    """μ± = −ζω ± ω√(ζ² − 1) of each mode, without cancellation (ζ > 1: μ+ = −ω/(ζ + √(ζ²−1)))."""
    under = zeta < 1.0
    root = np.sqrt(np.abs(zeta * zeta - 1.0))
    mu_p = np.where(under, -zeta * omega + 1j * omega * root, -omega / (zeta + root))
    mu_m = np.where(under, -zeta * omega - 1j * omega * root, -omega * (zeta + root))
    return mu_p, mu_m


class Plan:
    """The x0-independent spectral form of a driver (``G``, n_G states, output rows ``Cg`` onto
    γ, γ̇, γ̈; modes forced by κ_r·(u·x_G)) plus n modes (ω_r, ζ_r, κ_r = ``coupling``).

    Input vector x = [x_G, η_1..η_n, η̇_1..η̇_n]; output rows γ, γ̇, γ̈, η, η̇ (3 + 2n). Columns:
    the M distinct poles (conjugate pairs folded), one spare pole slot (index M, pole 0: a
    segment may put its forcing frequency there), then one column per 2×2 cluster pair (a, d)
    with basis τ·exp[aτ, dτ]. ``residues(x)`` maps x to the columns' residues in real form
    [Re R | −Im R] (rows, 2C) (a sparse product), so that y = residues @ [Re b; Im b]
    (``ClosedForm``).

    Per mode: well-separated poles give factored residues (vectorised over modes); a mode whose
    poles are within CLUSTER_TOL of the driver's (or of each other), or any forced mode when the
    driver has a cluster, uses its own (2 + n_G)-state Schur form [[T_M, Z_Mᴴ K_r Z_G], [0, U_G]],
    so that its rows never mix with another mode's and the driver poles are bitwise shared."""

    def __init__(self, G: np.ndarray, u: np.ndarray, Cg: np.ndarray, omega: np.ndarray, zeta: np.ndarray,
                 coupling: np.ndarray):
        n = omega.shape[0]
        rows = 3 + 2 * n
        nG = G.shape[0]
        n_in = nG + 2 * n
        inG = np.arange(nG)
        tol = CLUSTER_TOL
        self._system = (G, u, Cg, omega, zeta, coupling)
        parts = []          # pole terms: (rows (B, R), poles (B, K), coef (B, R, K, I), inputs (B, I))
        dd_parts = []       # 2×2 blocks: (rows (R,), (a, d), coef (R, I), inputs (I,))
        big = []            # larger blocks: (rows, (λ̄, N, L_b, W_b over all n_in inputs))

        def add_spectral(idx, sp, inp):
            parts.append((idx[None], sp.lam[None], (sp.L[:, :, None] * sp.W[None, :, :])[None], inp[None]))
            for lb, Nc, Lc, Wc in sp.clusters:
                if Nc.shape[0] == 2:
                    T = Nc + lb * np.eye(2)
                    a, d, b = complex(T[0, 0]), complex(T[1, 1]), complex(T[0, 1])
                    C = np.stack([Lc[:, 0, None] * Wc[0][None, :], Lc[:, 1, None] * Wc[1][None, :]], axis=1)
                    parts.append((idx[None], np.array([[a, d]]), C[None], inp[None]))
                    dd_parts.append((idx, (a, d), b * Lc[:, 0, None] * Wc[1][None, :], inp))
                else:
                    Wf = np.zeros((Wc.shape[0], n_in), dtype=complex)
                    Wf[:, inp] = Wc
                    big.append((idx, (lb, Nc, Lc, Wf)))

        lamG = np.zeros(0, dtype=complex)
        LG = np.zeros((nG, 0), dtype=complex)
        Wg = np.zeros((0, nG), dtype=complex)
        g_clustered = False
        self.driver_poles = np.zeros(0, dtype=complex)
        if nG:
            Ug, Zg, dg = balanced_schur(G)
            self.driver_poles = np.diag(Ug).copy()
            spG = _Spectral(Ug, Zg, dg, np.eye(nG))     # the driver's state: Σ V_j e^{λ_j τ} + blocks
            lamG, LG, Wg = spG.lam, spG.L, spG.W
            g_clustered = bool(spG.clusters)
            if np.any(Cg != 0):
                add_spectral(np.arange(3), _Projected(spG, Cg), inG)
        om = omega
        mu_p, mu_m = mode_poles(omega, zeta)
        self.mu_p, self.mu_m = mu_p, mu_m
        #: spectral radius of the whole system (every pole: the driver's and the modes')
        self.radius = float(np.max(np.abs(np.concatenate([self.driver_poles, mu_p, mu_m, [0.0]]))))
        mag = np.maximum(1.0, np.abs(mu_m))
        forced = (coupling != 0.0) & (nG > 0)
        self.forced = forced
        fast = np.abs(mu_p - mu_m) > tol * mag                        # not a (nearly) double mode pole
        if lamG.size:
            near = near_poles(lamG[None, :], mu_p[:, None], tol) | near_poles(lamG[None, :], mu_m[:, None], tol)
            fast &= ~(forced & near.any(axis=1))
        if g_clustered:                                  # the driver itself has a cluster block
            fast &= ~forced
        F = np.nonzero(fast)[0]
        if F.size:
            # Fast path (all poles well separated): particular part at the driver's poles, residue
            # κ_r(u·V_j)/((λ_j − μ+)(λ_j − μ−)), plus the free modes fitted to (η0, η̇0).
            k = F.size
            q = (coupling[F, None] * (u @ LG)[None, :]) if nG else np.zeros((k, 0), dtype=complex)
            mp, mm = mu_p[F], mu_m[F]
            dp = lamG[None, :] - mp[:, None]
            dm_ = lamG[None, :] - mm[:, None]
            den = dp * dm_
            A = q / np.where(den == 0, 1.0, den)          # den = 0 only for unforced modes (q = 0)
            rows_F = np.concatenate([3 + F, 3 + n + F])
            if lamG.size:
                coef = np.vstack([A, A * lamG[None, :]])[:, :, None] * Wg[None, :, :]
                parts.append((rows_F[None], lamG[None], coef[None], inG[None]))
            # c± from η(0) = η0, η̇(0) = η̇0: c+ = (e1 − μ−e0)/(μ+ − μ−), c− = (μ+e0 − e1)/(μ+ − μ−) with
            # e0 = η0 − Σ_j P_j, e1 = η̇0 − Σ_j λ_j P_j; the driver's part of c± is ∓Σ_j q_j/(λ_j − μ±)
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
        for r in np.nonzero(~fast)[0]:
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
            K[1] = g * u                                 # κ_r (u·x_G): Γ_r γ̈ (Eq. 15) or φ_r F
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
        self._finish(rows, n_in, parts, dd_parts, big)

    def _finish(self, rows, n_in, parts, dd_parts, big) -> None:
        """Columns (distinct poles folded, the spare slot, the 2×2 pairs) and the sparse map
        x -> residues in real form [Re R_0..Re R_{C−1}, −Im R_0..−Im R_{C−1}]."""
        col = {}
        lam: List[complex] = []
        for _, pl, _, _ in parts:
            for v in pl.ravel().tolist():
                if v not in col:
                    col[v] = len(lam)
                    lam.append(v)
        poles, fcol, fconj = _fold_map(np.array(lam, dtype=complex))
        M = poles.shape[0]
        pairs = list(dict.fromkeys(key for _, key, _, _ in dd_parts))
        n2 = len(pairs)
        nc = M + 1 + n2
        tgt, srcs, coef = [], [], []
        for idx, pl, C, inp in parts:           # idx (B, R), pl (B, K), C (B, R, K, I), inp (B, I)
            if not pl.size:
                continue
            cols = np.array([col[v] for v in pl.ravel().tolist()], dtype=int).reshape(pl.shape)
            fc, sign = fcol[cols], np.where(fconj[cols], 1.0, -1.0)
            base = np.broadcast_to(idx[:, :, None, None] * (2 * nc) + fc[:, None, :, None], C.shape)
            s = np.broadcast_to(inp[:, None, None, :], C.shape)
            tgt += [base.ravel(), (base + nc).ravel()]
            srcs += [s.ravel(), s.ravel()]
            coef += [C.real.ravel(), (C.imag * sign[:, None, :, None]).ravel()]
        pair_col = {key: M + 1 + i for i, key in enumerate(pairs)}
        for idx, key, C, inp in dd_parts:       # idx (R,), C (R, I), inp (I,)
            base = np.broadcast_to(idx[:, None] * (2 * nc) + pair_col[key], C.shape)
            s = np.broadcast_to(inp[None, :], C.shape)
            tgt += [base.ravel(), (base + nc).ravel()]
            srcs += [s.ravel(), s.ravel()]
            coef += [C.real.ravel(), (-C.imag).ravel()]
        if tgt:
            tgt, srcs, coef = np.concatenate(tgt), np.concatenate(srcs), np.concatenate(coef)
            nz = coef != 0.0
            self.tgt, self.src, self.coef = tgt[nz], srcs[nz], coef[nz]
        else:
            self.tgt = self.src = np.zeros(0, dtype=int)
            self.coef = np.zeros(0)
        self.rows, self.n_in, self.M, self.n_cols = rows, n_in, M, nc
        self.poles = poles
        self.lam = np.concatenate([poles, [0.0]])        # pole of every exponential column (slot: 0)
        self.pairs = pairs
        self.pair_a = np.array([a for a, _ in pairs], dtype=complex)
        self.pair_d = np.array([d for _, d in pairs], dtype=complex)
        self.big = _BigBlocks(rows, big) if big else None
        self.clustered = bool(n2 or big)
        self._size = rows * 2 * nc
        work = max(1, rows * 2 * nc)
        self.chunk = int(min(4096, max(64, 2 ** math.floor(math.log2(240_000 / work)))))
        self.inputs = {}                                 # closed_form.input_response's cache

    # -- per segment -------------------------------------------------------------------------
    def residues(self, x: np.ndarray) -> np.ndarray:
        """Residues [Re R | −Im R] (rows, 2·n_cols) for input vector ``x``."""
        return np.bincount(self.tgt, weights=self.coef * x[self.src], minlength=self._size).reshape(self.rows, -1)

    def markov(self, b_in: np.ndarray, count: int) -> np.ndarray:
        """C A^i B, i = 0..count−1 (rows, count): the real system's Markov parameters for input
        vector B, by repeated products with the (block-triangular, real) A, so every mode's rows
        only ever combine that mode's and the driver's numbers."""
        G, u, Cg, omega, zeta, coupling = self._system
        n, nG = omega.shape[0], G.shape[0]
        A = np.zeros((nG + 2 * n, nG + 2 * n))
        A[:nG, :nG] = G
        r = np.arange(n)
        A[nG + r, nG + n + r] = 1.0
        A[nG + n + r, nG + r] = -omega * omega
        A[nG + n + r, nG + n + r] = -2.0 * zeta * omega
        A[nG + n:, :nG] = coupling[:, None] * u[None, :]
        C = np.zeros((3 + 2 * n, nG + 2 * n))
        C[:3, :nG] = Cg
        C[3:, nG:] = np.eye(2 * n)
        out = np.empty((3 + 2 * n, count))
        v = np.array(b_in, dtype=float)
        for i in range(count):
            out[:, i] = C @ v
            v = A @ v
        return out


class _BigBlocks:
    """Cluster blocks of three or more poles (triple, fourfold: ζ_c = ζ_r = 0 or 1 with
    ω_c = ω_r, ...), batched by size: y += Re(L_b e^{λ̄τ} e^{Nτ} w_b), e^{Nτ} by scaling and squaring."""

    def __init__(self, rows: int, blocks):
        self.groups = []
        for p in sorted({cl[1].shape[0] for _, cl in blocks}):
            sel = [(idx, cl) for idx, cl in blocks if cl[1].shape[0] == p]
            N = np.array([cl[1] for _, cl in sel])
            lam_bar = np.array([cl[0] for _, cl in sel])
            Wm = np.array([cl[3] for _, cl in sel])            # (K, p, n_in)
            Lf = np.zeros((rows, len(sel), p), dtype=complex)
            for k, (idx, cl) in enumerate(sel):
                Lf[idx, k, :] = cl[2]
            self.groups.append((N, lam_bar, Wm, Lf))

    def weights(self, x: np.ndarray) -> list:
        return [Wm @ x for _, _, Wm, _ in self.groups]

    def add(self, y: np.ndarray, t: np.ndarray, weights: list) -> None:
        for (N, lam_bar, _, Lf), W in zip(self.groups, weights):
            E = expm_stack(N[:, None, :, :] * t[None, :, None, None])        # (K, nt, p, p)
            v = np.einsum("ktij,kj->kti", E, W) * np.exp(np.multiply.outer(lam_bar, t))[:, :, None]
            y += np.einsum("rkp,ktp->rt", Lf, v).real

    def add_input(self, y: np.ndarray, t: np.ndarray, weights: list, coeffs: np.ndarray) -> None:
        """The response from rest to the input Σ_j u_j τ^j (``coeffs``) entering block b through
        v_b = W_b B (``weights``): the top of e^{Ãτ}[0; ξ0] with Ã = [[T_b, v_b e_0ᵀ], [0, J]],
        J the shift (ξ = [u, u', ..., u^(d)]), ξ0 = [j!·u_j]."""
        K = coeffs.shape[0]
        xi0 = coeffs * np.array([math.factorial(j) for j in range(K)])
        for (N, lam_bar, _, Lf), V in zip(self.groups, weights):
            nb, p = N.shape[0], N.shape[1]
            A = np.zeros((nb, p + K, p + K), dtype=complex)
            A[:, :p, :p] = N + lam_bar[:, None, None] * np.eye(p)
            A[:, :p, p] = V
            A[:, p + np.arange(K - 1), p + 1 + np.arange(K - 1)] = 1.0
            E = expm_stack(A[:, None] * t[None, :, None, None])                # (K_b, nt, p+K, p+K)
            q = E[:, :, :p, p:] @ xi0                                          # (K_b, nt, p)
            y += np.einsum("rkp,ktp->rt", Lf, q).real


# -- cache -------------------------------------------------------------------------------------------
#: plans kept (least recently used dropped)
PLAN_CACHE_SIZE = 32
_PLANS: "OrderedDict[tuple, Plan]" = OrderedDict()


def cached_plan(key: tuple, build: Callable[[], Plan]) -> Plan:
    """The plan for ``key`` from the LRU cache, built by ``build()`` on a miss."""
    plan = _PLANS.get(key)
    if plan is None:
        plan = build()
        _PLANS[key] = plan
        if len(_PLANS) > PLAN_CACHE_SIZE:
            _PLANS.popitem(last=False)
    else:
        _PLANS.move_to_end(key)
    return plan


def clear_plan_cache() -> None:
    """Forget every cached plan (benchmarks start from an empty cache)."""
    _PLANS.clear()


def free_modes_plan(omega: np.ndarray, zeta: np.ndarray) -> Plan:
    """The cached plan of the free, uncoupled modes (no driver; rows γ, γ̇, γ̈ stay zero): input
    vector x = [η, η̇]; forcing enters through ``closed_form.input_response`` (a point force, a measured γ̈)."""
    return cached_plan(("modes",) + model_key(omega, zeta, None)[:2],
                       lambda: Plan(np.zeros((0, 0)), np.zeros(0), np.zeros((3, 0)), omega, zeta, np.zeros_like(omega)))


def model_key(omega: np.ndarray, zeta: np.ndarray, coupling: Optional[np.ndarray]) -> tuple:
    """The modes' part of a plan's cache key (exact bytes of ω_r, ζ_r and κ_r)."""
    return (omega.tobytes(), zeta.tobytes(), None if coupling is None else coupling.tobytes())
