"""CalculiX (ccx 2.20) for the wing: a *FREQUENCY deck of the plate + rod model and running ccx.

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

The result is read by ``calculix_results.read_frequency_result`` (a model source, like the FE
solve and the modal tables); ``solve_modes_ccx`` writes, runs and reads in one call.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from .calculix_results import read_frequency_result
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
