"""Exact closed forms on a ``spectral.Plan``: ``InputResponse`` (the response from rest to a
polynomial input, Eq. 2.3 of docs/dynamics.md) and ``ClosedForm`` (one segment's solution: the
plan's residues, a forcing column, larger blocks, a polynomial input and polynomial rows; the
evaluator that ``response.SegmentResponse``, ``point_force.PointForceResponse`` and the intervals
of ``measured.JointStateFollower`` share).
"""
from __future__ import annotations

import cmath
import math
from typing import Optional

import numpy as np

from .errors import InputError
from .phi_functions import N_TAYLOR, SERIES_COEFFS, TAYLOR_RADIUS, exp_dd, exp_dd_one, phi_dd_table, phi_table
from .servo import MAX_DEGREE
from .spectral import Plan

_FACT = np.array([float(math.factorial(k)) for k in range(MAX_DEGREE + 2)])      # j!
_ONE_TO = np.arange(1, MAX_DEGREE + 3)                                           # exponents j + 1
_TAYLOR_POW = np.arange(N_TAYLOR)

def input_response(plan: Plan, b_in: np.ndarray) -> "InputResponse":
    """The plan's response from rest to polynomial inputs through input vector ``b_in`` (cached
    on the plan)."""
    key = b_in.tobytes()
    ir = plan.inputs.get(key)
    if ir is None:
        ir = plan.inputs[key] = InputResponse(plan, b_in)
    return ir


class InputResponse:
    """The exact response from rest of a ``Plan``'s system to a polynomial input u(τ) = Σ_j u_j τ^j
    (degree ≤ MAX_DEGREE) entering through the fixed input vector B (the servo's ω_c²γ_in, or a
    mode forcing κ_r·u):

        F(τ) = ∫_0^τ e^{A(τ−s)} B u(s) ds = Σ_j u_j j! τ^{j+1} φ_{j+1}(Aτ) B.

    - ρτ ≤ TAYLOR_RADIUS: the power series F(τ) = Σ_i C A^i B τ^i Σ_j u_j j! τ^{j+1}/(i + j + 1)!
      with the real Markov parameters C A^i B (``Plan.markov``): one small product, no poles;
    - else the spectral form: per pole column Σ_j u_j j! τ^{j+1} φ_{j+1}(λτ), per 2×2 pair (the
      off-diagonal of φ_k of the block) Σ_j u_j j! τ^{j+2} φ_{j+1}[aτ, dτ] (``phi_table``,
      ``phi_dd_table``), the residues being the plan's map applied to B; larger blocks by the
      augmented exponential."""

    def __init__(self, plan: Plan, b_in: np.ndarray):
        RR = plan.residues(b_in)
        nc = plan.n_cols
        R = RR[:, :nc] - 1j * RR[:, nc:]
        M = plan.M
        self.plan = plan
        self.Gp = np.ascontiguousarray(R[:, :M])
        self.Gd = np.ascontiguousarray(R[:, M + 1:])
        self.poles = plan.poles
        self.big_weights = plan.big.weights(b_in) if plan.big is not None else None
        self.markov = plan.markov(b_in, N_TAYLOR)
        #: every array it evaluates with is finite (a plan of overflowed values is not)
        self.finite = all(np.isfinite(a).all() for a in (self.Gp, self.Gd, self.markov, plan.lam)) and \
            (self.big_weights is None or all(np.isfinite(w).all() for w in self.big_weights))
        #: τ below which the power series is used
        self.t_taylor = TAYLOR_RADIUS / plan.radius if plan.radius > 0 else math.inf

    def add_one(self, y: np.ndarray, tau: float, coeffs: np.ndarray) -> None:
        """y (rows,) += the response at one instant τ [s] (the per-tick path of ``add``)."""
        K = coeffs.shape[0]
        w = coeffs * _FACT[:K] * np.power(tau, _ONE_TO[:K])                     # j! u_j τ^{j+1}
        if tau <= self.t_taylor:
            y += self.markov @ ((SERIES_COEFFS[:, 1:K + 1] @ w) * np.power(tau, _TAYLOR_POW))
            return
        acc = self.Gp @ (phi_table(self.poles * tau, K)[:, 1:] @ w)
        plan = self.plan
        if plan.pairs:
            acc += self.Gd @ (phi_dd_table(plan.pair_a * tau, plan.pair_d * tau, K)[:, 1:] @ (w * tau))
        y += acc.real
        if self.big_weights is not None:
            plan.big.add_input(y[:, None], np.array([float(tau)]), self.big_weights, coeffs)

    def add(self, y: np.ndarray, t: np.ndarray, coeffs: np.ndarray) -> None:
        """y (rows, len(t)) += the response at times t [s] to Σ_j coeffs[j] τ^j."""
        K = coeffs.shape[0]
        tp = np.power.outer(t, _ONE_TO[:K]) * (coeffs * _FACT[:K])[None, :]    # j! u_j τ^{j+1}
        short = t <= self.t_taylor
        if short.any():
            ts = t[short]
            y[:, short] += self.markov @ ((tp[short] @ SERIES_COEFFS[:, 1:K + 1].T) * np.power.outer(ts, _TAYLOR_POW)).T
        if short.all():
            return
        long_ = ~short
        t, tp = t[long_], tp[long_]
        P = phi_table(np.multiply.outer(t, self.poles), K)                     # (nt, M, K+1)
        acc = self.Gp @ np.einsum("tmk,tk->mt", P[:, :, 1:], tp)
        plan = self.plan
        if plan.pairs:
            D = phi_dd_table(np.multiply.outer(t, plan.pair_a), np.multiply.outer(t, plan.pair_d), K)
            acc += self.Gd @ np.einsum("tmk,tk->mt", D[:, :, 1:], tp * t[:, None])
        yl = acc.real
        if self.big_weights is not None:
            plan.big.add_input(yl, t, self.big_weights, coeffs)
        y[:, long_] += yl


#: instants per block when a polynomial input is evaluated at many instants (bounded temporaries)
POLY_CHUNK = 256


class ClosedForm:
    """One segment's exact solution on a ``Plan``:

        y(τ) = const + Re(R·b(τ)) + big blocks + F_u(τ) + P(τ),

    R = ``residues`` ([Re R | −Im R] from ``Plan.residues``, possibly with the spare pole slot set
    to a forcing frequency: ``lam``), F_u the response from rest to the polynomial input u
    (``InputResponse``), P(τ) polynomials added to a few rows directly (``direct``: the servo's
    ω_c²γ_in in γ̈, a measured γ). At τ = 0 the initial state ``y0`` is returned exactly.
    For many instants, columns whose residues are all exactly zero (an unused forcing slot, a mode
    with Γ_r = 0 at rest) are dropped: they would add exact zeros. Subclasses set the fields with
    ``_set``."""

    def _set(self, plan: Plan, residues: np.ndarray, lam: np.ndarray, x: np.ndarray, const: np.ndarray,
             y0: Optional[np.ndarray], input_response: Optional["InputResponse"] = None,
             u: Optional[np.ndarray] = None, direct_rows=None, direct_coef: Optional[np.ndarray] = None) -> None:
        self._plan, self._const, self._y0 = plan, const, y0
        self._RR, self._lam = residues, lam
        self._form = None                                # the many-instant form, built on first evaluate
        self._Rc = None                                  # complex residues, built on first evaluate_one
        self._bigw = plan.big.weights(x) if plan.big is not None else None
        self._input, self._u = (input_response, u) if u is not None else (None, None)
        self._drows, self._dcoef = direct_rows, direct_coef
        # the plain case (no pair columns, no larger blocks, no polynomial input): one mat-vec
        self._plain = not plan.pairs and self._bigw is None and self._input is None and direct_rows is None
        self._chunk = plan.chunk if self._input is None else min(plan.chunk, POLY_CHUNK)
        self.n_rows = plan.rows

    @property
    def finite(self) -> bool:
        """Every value the segment is evaluated from is finite: the initial state, the residues and
        exponents, the larger blocks' weights, the polynomial input and its response, the direct
        polynomial rows (the sum of each array: finite values so large that it overflows count as
        not finite)."""
        return (math.isfinite(self._RR.sum() + (0.0 if self._y0 is None else self._y0.sum()))
                and cmath.isfinite(self._lam.sum())
                and (self._bigw is None or all(np.isfinite(w).all() for w in self._bigw))
                and (self._input is None or (self._input.finite and math.isfinite(self._u.sum())))
                and (self._dcoef is None or math.isfinite(self._dcoef.sum())))

    @property
    def poles(self) -> np.ndarray:
        """The plan's distinct single poles (conjugate pairs folded)."""
        return self._plan.poles

    @property
    def residues(self) -> np.ndarray:
        """Complex residues (rows, M) of the plan's single-pole terms Re(R_k e^{λ_k τ}) (``poles``)."""
        M, nc = self._plan.M, self._plan.n_cols
        return self._RR[:, :M] - 1j * self._RR[:, nc:nc + M]

    @property
    def clustered(self) -> bool:
        """True if the plan in use has cluster blocks (repeated or nearly repeated poles)."""
        return self._plan.clustered

    def _many(self) -> tuple:
        """The many-instant form: residues and basis data without the columns whose residues are
        all exactly zero (built once, on the first ``evaluate``)."""
        if self._form is None:
            plan, RR, lam = self._plan, self._RR, self._lam
            nc, m = plan.n_cols, plan.M + 1
            used = RR.any(axis=0)
            used = used[:nc] | used[nc:]
            if used.all():
                pairs, pa, pd = plan.pairs, plan.pair_a, plan.pair_d
            else:
                keep = np.flatnonzero(used)
                RR = RR[:, np.concatenate([keep, nc + keep])]
                ke, kp = keep[keep < m], keep[keep >= m] - m
                lam = lam[ke]
                pairs, pa, pd = [plan.pairs[i] for i in kp.tolist()], plan.pair_a[kp], plan.pair_d[kp]
            self._form = (RR, np.ascontiguousarray(lam.real), np.ascontiguousarray(lam.imag), pairs, pa, pd)
        return self._form

    def _basis(self, form: tuple, t: np.ndarray) -> np.ndarray:
        """[Re b; Im b] (2·columns, len(t)): e^{λτ} = e^{aτ}(cos bτ + i sin bτ) for the exponential
        columns (real exp/cos/sin, vectorised), τ·exp[aτ, dτ] for the pairs."""
        RR, lre, lim, pairs, pa, pd = form
        nc, m = RR.shape[1] // 2, lre.shape[0]
        E = np.empty((2 * nc, t.shape[0]))
        ea = np.exp(np.multiply.outer(lre, t))
        ph = np.multiply.outer(lim, t)
        np.cos(ph, out=E[:m])
        np.sin(ph, out=E[nc:nc + m])
        E[:m] *= ea
        E[nc:nc + m] *= ea
        if pairs:
            D = exp_dd(pa, pd, t).T
            E[m:nc], E[nc + m:] = D.real, D.imag
        return E

    def _extras(self, y: np.ndarray, t: np.ndarray) -> None:
        plan = self._plan
        if self._bigw is not None:
            plan.big.add(y, t, self._bigw)
        if self._input is not None:
            self._input.add(y, t, self._u)
        if self._drows is not None:
            y[self._drows] += np.polynomial.polynomial.polyval(t, self._dcoef.T)

    def evaluate(self, tau) -> np.ndarray:
        """Rows at ``tau`` [s] (scalar or 1-D): shape (rows, len(tau))."""
        t = np.atleast_1d(np.asarray(tau, dtype=float))
        if t.ndim != 1:
            raise InputError("tau", f"expected a scalar or 1-D array, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise InputError("tau", "must be finite")
        y = np.empty((self.n_rows, t.shape[0]))
        extras = self._bigw is not None or self._input is not None or self._drows is not None
        # blocks of instants: bounded temporaries, and products small enough that BLAS stays on
        # one thread (a threaded GEMM is several times slower on a loaded machine)
        chunk = self._chunk
        form = self._many()
        for i0 in range(0, t.shape[0], chunk):
            tc = t[i0:i0 + chunk]
            yc = y[:, i0:i0 + chunk]
            np.matmul(form[0], self._basis(form, tc), out=yc)
            if extras:
                self._extras(yc, tc)
        y += self._const[:, None]
        if self._y0 is not None:
            zero = t == 0.0
            if zero.any():
                y[:, zero] = self._y0[:, None]           # the initial state itself, exactly
        return y

    def evaluate_one(self, tau: float) -> np.ndarray:
        """Rows at one instant τ [s] (the fast path): shape (rows,)."""
        if tau == 0.0 and self._y0 is not None:
            return self._y0.copy()
        Rc = self._Rc
        if Rc is None:
            plan, RR = self._plan, self._RR
            nc = plan.n_cols
            if self._plain and self._lam is plan.lam:        # the forcing slot is unused: leave it out
                M = plan.M
                Rc = self._Rc = RR[:, :M] - 1j * RR[:, nc:nc + M]
                self._lam1 = plan.poles
            else:
                Rc = self._Rc = RR[:, :nc] - 1j * RR[:, nc:]
                self._lam1 = self._lam
        if self._plain:
            return (Rc @ np.exp(self._lam1 * tau)).real + self._const
        plan = self._plan
        if plan.pairs:
            b = np.empty(plan.n_cols, dtype=complex)
            np.exp(self._lam * tau, out=b[:plan.M + 1])
            b[plan.M + 1:] = exp_dd_one(plan.pairs, tau)
            y = (Rc @ b).real + self._const
        else:
            y = (Rc @ np.exp(self._lam * tau)).real + self._const
        if self._bigw is not None:
            plan.big.add(y[:, None], np.array([float(tau)]), self._bigw)
        if self._input is not None:
            self._input.add_one(y, tau, self._u)
        if self._drows is not None:
            for row, coef in zip(self._drows, self._dcoef.tolist()):
                acc = 0.0
                for ck in reversed(coef):
                    acc = acc * tau + ck
                y[row] += acc
        return y
