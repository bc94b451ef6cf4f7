"""The wing's modes driven by a measured flap angle (a real servo's joint states).

Samples (t_k [ns], γ_k [rad], γ̇_k [rad/s] or None) arrive in time order. Between consecutive
samples γ is the cubic Hermite interpolant of (γ, γ̇) at both ends, so γ̈ = a + bτ is linear on
each interval and every mode's response to Γ_r γ̈ (Eq. 9/15) is solved exactly in closed form
(``closed_form.InputResponse``: the free oscillator plus the response from rest to the linear
forcing, ζ_r = 0 and ζ_r = 1 included), chained from interval to interval with the exact state.

Rules (docs/dynamics.md §11):

- **Coverage.** ``state(t)`` exists only for t between the first sample of the kept history and
  the end of the last complete interval: it never extrapolates (None for one instant,
  InputError for an array with an uncovered instant).
- **Without velocities** (γ̇ None), γ̇_k is the derivative at t_k of the quadratic through the
  samples k−1, k, k+1 (the three-point central difference on a non-uniform grid, second order);
  at a run's first sample the quadratic through its first three samples, at its last (before a
  gap) through its last three, with two samples the chord. An interval is complete once both
  ends have a rate: one sample of extra lag without velocities.
- **Bad samples** (non-finite values, a stamp equal to or older than the newest one that is
  still within the kept history) raise InputError and change nothing.
- **Gaps.** A sample more than ``max_sample_gap_ns`` (default 0.1 s) after the previous one ends
  the run (its last interval completed with the one-sided rule) and starts a new one there with
  the modes at rest (``GAP_RESTARTED``): the state across the gap is unknown.
- **Clock jump back.** A stamp older than the kept history (``start_ns``) starts afresh there with
  the modes at rest (``RESTARTED``), as ``timeline.SegmentFollower`` does with an old segment.
- **History.** At most ``max_intervals`` intervals are kept (the oldest dropped), for late
  evaluation.
"""
from __future__ import annotations

import bisect
from typing import List, Optional

import numpy as np

from .closed_form import ClosedForm, input_response
from .errors import InputError, require_finite, require_ns
from .response import WingModes
from .spectral import free_modes_plan
from .timeline import NS, RESTARTED, STARTED, State

GAP_RESTARTED = "gap_restarted"      # a sample after a gap: new run, modes at rest
#: default longest interval between samples [ns] that is interpolated
MAX_SAMPLE_GAP_NS = 100_000_000
#: default number of intervals kept for late evaluation
MAX_INTERVALS = 1024


def hermite(g0: float, v0: float, g1: float, v1: float, h: float) -> List[float]:
    """Coefficients (in τ ∈ [0, h]) of the cubic with (γ, γ̇) = (g0, v0) at 0 and (g1, v1) at h."""
    d = g1 - g0
    return [g0, v0, (3.0 * d - (2.0 * v0 + v1) * h) / (h * h), (-2.0 * d + (v0 + v1) * h) / (h * h * h)]


def _rate_central(t0, g0, t1, g1, t2, g2) -> float:
    """d/dt at t1 of the quadratic through three samples (non-uniform central difference)."""
    hm, hp = t1 - t0, t2 - t1
    return (hm * hm * (g2 - g1) + hp * hp * (g1 - g0)) / (hm * hp * (hm + hp))


def _rate_end(t0, g0, t1, g1, t2, g2, at_first: bool) -> float:
    """d/dt at t0 (``at_first``) or at t2 of the quadratic through three samples."""
    h1, h2 = t1 - t0, t2 - t1
    if at_first:
        return -(2 * h1 + h2) / (h1 * (h1 + h2)) * g0 + (h1 + h2) / (h1 * h2) * g1 - h1 / (h2 * (h1 + h2)) * g2
    return h2 / (h1 * (h1 + h2)) * g0 - (h1 + h2) / (h1 * h2) * g1 + (2 * h2 + h1) / (h2 * (h1 + h2)) * g2


class _Interval(ClosedForm):
    """One interval [t0, t0 + h]: rows γ, γ̇, γ̈ from the Hermite cubic, η, η̇ exact."""

    def __init__(self, follower: "JointStateFollower", t0_ns: int, t1_ns: int, cubic: List[float],
                 eta0: np.ndarray, eta_dot0: np.ndarray):
        self.t0_ns, self.t1_ns = t0_ns, t1_ns
        n = follower.n_modes
        plan = follower._plan
        g0, v0, c2, c3 = cubic
        direct = np.array([[g0, v0, c2, c3], [v0, 2 * c2, 3 * c3, 0.0], [2 * c2, 6 * c3, 0.0, 0.0]])
        x = np.concatenate([eta0, eta_dot0])
        y0 = np.concatenate([direct[:, 0], eta0, eta_dot0])
        self._set(plan, plan.residues(x), plan.lam, x, np.zeros(plan.rows), y0, follower._input,
                  direct[2, :2].copy(), [0, 1, 2], direct)
        self.n_modes = n


class JointStateFollower:
    """The modes (ω_r, ζ_r, Γ_r) driven by measured flap-angle samples (module docstring).

    ``add(t_ns, gamma, gamma_dot=None)`` → the events it caused (``STARTED``, ``GAP_RESTARTED``,
    ``RESTARTED``); ``state(t_ns)`` → ``timeline.State`` (γ, γ̇, γ̈ of the interpolant, η, η̇) or
    None where not covered; ``start_ns``/``end_ns``: the covered span of the kept history."""

    def __init__(self, omega, zeta, gim, *, max_sample_gap_ns: int = MAX_SAMPLE_GAP_NS,
                 max_intervals: int = MAX_INTERVALS):
        self.modes = WingModes(omega, zeta, gim)
        n = self.n_modes = self.modes.n_modes
        self.max_sample_gap_ns = require_ns("max_sample_gap_ns", max_sample_gap_ns)
        if self.max_sample_gap_ns <= 0:
            raise InputError("max_sample_gap_ns", f"must be > 0, got {max_sample_gap_ns}")
        if isinstance(max_intervals, bool) or not isinstance(max_intervals, (int, np.integer)) or max_intervals < 1:
            raise InputError("max_intervals", f"must be an integer >= 1, got {max_intervals!r}")
        self.max_intervals = int(max_intervals)
        self._plan = free_modes_plan(self.modes.omega, self.modes.zeta)
        self._input = input_response(self._plan, np.concatenate([np.zeros(n), self.modes.gim]))
        self._zeros = np.zeros(n)
        self._intervals: List[_Interval] = []
        self._starts: List[int] = []
        self._run: List[list] = []            # the current run's samples from the next interval's start on
        self._before = None                   # the sample before _run[0] in this run (None: _run[0] starts it)
        self._chain_from_rest = True          # the next interval starts a run (modes at rest)
        self.restarts = 0                     # runs started after a gap or a clock jump back

    @classmethod
    def from_model(cls, model, **kwargs) -> "JointStateFollower":
        return cls(model.omega, model.zeta, model.gim, **kwargs)

    # -- samples ------------------------------------------------------------------------------
    @property
    def start_ns(self) -> Optional[int]:
        """The first covered instant of the kept history (None before the first interval)."""
        return self._starts[0] if self._starts else None

    @property
    def end_ns(self) -> Optional[int]:
        """The last covered instant (the end of the last complete interval)."""
        return self._intervals[-1].t1_ns if self._intervals else None

    @property
    def latest_sample_ns(self) -> Optional[int]:
        if self._run:
            return self._run[-1][0]
        return self.end_ns

    def add(self, t_ns: int, gamma: float, gamma_dot: Optional[float] = None) -> tuple:
        """Take one sample; returns the events (see the module docstring). Bad samples raise
        InputError and leave the follower unchanged."""
        t = require_ns("t_ns", t_ns)
        g = require_finite("gamma", gamma)
        gd = None if gamma_dot is None else require_finite("gamma_dot", gamma_dot)
        last = self.latest_sample_ns
        events = ()
        if last is None:
            events = (STARTED,)
        elif t <= last:
            if t == last:
                raise InputError("t_ns", f"duplicate stamp {t} ns")
            oldest = self._starts[0] if self._starts else self._run[0][0]
            if t >= oldest:
                raise InputError("t_ns", f"{t} ns is older than the newest sample ({last} ns)")
            self._intervals, self._starts = [], []
            self._new_run()
            events = (RESTARTED,)
        elif t - last > self.max_sample_gap_ns:
            self._build(final=True)                      # complete the run with the one-sided rate
            self._new_run()
            events = (GAP_RESTARTED,)
        self._run.append([t, g, gd])
        self._build()
        return events

    def _new_run(self) -> None:
        self._run, self._before, self._chain_from_rest = [], None, True
        self.restarts += 1

    def _rates(self, final: bool) -> None:
        """Fill in the rates the rule allows (module docstring); ``final``: the run ends here."""
        run, m = self._run, len(self._run)
        for k in range(m):
            if run[k][2] is not None:
                continue
            prev = run[k - 1] if k else self._before
            nxt = run[k + 1] if k + 1 < m else None
            if prev is not None and nxt is not None:
                run[k][2] = _rate_central(prev[0] * NS, prev[1], run[k][0] * NS, run[k][1], nxt[0] * NS, nxt[1])
            elif prev is None and m >= 3:                 # the run's first sample
                run[0][2] = _rate_end(*(v for s_ in run[:3] for v in (s_[0] * NS, s_[1])), True)
            elif final and nxt is None and prev is not None:
                pp = run[k - 2] if k >= 2 else (self._before if k == 1 else None)
                if pp is not None:
                    run[k][2] = _rate_end(pp[0] * NS, pp[1], prev[0] * NS, prev[1], run[k][0] * NS, run[k][1], False)
                else:
                    run[k][2] = (run[k][1] - prev[1]) / ((run[k][0] - prev[0]) * NS)
            elif final and prev is None and m == 2:      # a run of two samples: the chord
                run[0][2] = (run[1][1] - run[0][1]) / ((run[1][0] - run[0][0]) * NS)

    def _build(self, final: bool = False) -> None:
        """Complete every interval whose two ends have a rate, chaining the modal state."""
        self._rates(final)
        run, n = self._run, self.n_modes
        while len(run) >= 2 and run[0][2] is not None and run[1][2] is not None:
            (t0, g0, v0), (t1, g1, v1) = run[0], run[1]
            if self._chain_from_rest:
                eta, eta_dot = self._zeros, self._zeros
            else:
                prev = self._intervals[-1]
                y = prev.evaluate_one((t0 - prev.t0_ns) * NS)
                eta, eta_dot = y[3:3 + n].copy(), y[3 + n:].copy()
            self._intervals.append(_Interval(self, t0, t1, hermite(g0, v0, g1, v1, (t1 - t0) * NS), eta, eta_dot))
            self._starts.append(t0)
            if len(self._intervals) > self.max_intervals:
                del self._intervals[0]
                del self._starts[0]
            self._chain_from_rest = False
            self._before = run.pop(0)

    # -- evaluation ---------------------------------------------------------------------------
    def _index(self, t: int) -> int:
        k = bisect.bisect_right(self._starts, t) - 1
        if k < 0 or t > self._intervals[k].t1_ns:
            return -1
        return k

    def covers(self, t_ns: int) -> bool:
        """True if ``t_ns`` lies on a complete interval of the kept history."""
        return self._index(require_ns("t_ns", t_ns)) >= 0

    def rows_at(self, t_ns: int):
        """Rows γ, γ̇, γ̈, η, η̇ (3+2n,) at one Python int ``t_ns``, None if not covered: ``state``'s
        one-instant path without the State (wing_node's per-sample path)."""
        k = self._index(t_ns)
        if k < 0:
            return None
        iv = self._intervals[k]
        return iv.evaluate_one((t_ns - iv.t0_ns) * NS)

    def state(self, t_ns):
        """γ, γ̇, γ̈ (the interpolant), η, η̇ at ``t_ns``: an integer → ``State`` or None if not
        covered; an integer array → ``State`` of arrays, InputError if an instant is not covered."""
        n = self.n_modes
        if isinstance(t_ns, (int, np.integer)) and not isinstance(t_ns, (bool, np.bool_)):
            t = int(t_ns)
            y = self.rows_at(t)
            return None if y is None else State(t, float(y[0]), float(y[1]), float(y[2]), y[3:3 + n], y[3 + n:])
        t = np.asarray(t_ns)
        if t.ndim != 1 or not (np.issubdtype(t.dtype, np.integer) or t.size == 0):
            raise InputError("t_ns", f"expected integer nanoseconds (scalar or 1-D), got {t.dtype} {t.shape}")
        t = t.astype(np.int64)
        y = np.empty((3 + 2 * n, t.size))
        ks = np.array([self._index(int(v)) for v in t], dtype=int)
        if t.size and ks.min() < 0:
            raise InputError("t_ns", f"{int(t[ks < 0][0])} ns is not covered by samples")
        for k in np.unique(ks):
            sel = ks == k
            iv = self._intervals[k]
            y[:, sel] = iv.evaluate((t[sel] - np.int64(iv.t0_ns)) * NS)
        return State(t, y[0], y[1], y[2], y[3:3 + n], y[3 + n:])


