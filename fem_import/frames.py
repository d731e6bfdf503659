"""Output (CD) frames of grids: the rotation T with u_basic = T u_cd, for rectangular, cylindrical and
spherical frames (Nastran's CORD1R/C/S, CORD2R/C/S).

A frame is its kind, its rectangular axes (columns, basic) and its origin. Cylindrical components are
(r, θ, z), spherical ones (r, θ, φ) with θ measured from the frame's z axis and φ about it, so at a point p
(frame coordinates) the local unit vectors are e_r, e_θ, e_z resp. e_r, e_θ, e_φ of p. Mode shapes, influence
functions and matrix DOFs of a grid are in its CD frame; :func:`frame_rotation` turns them into basic.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from activemirror.errors import NastranImportError

__all__ = ["frame_rotation", "frame_coordinates", "coord_rotation", "below_spherical_equator", "mystran_cd_defects",
           "conm2_cd_rotation", "conm2_cid_rotation", "mystran_conm2_inertia", "rbe3_fit", "rbe3_mpc_terms",
           "mystran_rbe3_rewrites"]

logger = logging.getLogger(__name__)


def frame_rotation(kind: str, axes: np.ndarray, origin: np.ndarray, xyz_basic) -> np.ndarray:
    """T (u_basic = T u_local, (3, 3)) of a frame of ``kind`` ``"R"``, ``"C"`` or ``"S"`` at ``xyz_basic`` [m].

    Parameters
    ----------
    kind : {"R", "C", "S"}
    axes : (3, 3) float64
        The frame's rectangular axes as columns, in basic.
    origin : (3,) float64
        The frame's origin in basic [m].
    xyz_basic : (3,) float64

    Examples
    --------
    >>> t = frame_rotation("C", np.eye(3), np.zeros(3), [0.0, 2.0, 0.0])
    >>> np.round(t @ [1.0, 0.0, 0.0], 12).tolist()   # the radial direction at θ = 90°
    [0.0, 1.0, 0.0]
    """
    axes = np.asarray(axes, dtype=float)
    p = axes.T @ (np.asarray(xyz_basic, dtype=float) - np.asarray(origin, dtype=float))
    if kind == "R":
        return axes
    if kind == "C":
        if math.hypot(p[0], p[1]) == 0.0:
            raise NastranImportError(f"point {list(map(float, xyz_basic))} lies on the axis of a cylindrical frame, "
                                     "where its directions are undefined")
        t = math.atan2(p[1], p[0])
        local = np.array([[math.cos(t), -math.sin(t), 0.0], [math.sin(t), math.cos(t), 0.0], [0.0, 0.0, 1.0]])
        return axes @ local
    if kind == "S":
        r = float(np.linalg.norm(p))
        if math.hypot(p[0], p[1]) == 0.0:
            raise NastranImportError(f"point {list(map(float, xyz_basic))} lies on the polar axis of a spherical "
                                     "frame, where its directions are undefined")
        th, ph = math.acos(p[2] / r), math.atan2(p[1], p[0])
        e_r = [math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)]
        e_t = [math.cos(th) * math.cos(ph), math.cos(th) * math.sin(ph), -math.sin(th)]
        e_p = [-math.sin(ph), math.cos(ph), 0.0]
        return axes @ np.array([e_r, e_t, e_p]).T
    raise ValueError(f"frame kind {kind!r}: use 'R', 'C' or 'S'")


def frame_coordinates(kind: str, axes: np.ndarray, origin: np.ndarray, xyz_basic) -> list[float]:
    """Coordinates of ``xyz_basic`` in a frame, as a GRID's CP field reads them: x, y, z [m]; r [m], θ [deg],
    z [m]; or r [m], θ [deg], φ [deg]."""
    p = np.asarray(axes, float).T @ (np.asarray(xyz_basic, float) - np.asarray(origin, float))
    if kind == "R":
        return [float(v) for v in p]
    if kind == "C":
        return [math.hypot(p[0], p[1]), math.degrees(math.atan2(p[1], p[0])), float(p[2])]
    if kind == "S":
        r = float(np.linalg.norm(p))
        return [r, math.degrees(math.acos(p[2] / r)), math.degrees(math.atan2(p[1], p[0]))]
    raise ValueError(f"frame kind {kind!r}: use 'R', 'C' or 'S'")


def coord_rotation(coord, xyz_basic) -> np.ndarray:
    """T of a pyNastran coordinate card (CORD1x/CORD2x, cross-referenced) at ``xyz_basic``."""
    beta = np.asarray(coord.beta(), dtype=float)  # rows: the frame's rectangular axes in basic
    return frame_rotation(coord.Type, beta.T, np.asarray(coord.origin, dtype=float), xyz_basic)


def below_spherical_equator(bulk) -> list[int]:
    """Grids of ``bulk`` whose CD frame is spherical and which lie below its xy plane (θ > 90°).

    MYSTRAN 18 writes the results of such grids in another basis than Nastran's spherical convention
    (``docs/design/fem_import.md``, "Frames"); a warning names them.
    """
    out = []
    for nid, node in sorted(bulk.nodes.items()):
        coord = bulk.coords.get(node.cd) if node.cd else None
        if coord is not None and coord.Type == "S":
            p = np.asarray(coord.beta(), float) @ (np.asarray(node.get_position(), float) - np.asarray(coord.origin))
            if p[2] < 0.0:
                out.append(int(nid))
    if out:
        logger.warning("grids %s have a spherical CD frame and lie below its xy plane (theta > 90 deg): MYSTRAN 18 "
                       "writes their results in another basis than Nastran's; give them a frame with them above it",
                       out[:10])
    return out


def _flip(c: np.ndarray) -> np.ndarray:
    """The CONM2 card's inertia matrix (I11, +I21, …) to the mass-matrix block (−I21 off the diagonal), and back."""
    return 2.0 * np.diag(np.diag(c)) - c


def _grid_rotation(bulk, node, cid: int, what: str) -> np.ndarray | None:
    """T of frame ``cid`` at ``node`` (None for basic or an unknown frame)."""
    if cid in (0, None) or cid not in bulk.coords:
        return None
    if getattr(node, "cp_ref", None) is not None:
        xyz = node.get_position()
    elif node.cp in (0, None):
        xyz = np.asarray(node.xyz, float)
    else:
        raise NastranImportError(f"GRID {node.nid} of {what}: its CP frame {node.cp} is not resolved (read the "
                                 "deck with cross-referencing)")
    return coord_rotation(bulk.coords[cid], xyz)


def conm2_cd_rotation(bulk, mass) -> np.ndarray | None:
    """T of the CD frame of a CONM2's grid, or None where the grid is in basic axes (or unknown)."""
    node = bulk.nodes.get(mass.nid)
    return None if node is None else _grid_rotation(bulk, node, node.cd, f"CONM2 {mass.eid}")


def conm2_cid_rotation(bulk, mass) -> np.ndarray | None:
    """T of a CONM2's CID frame at its grid, or None for CID = 0 (or an unknown frame)."""
    node = bulk.nodes.get(mass.nid)
    return None if node is None else _grid_rotation(bulk, node, mass.cid or 0, f"CONM2 {mass.eid}")


def mystran_conm2_inertia(inertia, t: np.ndarray | None, t_cid: np.ndarray | None = None, *,
                          always: bool = False, tol: float = 1e-12) -> list[float] | None:
    """The CONM2 inertia (I11, I21, I22, I31, I32, I33) [kg·m²] to write for MYSTRAN 18, with CID = 0, so that a
    mass given in frame T_cid (None: basic) at a grid with CD rotation ``t`` (None: basic) gets its right block
    Tᵀ T_cid flip(C) T_cidᵀ T, or None where the card with its CID needs no change (unless ``always``).

    MYSTRAN rotates the card's matrix C (products with their card sign), from CID to basic and from basic to CD,
    and flips the signs afterwards, giving flip(Tᵀ T_cid C T_cidᵀ T); writing C' = T flip(right) Tᵀ in basic
    makes that the right block. flip(C) is the inertia tensor (−I21, −I31, −I32 off the diagonal).
    """
    t = np.eye(3) if t is None else t
    t_cid = np.eye(3) if t_cid is None else t_cid
    i11, i21, i22, i31, i32, i33 = (float(v) for v in inertia)
    card = np.array([[i11, i21, i31], [i21, i22, i32], [i31, i32, i33]])
    r = t.T @ t_cid
    right = r @ _flip(card) @ r.T
    if not always and np.abs(_flip(r @ card @ r.T) - right).max() <= tol * np.abs(card).max():
        return None
    c = t @ _flip(right) @ t.T
    return [float(c[0, 0]), float(c[1, 0]), float(c[1, 1]), float(c[2, 0]), float(c[2, 1]), float(c[2, 2])]


def rbe3_fit(ref_xyz, ref_rot: np.ndarray, terms, length_m: float) -> np.ndarray:
    """(6, n) map from an RBE3's weighted DOFs to its reference grid's six components (its CD frame).

    ``terms``: one ``(xyz, rot, component, weight)`` per weighted DOF (grid position [m], CD rotation T,
    component 1…6 in that frame, weight). The reference grid follows the weighted least-squares fit of a rigid
    motion to them, ``u_ref = (Gᵀ W G)⁻¹ Gᵀ W u``, rotational components weighted by w·L², L = ``length_m`` the
    mean distance of the weighted grids (as listed) from the reference grid (MSC's rule); G's rows are the rigid
    motion of the reference grid (basic) seen in each DOF.
    """
    ref_xyz = np.asarray(ref_xyz, float)
    length = float(length_m)
    rows, weights = [], []
    for xyz, rot, comp, w in terms:
        d = np.asarray(xyz, float) - ref_xyz
        rigid = np.eye(6)
        rigid[:3, 3:] = -np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
        rows.append((np.kron(np.eye(2), np.asarray(rot, float)).T @ rigid)[int(comp) - 1])
        weights.append(float(w) * (length**2 if int(comp) > 3 else 1.0))
    g, wv = np.array(rows).reshape(-1, 6), np.array(weights)
    fit = np.linalg.pinv(g.T @ (wv[:, None] * g)) @ (g.T * wv)  # basic ← weighted DOFs
    return np.kron(np.eye(2), np.asarray(ref_rot, float)).T @ fit


def _node_xyz(bulk, nid: int, what: str) -> np.ndarray:
    node = bulk.nodes[nid]
    if getattr(node, "cp_ref", None) is not None or node.cp in (0, None):
        return np.asarray(node.get_position(), float)
    raise NastranImportError(f"GRID {nid} of {what}: its CP frame {node.cp} is not resolved (read the deck with "
                             "cross-referencing)")


def _node_rotation(bulk, nid: int, what: str) -> np.ndarray:
    t = _grid_rotation(bulk, bulk.nodes[nid], bulk.nodes[nid].cd or 0, what)
    return np.eye(3) if t is None else t


def _rbe3_odd_grids(bulk, rbe, tol: float) -> list[int]:
    """Weighted grids of ``rbe`` whose CD rotation differs from its reference grid's (grids of the deck only)."""
    what = f"RBE3 {rbe.eid}"
    t0 = _node_rotation(bulk, rbe.refgrid, what)
    grids = sorted({int(g) for group in rbe.Gijs_node_ids for g in group if int(g) in bulk.nodes})
    return [g for g in grids if np.abs(_node_rotation(bulk, g, what) - t0).max() > tol]


def _rbe3_rewritable(rbe) -> bool:
    """Whether the MPC writing of ``rbe`` reproduces MYSTRAN's RBE3: all six reference components dependent,
    translations weighted only, no UM grids (elsewhere MYSTRAN 18's RBE3 differs from the least-squares fit even
    in basic axes)."""
    comps = {ch for c in rbe.comps for ch in str(c)}
    return set(str(rbe.refc)) == set("123456") and comps <= set("123") and not rbe.Gmi_node_ids


def rbe3_mpc_terms(bulk, rbe) -> list[list[tuple[int, int, float]]]:
    """The equations of ``rbe`` (:func:`rbe3_fit`) as MPC terms ``[(grid, component, coefficient), …]``, one list
    per reference component, its first term the reference grid's (coefficient 1), round-off terms dropped."""
    what = f"RBE3 {rbe.eid}"
    ref = int(rbe.refgrid)
    ref_xyz = _node_xyz(bulk, ref, what)
    cols, terms, dist = [], [], []
    for w, comps, grids in zip(rbe.weights, rbe.comps, rbe.Gijs_node_ids, strict=True):
        for g in grids:
            g = int(g)
            xyz = _node_xyz(bulk, g, what)
            dist.append(float(np.linalg.norm(xyz - ref_xyz)))
            for c in sorted({int(ch) for ch in str(comps)}):
                cols.append((g, c))
                terms.append((xyz, _node_rotation(bulk, g, what), c, float(w)))
    fit = rbe3_fit(ref_xyz, _node_rotation(bulk, ref, what), terms, float(np.mean(dist)) if dist else 1.0)
    out = []
    for c in sorted({int(ch) for ch in str(rbe.refc)}):
        row = fit[c - 1]
        keep = np.abs(row) > 1e-13 * np.abs(row).max()
        out.append([(ref, c, 1.0)] + [(g, k, -float(v)) for (g, k), v, on in zip(cols, row, keep, strict=True) if on])
    return out


def mystran_rbe3_rewrites(bulk, tol: float = 1e-12) -> dict[int, list[list[tuple[int, int, float]]]]:
    """RBE3s whose reference grid and weighted grids do not all have the same CD rotation, which MYSTRAN 18 gets
    wrong, and that the deck writer writes as MPCs instead (:func:`rbe3_mpc_terms`): ``{eid: equations}``.

    Those with fewer than six reference components or rotational weighted components are left as they are and
    named by :func:`mystran_cd_defects`.
    """
    out = {}
    for eid, rbe in sorted(bulk.rigid_elements.items()):
        if rbe.type == "RBE3" and rbe.refgrid in bulk.nodes and _rbe3_rewritable(rbe) and _rbe3_odd_grids(bulk, rbe, tol):
            out[int(eid)] = rbe3_mpc_terms(bulk, rbe)
    return out


def mystran_cd_defects(bulk, ids: np.ndarray, rot: np.ndarray, tol: float = 1e-12) -> list[str]:
    """Warn about an RBE3 whose reference grid and weighted grids do not all have the same CD rotation and that
    the deck writer cannot write as MPCs (:func:`mystran_rbe3_rewrites`: fewer than six reference components, or
    rotational weighted components), which MYSTRAN 18 gets wrong (``docs/design/mystran.md``, "CD frames").

    ``ids``, ``rot``: grid ids and CD rotations as :func:`activemirror.fem_import.solve.grid_frames` gives them.
    Returns the warning lines (one per element), each also logged.
    """
    index = {int(g): k for k, g in enumerate(ids)}
    out = []
    for eid, rbe in sorted(bulk.rigid_elements.items()):
        if rbe.type != "RBE3" or rbe.refgrid not in index or _rbe3_rewritable(rbe):
            continue
        grids = sorted({int(g) for group in rbe.Gijs for g in group})
        t0 = rot[index[rbe.refgrid]]
        odd = [g for g in grids if g in index and np.abs(rot[index[g]] - t0).max() > tol]
        if odd:
            out.append(f"RBE3 {eid}: its grids {odd[:10]} have another CD rotation than its reference grid "
                       f"{rbe.refgrid}, and its reference components {rbe.refc} or weighted components "
                       f"{list(rbe.comps)} are not all six resp. translations only; MYSTRAN 18 gets such an RBE3 "
                       "wrong (the mass and stiffness it passes on): give the reference grid and its weighted grids "
                       "one rectangular CD frame (or CD = 0)")
    for line in out:
        logger.warning("%s", line)
    return out
