"""CalculiX (ccx 2.20) for the wing: a *FREQUENCY deck of the plate + rod model, running ccx, and
reading a *FREQUENCY result (.dat + .frd) into a ModalModel.

Deck (``write_frequency_deck``), in the wing frame of docs/architecture.md (CalculiX x, y, z = our
x aft, y span, z up):

- plate: S8R shells (8-node quads). Their corner nodes are our FE nodes: CalculiX node id k + 1 is
  our node k = j·(n_chord+1) + i; the mid-side nodes are numbered after them. E, ν = E/2G − 1, ρ.
- rod: B32R beams on the leading-edge nodes, ``*BEAM SECTION, SECTION=PIPE`` (wall = radius for a
  solid rod; SECTION=CIRC under-counts the mass). Rod material with ν = 0 through
  ``*ELASTIC, TYPE=ENGINEERING CONSTANTS`` (E, G): CalculiX joins the shared beam/shell nodes with
  rigid knots, which with ν ≠ 0 lock the beam's cross-section and stiffen it (~1.5×); with ν = 0 the
  rod is the Euler–Bernoulli/Timoshenko beam of the FE model.
- support on the root edge y = 0 (corner and mid-side nodes): ``support.clamped`` all DOF 1–6,
  ``support.pinned`` translations 1–3 (rotations free).
- ``*FREQUENCY`` with a margin of extra eigenpairs, because CalculiX also finds in-plane modes
  (the paper's 6th mode); the reader skips them.

Result (``read_frequency_result``): frequencies and X-ROTATION participation factors from the
.dat (φ_rᵀ M r for the rigid rotation about the x axis through the origin, u_z = y: this is Γ_r of
Eq. 16 with our sign), mass-normalised mode shapes u_z from the .frd.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .errors import InputError
from .modal_model import ModalModel
from .wing_config import WingConfig


def eigenpairs_requested(n_modes: int) -> int:
    """Eigenpairs a deck asks of *FREQUENCY to find ``n_modes`` out-of-plane modes: a margin of
    max(5, n/2) for the in-plane modes in between."""
    return int(n_modes) + max(5, int(n_modes) // 2)


class CalculixError(OSError):
    """ccx is missing, failed or timed out (the message says which and where its log is)."""


# ----------------------------------------------------------------------------------------------
# Deck
# ----------------------------------------------------------------------------------------------

def _fmt(v: float) -> str:
    return f"{float(v):.12g}"


def _lines(values, per_line: int = 16) -> List[str]:
    values = list(values)
    return [", ".join(str(v) for v in values[i:i + per_line]) for i in range(0, len(values), per_line)]


def mesh_node_ids(cfg: WingConfig) -> Tuple[Dict[Tuple[int, int], int], int]:
    """CalculiX node ids of the S8R mesh on the half-step lattice (I, J), I = 0..2·n_chord,
    J = 0..2·n_span (no element centres). Corner (2i, 2j) has id k + 1 with our node
    k = j·(n_chord+1) + i; mid-side nodes follow. Returns (ids, number of corner nodes)."""
    nc, ns = cfg.mesh.chord_elements, cfg.mesh.span_elements
    ids: Dict[Tuple[int, int], int] = {}
    for J in range(0, 2 * ns + 1, 2):
        for I in range(0, 2 * nc + 1, 2):
            ids[(I, J)] = (J // 2) * (nc + 1) + I // 2 + 1
    n_corner = len(ids)
    nid = n_corner
    for J in range(2 * ns + 1):
        for I in range(2 * nc + 1):
            if I % 2 == 0 and J % 2 == 0 or I % 2 == 1 and J % 2 == 1:
                continue
            nid += 1
            ids[(I, J)] = nid
    return ids, n_corner


def write_frequency_deck(cfg: WingConfig, path, n_modes: Optional[int] = None) -> Path:
    """Write the wing (plate S8R + rod B32R, support of ``cfg.support``) as a CalculiX *FREQUENCY
    deck at ``path`` (``.inp`` appended if missing). ``n_modes`` out-of-plane modes are wanted
    (default ``cfg.modes.count``); *FREQUENCY asks for a margin more. Returns the deck path."""
    if n_modes is None:
        n_modes = cfg.modes.count
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise InputError("n_modes", f"must be an integer >= 1, got {n_modes!r}")
    p = Path(path)
    if p.suffix != ".inp":
        p = p.with_name(p.name + ".inp")
    if not re.fullmatch(r"[A-Za-z0-9_.+-]+", p.stem):
        raise InputError("deck_path", f"job name {p.stem!r}: use letters, digits, '_', '.', '+', '-' only")
    nc, ns = cfg.mesh.chord_elements, cfg.mesh.span_elements
    chord, span, t = cfg.plate.chord, cfg.plate.span, cfg.plate.thickness
    E, G, rho = cfg.material.youngs_modulus, cfg.material.shear_modulus, cfg.material.density
    nu = cfg.material.poisson_ratio
    ids, _ = mesh_node_ids(cfg)

    out = ["*HEADING", f"efw_ros wing {ns}x{nc} (span x chord elements), config digest {cfg.digest()}",
           "** Written by efw_ros.core.calculix.write_frequency_deck. Frame: x aft from the leading edge,",
           "** y along the span from the root, z up. Node id k+1 = our FE node k = j*(n_chord+1)+i.",
           "*NODE, NSET=NALL"]
    for (I, J), n in sorted(ids.items(), key=lambda kv: kv[1]):
        out.append(f"{n}, {_fmt(I * chord / (2 * nc))}, {_fmt(J * span / (2 * ns))}, 0")
    out.append("*ELEMENT, TYPE=S8R, ELSET=PLATE")
    e = 0
    for j in range(ns):
        for i in range(nc):
            I, J = 2 * i, 2 * j
            nn = (ids[(I, J)], ids[(I + 2, J)], ids[(I + 2, J + 2)], ids[(I, J + 2)],
                  ids[(I + 1, J)], ids[(I + 2, J + 1)], ids[(I + 1, J + 2)], ids[(I, J + 1)])
            e += 1
            out.append(f"{e}, " + ", ".join(map(str, nn)))
    out += ["*MATERIAL, NAME=WING", "*ELASTIC", f"{_fmt(E)}, {_fmt(nu)}", "*DENSITY", _fmt(rho),
            "*SHELL SECTION, ELSET=PLATE, MATERIAL=WING", _fmt(t)]
    elsets = ["PLATE"]
    if cfg.rod is not None:
        out.append("*ELEMENT, TYPE=B32R, ELSET=ROD")
        for j in range(ns):
            e += 1
            out.append(f"{e}, {ids[(0, 2 * j)]}, {ids[(0, 2 * j + 1)]}, {ids[(0, 2 * j + 2)]}")
        wall = cfg.rod.radius if cfg.rod.wall_thickness is None else cfg.rod.wall_thickness
        out += ["** rod: nu = 0 (E, G engineering constants) so the shell/beam knots do not stiffen it",
                "*MATERIAL, NAME=ROD", "*ELASTIC, TYPE=ENGINEERING CONSTANTS",
                f"{_fmt(E)}, {_fmt(E)}, {_fmt(E)}, 0, 0, 0, {_fmt(G)}, {_fmt(G)}", _fmt(G),
                "*DENSITY", _fmt(rho),
                "*BEAM SECTION, ELSET=ROD, MATERIAL=ROD, SECTION=PIPE",
                f"{_fmt(cfg.rod.radius)}, {_fmt(wall)}", "1, 0, 0"]
        elsets.append("ROD")
    out += ["*ELSET, ELSET=EALL"] + _lines(elsets)

    tol = 1e-9 * chord
    root = sorted((I * chord / (2 * nc), ids[(I, 0)]) for I in range(2 * nc + 1))
    (ca, cb), (pa, pb) = cfg.support.clamped, cfg.support.pinned
    clamped = [n for x, n in root if ca - tol <= x <= cb + tol]
    pinned = [n for x, n in root if pa - tol <= x <= pb + tol and n not in clamped]
    if not clamped and not pinned:
        raise InputError("support", "no root node lies in the clamped or pinned interval")
    bc = ["*BOUNDARY"]
    if clamped:
        out += ["*NSET, NSET=CLAMPED"] + _lines(clamped)
        bc.append("CLAMPED, 1, 6")
    if pinned:
        out += ["*NSET, NSET=PINNED"] + _lines(pinned)
        bc.append("PINNED, 1, 3")
    out += bc
    out += ["*STEP", "*FREQUENCY", str(eigenpairs_requested(n_modes)),
            "*NODE FILE, OUTPUT=2D", "U",
            "*EL PRINT, ELSET=EALL, TOTALS=ONLY", "EMAS",
            "*END STEP"]
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(out) + "\n")
    return p


# ----------------------------------------------------------------------------------------------
# Running ccx
# ----------------------------------------------------------------------------------------------

def run_ccx(deck_path, timeout: float = 900.0, ccx: Optional[str] = None) -> Path:
    """Run ``ccx -i <job>`` in the deck's directory (OMP_NUM_THREADS=1) and return the .dat path.
    ccx's output goes to ``<job>.ccx.log``. Raises CalculixError if ccx is missing, fails, prints
    an *ERROR or exceeds ``timeout`` seconds."""
    deck = Path(deck_path)
    if deck.suffix != ".inp":
        deck = deck.with_name(deck.name + ".inp")
    if not deck.is_file():
        raise InputError("deck_path", f"no such CalculiX deck: {deck}")
    exe = ccx or os.environ.get("EFW_CCX") or shutil.which("ccx")
    if not exe or not Path(exe).exists() and not shutil.which(exe):
        raise CalculixError("CalculiX 'ccx' not found on PATH (install calculix-ccx or set EFW_CCX)")
    job = deck.stem
    work = deck.parent.resolve()
    log = work / f"{job}.ccx.log"
    dat = work / f"{job}.dat"
    for suffix in (".dat", ".frd"):
        (work / f"{job}{suffix}").unlink(missing_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_EQUATION_SOLVER="1")
    with open(log, "w") as fh:
        try:
            proc = subprocess.run([exe, "-i", job], cwd=work, stdout=fh, stderr=subprocess.STDOUT,
                                  env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise CalculixError(f"ccx timed out after {timeout:g} s on {deck} (log: {log})") from None
        except OSError as exc:
            raise CalculixError(f"cannot run {exe}: {exc}") from None
    text = log.read_text(errors="replace")
    err = next((ln.strip() for ln in text.splitlines() if "*ERROR" in ln), None)
    if proc.returncode != 0 or err or not dat.is_file():
        why = err or (f"exit status {proc.returncode}" if proc.returncode else f"no {dat.name} written")
        raise CalculixError(f"ccx failed on {deck}: {why} (log: {log})")
    return dat


# ----------------------------------------------------------------------------------------------
# Reading a *FREQUENCY result
# ----------------------------------------------------------------------------------------------

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"


def _floats(line: str) -> List[float]:
    return [float(t.replace("D", "E").replace("d", "e")) for t in re.findall(_NUM, line)]


def _read_dat(path: Path) -> dict:
    """Eigenvalue table, X-ROTATION participation factors and the total mass from a .dat."""
    lines = path.read_text(errors="replace").splitlines()
    starts = [i for i, ln in enumerate(lines) if "E I G E N V A L U E   O U T P U T" in ln]
    if not starts:
        raise InputError("eigenvalue output", f"{path} holds no *FREQUENCY eigenvalue output")
    if len(starts) > 1:
        raise InputError("eigenvalue output", f"{path} holds {len(starts)} frequency steps; one is supported")

    def table(start: int, ncols: int, name: str) -> Tuple[np.ndarray, int]:
        rows, i, seen = [], start, False
        while i < len(lines):
            ln = lines[i]
            s = ln.split()
            if s and re.fullmatch(r"\d+", s[0]):
                v = _floats(ln)
                if len(v) != ncols + 1:
                    raise InputError(name, f"{path} line {i + 1}: expected {ncols + 1} numbers, got {ln.strip()!r}")
                rows.append(v)
                seen = True
            elif seen and (not s or not re.fullmatch(r"\d+", s[0])):
                break
            i += 1
        if not rows:
            raise InputError(name, f"{path}: empty table")
        a = np.array(rows)
        if not np.array_equal(a[:, 0], np.arange(1, len(rows) + 1)):
            raise InputError(name, f"{path}: mode numbers are not 1..{len(rows)}")
        return a[:, 1:], i

    eig, end = table(starts[0] + 1, 4, "eigenvalue output")
    pf_start = next((i for i in range(end, len(lines)) if "P A R T I C I P A T I O N   F A C T O R S" in lines[i]), None)
    if pf_start is None:
        raise InputError("participation factors", f"{path} holds no participation factors")
    hdr = next((i for i in range(pf_start, len(lines)) if "X-ROTATION" in lines[i]), None)
    if hdr is None:
        raise InputError("participation factors", f"{path}: no X-ROTATION column")
    pf, end = table(hdr + 1, 6, "participation factors")
    if pf.shape[0] != eig.shape[0]:
        raise InputError("participation factors", f"{path}: {pf.shape[0]} rows for {eig.shape[0]} modes")
    out = dict(eigenvalue=eig[:, 0], omega=eig[:, 1], freq_hz=eig[:, 2], gim=pf[:, 3],
               total_mass=math.nan, inertia_hinge=math.nan)
    # Total mass: *EL PRINT EMAS of the set EALL (our decks), else the total effective mass (which
    # omits the mass on constrained DOFs).
    for i, ln in enumerate(lines):
        m = re.search(r"total mass for set (\S+)", ln)
        if m and m.group(1).upper() == "EALL":
            mass = _floats(lines[i + 2]) if i + 2 < len(lines) else []
            j = next((k for k in range(i, min(i + 8, len(lines))) if "total mass moment of inertia (" in lines[k]), None)
            mom = _floats(lines[j + 2]) if j is not None and j + 2 < len(lines) else []
            if len(mass) == 1 and len(mom) == 6:
                out["total_mass"], out["inertia_hinge"] = mass[0], mom[1]   # yy = ∫y² dm
            break
    if math.isnan(out["total_mass"]):
        k = next((i for i, ln in enumerate(lines) if "T O T A L   E F F E C T I V E   M A S S" in ln), None)
        if k is not None:
            for ln in lines[k + 1:k + 8]:
                v = _floats(ln)
                if len(v) == 6:
                    out["total_mass"], out["inertia_hinge"] = v[2], v[3]
                    break
    return out


def _read_frd(path: Path) -> dict:
    """Node coordinates, quad elements and the DISP blocks (mode shapes) of an ASCII .frd."""
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise InputError("frd", f"cannot read {path}: {exc}") from None
    nodes_id, nodes_xyz, quads, disps = [], [], [], []
    i, n = 0, len(lines)

    def fmt_of(ln: str) -> int:
        tok = ln.split()
        f = int(tok[-1]) if tok and tok[-1].isdigit() else 0
        if f not in (0, 1):
            raise InputError("frd", f"{path}: binary .frd output is not supported (write ASCII)")
        return f

    def split(ln: str, f: int) -> Tuple[int, List[float]]:
        w = 5 if f == 0 else 10
        nid = int(ln[3:3 + w])
        body = ln[3 + w:]
        vals = [float(body[k:k + 12]) for k in range(0, len(body.rstrip()), 12)]
        return nid, vals

    try:
        while i < n:
            ln = lines[i]
            if ln.startswith("    2C"):
                f = fmt_of(ln)
                i += 1
                while i < n and not lines[i].startswith(" -3"):
                    nid, v = split(lines[i], f)
                    nodes_id.append(nid)
                    nodes_xyz.append(v[:3])
                    i += 1
            elif ln.startswith("    3C"):
                f = fmt_of(ln)
                i += 1
                while i < n and not lines[i].startswith(" -3"):
                    head = lines[i].split()
                    etype = int(head[2])
                    conn: List[int] = []
                    i += 1
                    while i < n and lines[i].startswith(" -2"):
                        conn += [int(t) for t in lines[i][3:].split()]
                        i += 1
                    if etype in (9, 10):          # qu4 / qu8 shells: the 4 corners
                        quads.append(conn[:4])
            elif ln.startswith("  100C"):
                f = fmt_of(ln)
                j = i + 1
                name = lines[j].split()[1] if j < n and lines[j].startswith(" -4") else ""
                while j < n and not lines[j].startswith(" -1"):
                    j += 1
                if name == "DISP":
                    ids, vals = [], []
                    while j < n and lines[j].startswith(" -1"):
                        nid, v = split(lines[j], f)
                        ids.append(nid)
                        vals.append(v[:3])
                        j += 1
                    disps.append((np.array(ids), np.array(vals)))
                else:
                    while j < n and not lines[j].startswith(" -3"):
                        j += 1
                i = j
            i += 1
    except (ValueError, IndexError) as exc:
        raise InputError("frd", f"{path} line {i + 1}: malformed ({exc})") from None
    if not nodes_id:
        raise InputError("frd", f"{path} holds no node block")
    if not disps:
        raise InputError("frd", f"{path} holds no DISP results (write *NODE FILE with U)")
    return dict(ids=np.array(nodes_id), xyz=np.array(nodes_xyz, dtype=float), quads=quads, disps=disps)


def _detect_grid(ids: np.ndarray, xyz: np.ndarray) -> Optional[Tuple[int, int, np.ndarray]]:
    """If the file's nodes 1..(nc+1)(ns+1) are the corners of a regular nc × ns grid in our node
    order (as written by write_frequency_deck, or a 4-node mesh numbered the same way), return
    (n_span, n_chord, positions of those nodes in the file's node list); else None."""
    if xyz.shape[0] < 4 or np.ptp(xyz[:, 2]) > 1e-9 * max(np.ptp(xyz[:, 0]), np.ptp(xyz[:, 1]), 1e-30):
        return None
    scale = max(np.ptp(xyz[:, 0]), np.ptp(xyz[:, 1]))
    tol = 1e-7 * scale
    xs = np.unique(np.round(xyz[:, 0] / tol)) * tol
    ys = np.unique(np.round(xyz[:, 1] / tol)) * tol
    pos = {int(k): p for p, k in enumerate(ids)}
    for step in (2, 1):
        if (len(xs) - 1) % step or (len(ys) - 1) % step or len(xs) < step + 1 or len(ys) < step + 1:
            continue
        xc, yc = xs[::step], ys[::step]
        nc, ns = len(xc) - 1, len(yc) - 1
        n_corner = (nc + 1) * (ns + 1)
        if step == 1 and n_corner != len(ids):
            continue
        if step == 2 and len(ids) != n_corner + nc * (ns + 1) + ns * (nc + 1):
            continue
        try:
            where = np.array([pos[k + 1] for k in range(n_corner)])
        except KeyError:
            continue
        gx, gy = np.meshgrid(xc, yc)   # row j (span), column i (chord): k = j*(nc+1) + i
        if (np.allclose(xyz[where, 0], gx.ravel(), atol=10 * tol)
                and np.allclose(xyz[where, 1], gy.ravel(), atol=10 * tol)):
            return ns, nc, where
    return None


def read_frequency_result(path, *, out_of_plane_only: bool = True, damping=0.0,
                          min_out_of_plane_share: float = 0.5) -> ModalModel:
    """A ModalModel from a CalculiX *FREQUENCY result: ``path`` is the .dat or the .frd, the other
    file lies beside it (same job name).

    ω_r from the .dat eigenvalue table; Γ_r = the X-ROTATION participation factor (φ_rᵀ M r for the
    rigid rotation about the x axis through the origin, u_z = y; the model's x must be the hinge
    axis and z our +z); φ_r = u_z of the mass-normalised eigenvectors from the .frd. For a mesh
    written by ``write_frequency_deck`` (or numbered the same way) the nodes are our FE nodes in our
    order and ``grid`` is set; for any other model all .frd nodes are kept in file order, grid None.
    With ``out_of_plane_only`` the modes whose share Σu_z²/Σ|u|² is below
    ``min_out_of_plane_share`` (in-plane modes) are dropped. ``damping``: ζ_r (CalculiX has none).
    total_mass and inertia_hinge (∫y² dm) come from *EL PRINT EMAS of the set EALL when present,
    else from the total effective mass."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".dat", ".frd"):
        raise InputError("calculix_result", f"expected a .dat or .frd file, got {p}")
    dat, frd = p.with_suffix(".dat"), p.with_suffix(".frd")
    for f in (dat, frd):
        if not f.is_file():
            raise InputError("calculix_result", f"missing {f} (a *FREQUENCY result needs both .dat and .frd)")
    d = _read_dat(dat)
    r = _read_frd(frd)
    nmodes = d["omega"].shape[0]
    if len(r["disps"]) != nmodes:
        raise InputError("frd", f"{frd} holds {len(r['disps'])} DISP blocks for {nmodes} eigenvalues in {dat}")
    if not np.all(d["eigenvalue"] > 0):
        raise InputError("eigenvalue output", f"{dat}: non-positive eigenvalues (a free or unstable model)")
    ids, xyz = r["ids"], r["xyz"]
    pos = {int(k): q for q, k in enumerate(ids)}
    u = np.zeros((nmodes, len(ids), 3))
    for m, (dids, vals) in enumerate(r["disps"]):
        try:
            u[m, [pos[int(k)] for k in dids]] = vals
        except KeyError as exc:
            raise InputError("frd", f"{frd}: DISP of mode {m + 1} names unknown node {exc}") from None
    share = np.sum(u[:, :, 2] ** 2, axis=1) / np.maximum(np.sum(u ** 2, axis=(1, 2)), 1e-300)
    keep = share >= min_out_of_plane_share if out_of_plane_only else np.ones(nmodes, bool)
    if not np.any(keep):
        raise InputError("frd", f"{frd}: no out-of-plane mode among the {nmodes} modes")
    grid = _detect_grid(ids, xyz)
    if grid is not None:
        ns, nc, where = grid
        nodes = xyz[where, :2]
        shapes = u[:, where, 2]
        k = np.arange((nc + 1) * (ns + 1)).reshape(ns + 1, nc + 1)
        elements = np.stack([k[:-1, :-1], k[:-1, 1:], k[1:, 1:], k[1:, :-1]], axis=-1).reshape(-1, 4)
        grid_t: Optional[Tuple[int, int]] = (ns, nc)
    else:
        nodes = xyz[:, :2]
        shapes = u[:, :, 2]
        elements = np.array([[pos[c] for c in q] for q in r["quads"] if all(c in pos for c in q)],
                            dtype=np.int64).reshape(-1, 4)
        grid_t = None
    h = hashlib.sha256()
    for f in (dat, frd):
        h.update(f.read_bytes())
    return ModalModel(omega=d["omega"][keep], gim=d["gim"][keep], zeta=damping, nodes=nodes,
                      elements=elements, shapes=shapes[keep], total_mass=d["total_mass"],
                      inertia_hinge=d["inertia_hinge"], source="calculix",
                      input_digest=h.hexdigest(), grid=grid_t)


def out_of_plane_share(path) -> np.ndarray:
    """Σu_z²/Σ|u|² of every mode in a .frd (1 for a pure bending mode, ~0 for an in-plane one)."""
    r = _read_frd(Path(path).with_suffix(".frd"))
    return np.array([np.sum(v[:, 2] ** 2) / max(np.sum(v ** 2), 1e-300) for _, v in r["disps"]])


def solve_modes_ccx(cfg: WingConfig, workdir, n_modes: Optional[int] = None,
                    timeout: float = 900.0) -> Tuple[ModalModel, float]:
    """Write the deck of ``cfg`` in ``workdir``, run ccx, read it back with ``cfg.modes`` damping:
    (the first n_modes out-of-plane modes, ccx wall time [s])."""
    n = cfg.modes.count if n_modes is None else n_modes
    deck = write_frequency_deck(cfg, Path(workdir) / "wing.inp", n_modes=n)
    t0 = time.perf_counter()
    dat = run_ccx(deck, timeout=timeout)
    elapsed = time.perf_counter() - t0
    model = read_frequency_result(dat)
    if model.n_modes < n:
        raise CalculixError(f"ccx found only {model.n_modes} out-of-plane modes of {n} wanted in {dat}")
    model = model.truncated(n)
    return model.with_damping(cfg.modes.damping_per_mode(n)), elapsed
