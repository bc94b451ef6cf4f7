"""A CalculiX *FREQUENCY result (.dat + .frd, ccx 2.20) as a ModalModel: one of the model's
sources, like the FE solve (``fem``) and the modal tables (``modal_tables``).

``read_frequency_result``: frequencies and X-ROTATION participation factors from the .dat
(φ_rᵀ M r for the rigid rotation about the x axis through the origin, u_z = y: this is Γ_r of
Eq. 16 with our sign), mass-normalised mode shapes u_z from the .frd. A mesh written by
``calculix.write_frequency_deck`` (or numbered the same way) comes back in our node order.
"""
from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from .errors import InputError
from .modal_model import ModalModel

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?"


def _floats(line: str) -> List[float]:
    return [float(t.replace("D", "E").replace("d", "e")) for t in re.findall(_NUM, line)]


def _read_dat(path: Path) -> dict:
    """Eigenvalue table, participation factors (Z-COMPONENT, X-ROTATION, Y-ROTATION) and the
    masses (EMAS: total mass, ∫y² dm, ∫xy dm, centre of gravity) from a .dat."""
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
               participation_z=pf[:, 2], participation_ry=pf[:, 4],
               total_mass=math.nan, inertia_hinge=math.nan, static_moment=math.nan, product_xy=math.nan)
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
                out["product_xy"] = mom[3]                                   # xy = ∫xy dm
                k = next((q for q in range(j, min(j + 8, len(lines))) if "center of gravity for set" in lines[q]), None)
                cg = _floats(lines[k + 2]) if k is not None and k + 2 < len(lines) else []
                if len(cg) == 3:
                    out["static_moment"] = mass[0] * cg[1]                   # ∫y dm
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
    else from the total effective mass. The hinge-load constants: participation_z and
    participation_ry are the Z-COMPONENT and Y-ROTATION participation factors (φ_rᵀMe, φ_rᵀMs with
    e = u_z 1, s the rotation about +y: u_z = −x); static_moment (mass × y of the centre of gravity)
    and product_xy (the xy entry of EMAS's ∫x_i x_j dm) only with EMAS, else nan."""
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
                      input_digest=h.hexdigest(), grid=grid_t, static_moment=d["static_moment"],
                      product_xy=d["product_xy"], participation_z=d["participation_z"][keep],
                      participation_ry=d["participation_ry"][keep])


def out_of_plane_share(path) -> np.ndarray:
    """Σu_z²/Σ|u|² of every mode in a .frd (1 for a pure bending mode, ~0 for an in-plane one)."""
    r = _read_frd(Path(path).with_suffix(".frd"))
    return np.array([np.sum(v[:, 2] ** 2) / max(np.sum(v ** 2), 1e-300) for _, v in r["disps"]])
