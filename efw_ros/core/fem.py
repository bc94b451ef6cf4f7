"""Plate-bending finite elements of the rectangular wing with its leading-edge rod.

Plate: Bogner–Fox–Schmit (BFS) conforming rectangles — the tensor product of 1-D Hermite cubics,
four DOF per node (w, w_x, w_y, w_xy), Kirchhoff bending with D = E t³ / 12(1 − ν²). On a uniform
rectangular mesh every element has the same matrices, built by Kronecker products of the exact
1-D Hermite matrices (K0 = ∫NNᵀ, K1 = ∫N'N'ᵀ, K2 = ∫N''N''ᵀ, C = ∫N''Nᵀ):

    K_e = D [K2x⊗K0y + K0x⊗K2y + ν (Cx⊗Cyᵀ + Cxᵀ⊗Cy) + 2(1 − ν) K1x⊗K1y],   M_e = ρ t K0x⊗K0y

(translational plate mass only). Rod (leading edge x = 0, along y): Euler–Bernoulli Hermite
beams on the plate's (w, w_y) with EI = E·I_rod and consistent mass ρA, plus St-Venant torsion
GJ on the twist θ = −w_x(0, y), interpolated by Hermite cubics of (w_x, w_xy) — conforming with
the plate — with the torsional rotary inertia ρJ.

Support on the root edge y = 0 (``cfg.support``): nodes with x in ``clamped``: w = w_x = w_y = 0;
nodes with x in ``pinned``: w = 0. Where a whole root element edge has w = 0 (both end nodes
clamped or pinned) the conforming field has w ≡ 0 along it, so w_x = 0 at both ends too; where a
whole root edge is clamped (w_y ≡ 0 along it) w_xy = 0 at both ends. An isolated clamped node (the
default: the leading-edge root point) keeps w_xy free (the rod's twist rate at the root).

Modes: K φ = ω² M φ on the free DOF (``eigenmodes``): dense ``eigh`` for a
small model (≤ 600 free DOF) or many modes, else ``scipy.sparse.linalg.eigsh`` in shift-invert mode
with a Rayleigh–Ritz clean-up; either way ΦᵀMΦ = I to round-off. Sign rule: each mode's largest-|w| nodal
value is positive. Γ_r = φ_rᵀ M r (Eq. 16) with r the rigid rotation about the root axis
(w = y, w_y = 1, restricted to the free DOF), so that Σ_all r Γ_r² = rᵀ M r = I_xx exactly.
The hinge-load constants (``hinge_constants``: ∫y dm, ∫xy dm, ∫φ_r dm, φ_rᵀMs) use the rigid
fields on all DOF (``rigid_fields``), as the whole wing rotates (docs/dynamics.md §12).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import InputError
from .modal_model import ModalModel
from .wing_config import WingConfig, validate

W, WX, WY, WXY = range(4)
DOF_PER_NODE = 4


def hermite_matrices(h: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact 1-D Hermite-cubic matrices on an element of length h, DOF (v0, v0', v1, v1'):
    K0 = ∫NNᵀ dx, K1 = ∫N'N'ᵀ dx, K2 = ∫N''N''ᵀ dx, C[a, c] = ∫N_a'' N_c dx (5-point Gauss, exact)."""
    g, wts = np.polynomial.legendre.leggauss(5)
    xi = 0.5 * (g + 1.0)
    wts = 0.5 * wts * h
    n = np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)])
    d1 = np.array([-6 * xi + 6 * xi**2, h * (1 - 4 * xi + 3 * xi**2), 6 * xi - 6 * xi**2, h * (-2 * xi + 3 * xi**2)]) / h
    d2 = np.array([-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (-2 + 6 * xi)]) / h**2
    k0 = (n * wts) @ n.T
    k1 = (d1 * wts) @ d1.T
    k2 = (d2 * wts) @ d2.T
    c = (d2 * wts) @ n.T
    return k0, k1, k2, c


def bfs_element(hx: float, hy: float, bending_stiffness: float, nu: float, mass_per_area: float):
    """BFS element stiffness and mass (16×16), local order l = 4a + b with a the x-Hermite DOF
    (value/slope at x0, value/slope at x1) and b the y-Hermite DOF."""
    k0x, k1x, k2x, cx = hermite_matrices(hx)
    k0y, k1y, k2y, cy = hermite_matrices(hy)
    ke = bending_stiffness * (np.kron(k2x, k0y) + np.kron(k0x, k2y) + nu * (np.kron(cx, cy.T) + np.kron(cx.T, cy))
                              + 2.0 * (1.0 - nu) * np.kron(k1x, k1y))
    me = mass_per_area * np.kron(k0x, k0y)
    return ke, me


def grid_nodes(chord: float, span: float, n_chord: int, n_span: int) -> np.ndarray:
    """Node coordinates (x aft, y span) in the order k = j·(n_chord+1) + i."""
    x = np.linspace(0.0, chord, n_chord + 1)
    y = np.linspace(0.0, span, n_span + 1)
    xx, yy = np.meshgrid(x, y)
    return np.column_stack([xx.ravel(), yy.ravel()])


def grid_elements(n_chord: int, n_span: int) -> np.ndarray:
    """Quad connectivity (counter-clockwise seen from +z): (i, j), (i+1, j), (i+1, j+1), (i, j+1)."""
    i, j = np.meshgrid(np.arange(n_chord), np.arange(n_span))
    k = (j * (n_chord + 1) + i).ravel()
    return np.column_stack([k, k + 1, k + n_chord + 2, k + n_chord + 1]).astype(np.int64)


def plate_matrices(chord: float, span: float, n_chord: int, n_span: int, bending_stiffness: float,
                   nu: float, mass_per_area: float):
    """Global BFS stiffness and mass (CSR, 4 DOF per node, DOF index 4k + {w, w_x, w_y, w_xy})."""
    hx, hy = chord / n_chord, span / n_span
    ke, me = bfs_element(hx, hy, bending_stiffness, nu, mass_per_area)
    a = np.repeat(np.arange(4), 4)
    b = np.tile(np.arange(4), 4)
    i, j = np.meshgrid(np.arange(n_chord), np.arange(n_span))
    i, j = i.ravel(), j.ravel()
    node = (j[:, None] + b[None, :] // 2) * (n_chord + 1) + i[:, None] + a[None, :] // 2
    dofs = DOF_PER_NODE * node + (a % 2)[None, :] + 2 * (b % 2)[None, :]
    rows = np.repeat(dofs, 16, axis=1).ravel()
    cols = np.tile(dofs, (1, 16)).ravel()
    n = DOF_PER_NODE * (n_chord + 1) * (n_span + 1)
    k = sp.csr_matrix((np.tile(ke.ravel(), len(i)), (rows, cols)), shape=(n, n))
    m = sp.csr_matrix((np.tile(me.ravel(), len(i)), (rows, cols)), shape=(n, n))
    return k, m


def rod_matrices(span: float, n_chord: int, n_span: int, ei: float, gj: float, mass_per_length: float,
                 polar_inertia_per_length: float, n_dof: int):
    """Leading-edge rod on the nodes i = 0: Euler–Bernoulli bending on (w, w_y), St-Venant
    torsion on the twist θ = −w_x (Hermite in (w_x, w_xy)), consistent mass ρA and ρJ."""
    h = span / n_span
    k0, k1, k2, _ = hermite_matrices(h)
    rows, cols, kv, mv = [], [], [], []
    for j in range(n_span):
        n0, n1 = j * (n_chord + 1), (j + 1) * (n_chord + 1)
        bend = [4 * n0 + W, 4 * n0 + WY, 4 * n1 + W, 4 * n1 + WY]
        tors = [4 * n0 + WX, 4 * n0 + WXY, 4 * n1 + WX, 4 * n1 + WXY]
        for d, ke, me in ((bend, ei * k2, mass_per_length * k0), (tors, gj * k1, polar_inertia_per_length * k0)):
            rows.extend(np.repeat(d, 4))
            cols.extend(np.tile(d, 4))
            kv.extend(ke.ravel())
            mv.extend(me.ravel())
    k = sp.csr_matrix((kv, (rows, cols)), shape=(n_dof, n_dof))
    m = sp.csr_matrix((mv, (rows, cols)), shape=(n_dof, n_dof))
    return k, m


class MeshDependentSupportWarning(UserWarning):
    """The support makes the result depend on the mesh (a point clamp of the bare plate)."""


def root_constraints(cfg: WingConfig, nodes_x: np.ndarray) -> np.ndarray:
    """Fixed DOF indices on the root edge (nodes 0..n_chord) from cfg.support (module docstring)."""
    chord = cfg.plate.chord
    tol = 1e-9 * chord
    (ca, cb), (pa, pb) = cfg.support.clamped, cfg.support.pinned
    clamped = (nodes_x >= ca - tol) & (nodes_x <= cb + tol)
    pinned = (nodes_x >= pa - tol) & (nodes_x <= pb + tol)
    if not clamped.any():
        raise InputError("support.clamped", f"interval [{ca}, {cb}] contains no root node "
                         f"(x = {np.round(nodes_x, 6).tolist()}): the wing would rotate freely about the root")
    if cfg.rod is None and clamped.sum() == 1:
        warnings.warn("support.clamped: without a leading-edge rod a single clamped node is a point clamp of a "
                      "Kirchhoff plate, whose stiffness depends on the mesh; clamp an interval of the root instead",
                      MeshDependentSupportWarning, stacklevel=3)
    w_zero = clamped | pinned
    fixed = set()
    for i in np.flatnonzero(w_zero):
        fixed.add(4 * i + W)
    for i in np.flatnonzero(clamped):
        fixed.update((4 * i + WX, 4 * i + WY))
    for i in range(len(nodes_x) - 1):
        if w_zero[i] and w_zero[i + 1]:
            fixed.update((4 * i + WX, 4 * (i + 1) + WX))
        if clamped[i] and clamped[i + 1]:
            fixed.update((4 * i + WXY, 4 * (i + 1) + WXY))
    return np.array(sorted(fixed), dtype=np.int64)


def rigid_fields(nodes: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rigid-body fields on all DOF (index 4k + {w, w_x, w_y, w_xy}) of the mesh ``nodes``:
    e = translation along +z (w = 1), r = rotation about the hinge (x) axis (w = y, w_y = 1),
    s = rotation about +y (w = −x, w_x = −1: the rod's twist θ = −w_x = 1)."""
    n = DOF_PER_NODE * len(nodes)
    e, r, s = np.zeros(n), np.zeros(n), np.zeros(n)
    e[W::4] = 1.0
    r[W::4] = nodes[:, 1]
    r[WY::4] = 1.0
    s[W::4] = -nodes[:, 0]
    s[WX::4] = -1.0
    return e, r, s


@dataclass(frozen=True, eq=False)
class FEModel:
    """Assembled wing model. ``K``, ``M``: sparse on the free DOF; ``K_full``, ``M_full``: all DOF
    (index 4k + {w, w_x, w_y, w_xy} for node k); ``free``/``fixed``: DOF indices."""

    K: sp.csr_matrix
    M: sp.csr_matrix
    K_full: sp.csr_matrix
    M_full: sp.csr_matrix
    nodes: np.ndarray
    elements: np.ndarray
    grid: Tuple[int, int]
    free: np.ndarray
    fixed: np.ndarray
    rigid_rotation: np.ndarray     # r on the free DOF: w = y, w_y = 1
    plate_mass: float
    rod_mass: float
    total_mass: float               # translational mass of the full model, eᵀ M_full e (w = 1)
    inertia_hinge: float            # rᵀ M r on the free DOF = Σ_all Γ_r²
    inertia_hinge_physical: float   # ∫y² dm: rᵀ M_full r with the full rigid field
    input_digest: str

    @property
    def n_free(self) -> int:
        return int(self.free.shape[0])

    def w_rows(self) -> np.ndarray:
        """Positions in the free-DOF vector of each node's w (−1 where w is fixed)."""
        pos = -np.ones(DOF_PER_NODE * len(self.nodes), dtype=np.int64)
        pos[self.free] = np.arange(self.n_free)
        return pos[DOF_PER_NODE * np.arange(len(self.nodes)) + W]


def assemble(cfg: WingConfig) -> FEModel:
    """Assemble the plate + rod model of ``cfg`` (module docstring)."""
    if not isinstance(cfg, WingConfig):
        raise InputError("wing", f"expected a WingConfig, got {type(cfg).__name__}")
    validate(cfg)
    p, mat = cfg.plate, cfg.material
    nc, ns = cfg.mesh.chord_elements, cfg.mesh.span_elements
    nu = mat.poisson_ratio
    d = mat.youngs_modulus * p.thickness**3 / (12.0 * (1.0 - nu**2))
    rho_t = mat.density * p.thickness
    nodes = grid_nodes(p.chord, p.span, nc, ns)
    k_full, m_full = plate_matrices(p.chord, p.span, nc, ns, d, nu, rho_t)
    n_dof = k_full.shape[0]
    plate_mass = rho_t * p.chord * p.span
    rod_mass = 0.0
    if cfg.rod is not None:
        rod = cfg.rod
        kr, mr = rod_matrices(p.span, nc, ns, mat.youngs_modulus * rod.second_moment,
                              mat.shear_modulus * rod.polar_moment, mat.density * rod.area,
                              mat.density * rod.polar_moment, n_dof)
        k_full, m_full = (k_full + kr).tocsr(), (m_full + mr).tocsr()
        rod_mass = mat.density * rod.area * p.span
    fixed = root_constraints(cfg, nodes[: nc + 1, 0])
    free = np.setdiff1d(np.arange(n_dof), fixed)
    e_full, r_full, _ = rigid_fields(nodes)
    k = k_full[free][:, free].tocsr()
    m = m_full[free][:, free].tocsr()
    r = r_full[free]
    return FEModel(K=k, M=m, K_full=k_full, M_full=m_full, nodes=nodes, elements=grid_elements(nc, ns),
                   grid=(ns, nc), free=free, fixed=fixed, rigid_rotation=r, plate_mass=plate_mass,
                   rod_mass=rod_mass, total_mass=float(e_full @ (m_full @ e_full)),
                   inertia_hinge=float(r @ (m @ r)), inertia_hinge_physical=float(r_full @ (m_full @ r_full)),
                   input_digest=cfg.digest())


def eigenmodes(k: sp.spmatrix, m: sp.spmatrix, n_modes: int, field: str = "n_modes"):
    """Lowest ``n_modes`` eigenpairs of K φ = λ M φ with ΦᵀMΦ = I (to round-off).
    Sparse shift-invert (sigma = 0) for few modes of a large model, dense ``eigh`` otherwise."""
    n = k.shape[0]
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise InputError(field, f"must be an integer >= 1, got {n_modes!r}")
    if n_modes > n:
        raise InputError(field, f"{n_modes} modes asked but the model has only {n} free DOF")
    if n <= 600 or n_modes > n // 4:
        if n_modes <= n // 2:
            # the inverted pencil M ψ = μ K ψ, μ = 1/λ: its largest eigenvalues (the lowest modes)
            # come out to full precision (the forward pencil loses ~7 digits to cond(M))
            mu, psi = scipy.linalg.eigh(m.toarray(), k.toarray(), subset_by_index=(n - n_modes, n - 1))
            lam, phi = 1.0 / mu, psi / np.sqrt(mu)[None, :]
        else:
            lam, phi = scipy.linalg.eigh(k.toarray(), m.toarray(), subset_by_index=(0, n_modes - 1))
    else:
        sigma = 0.0  # K is positive definite on the free DOF of a supported wing
        lam, phi = spla.eigsh(k.tocsc(), k=n_modes, M=m.tocsc(), sigma=sigma, which="LM")
        # Rayleigh–Ritz in the computed subspace: exact M-orthonormality and sorted pairs.
        kr = phi.T @ (k @ phi)
        mr = phi.T @ (m @ phi)
        lam, c = scipy.linalg.eigh(0.5 * (kr + kr.T), 0.5 * (mr + mr.T))
        phi = phi @ c
    order = np.argsort(lam)
    return lam[order], phi[:, order]


def compute_modes(fe: FEModel, n_modes: int, field: str = "n_modes"):
    """(λ, Φ, shapes, Γ) of the lowest modes: Φ on the free DOF, mass-normalised, signed so that each
    mode's largest-|w| node is positive; shapes = w at every node (0 where fixed); Γ = ΦᵀMr."""
    lam, phi = eigenmodes(fe.K, fe.M, n_modes, field)
    if np.any(lam <= 0):
        raise InputError("support", "the supported wing has a zero-frequency (rigid) mode")
    n = lam.shape[0]
    wpos = fe.w_rows()
    shapes = np.zeros((n, len(fe.nodes)))
    has_w = wpos >= 0
    shapes[:, has_w] = phi[wpos[has_w], :].T
    big = np.argmax(np.abs(shapes), axis=1)
    sign = np.sign(shapes[np.arange(n), big])
    sign[sign == 0] = 1.0
    shapes *= sign[:, None]
    phi = phi * sign[None, :]
    gim = phi.T @ (fe.M @ fe.rigid_rotation)
    return lam, phi, shapes, gim


def hinge_constants(fe: FEModel, phi: np.ndarray) -> dict:
    """The hinge-load constants of ``ModalModel`` (docs/dynamics.md §12) from the consistent mass
    matrix on all DOF (the whole wing, clamped DOF included, moves with the rigid rotation):
    static_moment S_y = eᵀMr = ∫y dm, product_xy P_xy = −sᵀMr = ∫xy dm, and per mode
    (``phi``: free-DOF modes) participation_z p_r = φ_rᵀMe = ∫φ_r dm and participation_ry
    c_r = φ_rᵀMs (= −∫xφ_r dm + the rod's ρJ∫θ_r dy)."""
    e, r, s = rigid_fields(fe.nodes)
    me, mr, ms = fe.M_full @ e, fe.M_full @ r, fe.M_full @ s
    return dict(static_moment=float(e @ mr), product_xy=float(-(s @ mr)),
                participation_z=phi.T @ me[fe.free], participation_ry=phi.T @ ms[fe.free])


def solve_modes(cfg: WingConfig, n_modes: Optional[int] = None, fe: Optional[FEModel] = None) -> ModalModel:
    """Natural modes of the wing: ω_r, mass-normalised w shapes at the nodes, Γ_r = φ_rᵀ M r
    (Eq. 16), ζ_r from cfg.modes, and the hinge-load constants (``hinge_constants``).
    ``n_modes`` defaults to cfg.modes.count."""
    fe = assemble(cfg) if fe is None else fe
    n = cfg.modes.count if n_modes is None else n_modes
    lam, phi, shapes, gim = compute_modes(fe, n, "modes.count" if n_modes is None else "n_modes")
    zeta = np.array(cfg.modes.damping_per_mode(n), dtype=float)
    if zeta.shape[0] != n:
        raise InputError("modes.damping", f"{len(cfg.modes.damping)} values for {n} modes")
    return ModalModel(omega=np.sqrt(lam), gim=gim, zeta=zeta, nodes=fe.nodes, elements=fe.elements,
                      shapes=shapes, total_mass=fe.total_mass, inertia_hinge=fe.inertia_hinge,
                      source="fem", input_digest=fe.input_digest, grid=fe.grid, **hinge_constants(fe, phi))
