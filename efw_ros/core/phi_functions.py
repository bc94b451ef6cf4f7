"""The basis functions of the closed forms: the φ-functions φ_k(z) = Σ_i z^i/(i + k)! (φ_0 = e^z,
φ_{k+1}(z) = (φ_k(z) − 1/k!)/z), their divided differences φ_k[x, y], and τ·exp[aτ, dτ], the
exponential of a 2×2 cluster block's off-diagonal — all evaluated without cancellation, vectorised
(docs/dynamics.md §2.1, §2.3; accuracy against mpmath in test/test_spectral.py).
"""
from __future__ import annotations

import cmath
import math

import numpy as np

from .servo import MAX_DEGREE


def _sinhc(z: np.ndarray) -> np.ndarray:
    """sinh(z)/z for complex z (|z| ≤ 1/2 in use): series below 1e-3, where sinh(z)/z would cancel."""
    z2 = z * z
    small = np.abs(z) < 1e-3
    zb = np.where(small, 1.0, z)
    return np.where(small, 1.0 + z2 / 6.0 * (1.0 + z2 / 20.0), np.sinh(zb) / zb)


def exp_dd(a: np.ndarray, d: np.ndarray, t: np.ndarray) -> np.ndarray:
    """τ·exp[aτ, dτ] = (e^{aτ} − e^{dτ})/(a − d) for pairs (a, d) at times t: shape (len(t), len(a)).
    Where |(a − d)τ|/2 ≤ 1/2 it is τ·e^{(a+d)τ/2}·sinh(hτ)/(hτ), h = (a − d)/2: no cancellation,
    exact at a = d (the double pole's τe^{aτ})."""
    ht = np.multiply.outer(t, (a - d) / 2.0)
    near = np.abs(ht) <= 0.5
    diff = a - d
    inv = np.where(diff != 0, 1.0 / np.where(diff != 0, diff, 1.0), 0.0)
    direct = (np.exp(np.multiply.outer(t, a)) - np.exp(np.multiply.outer(t, d))) * inv
    series = t[:, None] * np.exp(np.multiply.outer(t, (a + d) / 2.0)) * _sinhc(np.where(near, ht, 0.0))
    return np.where(near, series, direct)


def exp_dd_one(pairs, tau: float) -> list:
    """``exp_dd`` at one instant for a few pairs (Python complex arithmetic: the per-tick path)."""
    out = []
    for a, d in pairs:
        h = (a - d) * 0.5 * tau
        if abs(h) <= 0.5:
            sc = 1.0 + h * h / 6.0 * (1.0 + h * h / 20.0) if abs(h) < 1e-3 else cmath.sinh(h) / h
            out.append(tau * cmath.exp((a + d) * 0.5 * tau) * sc)
        else:
            out.append((cmath.exp(a * tau) - cmath.exp(d * tau)) / (a - d))
    return out


#: φ_k(z) by its Taylor series for |z| ≤ PHI_SERIES_RADIUS (N_SERIES terms), else from e^z
PHI_SERIES_RADIUS = 3.0
N_SERIES = 32
#: the response from rest to a polynomial input as a power series in τ (Markov parameters) while
#: ρτ ≤ TAYLOR_RADIUS (ρ the spectral radius; N_TAYLOR terms: 4^40/40! < 1e-23)
TAYLOR_RADIUS = 4.0
N_TAYLOR = 40
_KMAX = MAX_DEGREE + 1
_KTAB = _KMAX + 3                     # φ up to k = 9 (the Taylor form of phi_dd_table)
#: SERIES_COEFFS[i, k] = 1/(i + k)!: the Taylor coefficients of φ_k (and of the power series of (2.3))
SERIES_COEFFS = np.array([[1.0 / math.factorial(i + k) for k in range(_KTAB + 1)] for i in range(N_TAYLOR)])
_INV_FACT = np.array([1.0 / math.factorial(k) for k in range(_KTAB + 1)])
_SER_DD = np.array([[[1.0 / math.factorial(i + m + 1 + k) for m in range(N_SERIES)] for i in range(N_SERIES)]
                    for k in range(_KMAX + 1)])


def _powers(z: np.ndarray, n: int) -> np.ndarray:
    """z^0 .. z^(n−1) along a new last axis."""
    P = np.empty(z.shape + (n,), complex)
    P[..., 0] = 1.0
    P[..., 1:] = z[..., None]
    return np.cumprod(P, axis=-1, out=P)


def phi_table(z, K: int) -> np.ndarray:
    """φ_0(z) .. φ_K(z) (φ_0 = e^z, φ_k(z) = Σ_i z^i/(i + k)!), shape z.shape + (K + 1,), K ≤ 9.

    |z| ≤ 3: the series (32 terms; the terms' sum of moduli is at most ~20× the value for
    Re z ≤ 0); else φ_k = (e^z − Σ_{i<k} z^i/i!)/z^k, whose cancellation is mild for |z| > 3.
    Relative error ≤ 2e-15 on the closed left half-plane (test/test_spectral.py, vs mpmath)."""
    z = np.asarray(z, complex)
    flat = z.ravel()
    small = np.abs(flat) <= PHI_SERIES_RADIUS
    out = np.empty((flat.shape[0], K + 1), complex)
    e = np.exp(flat)
    if K:
        all_small = small.all()
        if all_small or small.any():
            zs = flat if all_small else np.where(small, flat, 0.0)
            ser = np.vander(zs, N_SERIES, increasing=True) @ SERIES_COEFFS[:N_SERIES, 1:K + 1]
        if not all_small:
            zb = np.where(small, 1.0, flat)
            Pb = np.vander(zb, K + 1, increasing=True)
            big = (e[:, None] - np.cumsum(Pb[:, :K] * _INV_FACT[:K], axis=-1)) / Pb[:, 1:]
            ser = np.where(small[:, None], ser, big) if small.any() else big
        out[:, 1:] = ser
    out[:, 0] = e
    return out.reshape(z.shape + (K + 1,))


def _derivative_maps(kmax: int):
    """φ_k^(n) = Σ_i c_ik φ_i from φ_k' = φ_k − kφ_{k+1}: the maps (D, D³) on indices 0..kmax."""
    D = np.zeros((kmax + 1, kmax + 1))
    for i in range(kmax + 1):
        D[i, i] = 1.0
        if i < kmax:
            D[i + 1, i] = -float(i)
    return D, D @ D @ D


_DD_TINY = 1e-4
_D1, _D3 = _derivative_maps(_KTAB)


def _dd_taylor(mid: np.ndarray, h: np.ndarray, K: int) -> np.ndarray:
    P = phi_table(mid, K + 3)
    return P @ _D1[:K + 4, :K + 1] + (h * h / 6.0)[..., None] * (P @ _D3[:K + 4, :K + 1])


def phi_dd_table(x, y, K: int) -> np.ndarray:
    """Divided differences φ_k[x, y] = (φ_k(x) − φ_k(y))/(x − y) (φ_k'(x) at x = y), k = 0..K,
    for x ≈ y (a cluster block's diagonal times τ), without dividing by x − y.

    - |x|, |y| ≤ 3 and |x − y|/2 = |h| ≤ 1e-4 (coincident poles: ζ_c = 1, ω_c = ω_r with
      ζ_c = ζ_r): the odd Taylor series about m = (x + y)/2, φ_k′(m) + φ_k‴(m)h²/6 (next term
      ~h⁴ ≤ 1e-16), the derivatives from φ_k′ = φ_k − kφ_{k+1} (series values: no cancellation);
    - else |x|, |y| ≤ 3: the double series Σ_{l,m} x^l y^m/(l + m + 1 + k)!;
    - else from the exact exp[x, y] (``exp_dd``) upwards, φ_k[x, y] = (φ_{k−1}[x, y] − φ_k(y))/x
      (Leibniz rule for φ_k = (φ_{k−1} − 1/(k−1)!)/z), dividing by the larger of x, y."""
    x = np.asarray(x, complex)
    y = np.asarray(y, complex)
    h = (x - y) / 2.0
    mid = (x + y) / 2.0
    swap = np.abs(y) > np.abs(x)
    x, y = np.where(swap, y, x), np.where(swap, x, y)              # |x| >= |y|
    small = np.abs(x) <= PHI_SERIES_RADIUS
    tiny = small & (np.abs(h) <= _DD_TINY)
    if tiny.all():
        return _dd_taylor(mid, h, K)
    out = np.empty(x.shape + (K + 1,), complex)
    if small.any():
        X = _powers(np.where(small, x, 0.0), N_SERIES)
        Y = _powers(np.where(small, y, 0.0), N_SERIES)
        ser = np.einsum("...l,klm,...m->...k", X, _SER_DD[:K + 1], Y)
    near = np.abs(h) <= 0.5
    e0 = np.where(near, np.exp(mid) * _sinhc(np.where(near, h, 0.0)),
                  (np.exp(x) - np.exp(y)) / np.where(near, 1.0, x - y))
    out[..., 0] = e0
    if K:
        py = phi_table(y, K)
        xb = np.where(small, 1.0, x)
        prev = e0
        for k in range(1, K + 1):
            prev = (prev - py[..., k]) / xb
            out[..., k] = np.where(small, ser[..., k], prev) if small.any() else prev
    if tiny.any():
        out = np.where(tiny[..., None], _dd_taylor(np.where(tiny, mid, 0.0), h, K), out)
    return out
