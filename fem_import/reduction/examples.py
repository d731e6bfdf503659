"""A small free-floating "toy satellite" with exact matrices, for tests, examples and the reduction report.

Everything is assembled here in numpy from 3-D Euler–Bernoulli frame elements and six-component springs
(no solver involved), so K, M, the modes and the actuator flexibility K̄⁻¹ are all available exactly:

* ``mirror``: an ``n × n`` beam grillage at z = 0.2 m (thin, light);
* ``backplane``: the same grillage at z = 0.1 m (stiffer), the actuator bodies sit on it;
* ``spike``: a beam from the back-plane centre up to z = 1.2 m carrying a three-grid secondary mirror;
* ``bus``: a heavy grid at z = −0.4 m and the image-sensor grid at z = −0.3 m.

Actuators: one spring per mirror grid between the mirror grid and the back-plane grid below it, transverse
``k_transverse``, axial ``k_axial`` (study §2: 6000 kN/m and a very low axial value), no rotational stiffness
(spherical joints); SPOINT = u_z(mirror) − u_z(back-plane). Interfaces back-plane ↔ bus and back-plane ↔
spike are stiff six-component springs. The model floats freely (six rigid-body modes).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from activemirror.fem_import._pynastran import new_bdf
from activemirror.fem_import.frames import frame_rotation
from activemirror.fem_import.model import ActuatorMap, FEModel, Influence, MassProperties, Modes
from activemirror.fem_import.reduction.matrices import FEMatrices, actuator_output_map, rigid_body_modes, skew

__all__ = ["ToySatellite", "toy_satellite", "in_cd_frames", "frame_element", "spring_element", "NastranSatellite",
           "nastran_satellite"]

logger = logging.getLogger(__name__)

_SPOINT_BASE = 9001
_BUS, _SENSOR = 1, 2


@dataclass(frozen=True)
class ToySatellite:
    """The toy model: FE data as the importer would give it, plus what only a test can know.

    Attributes
    ----------
    fe : FEModel
        Grids, components, actuators, all modes (mass-normalised), K̄⁻¹, mass properties.
    matrices : FEMatrices
        K and M on the 6-DOF grids (no SPOINTs; the actuator output is formed from the grids).
    bus_grid : int
    los_grids : tuple of int
        The three secondary-mirror grids and the image-sensor grid.
    flexibility : (n_a, n_a) ndarray
        K̄⁻¹ [m/N] computed with the bus clamped (study end of §4: independent of the support).
    """

    fe: FEModel
    matrices: FEMatrices
    bus_grid: int
    los_grids: tuple[int, ...]
    flexibility: np.ndarray


def frame_element(xa, xb, *, E, G, A, Iy, Iz, J, rho, up=(0.0, 0.0, 1.0)):
    """Stiffness and lumped mass (with rotary inertia) of a 3-D Euler–Bernoulli beam, basic axes.

    Returns two (12, 12) arrays for DOFs T1 T2 T3 R1 R2 R3 of grid a then grid b.
    """
    d = np.asarray(xb, float) - np.asarray(xa, float)
    length = float(np.linalg.norm(d))
    ex = d / length
    up = np.asarray(up, float)
    if abs(ex @ up) > 0.99:
        up = np.array([1.0, 0.0, 0.0])
    ez = np.cross(ex, up)
    ez /= np.linalg.norm(ez)
    ey = np.cross(ez, ex)
    lam = np.vstack([ex, ey, ez])
    k = np.zeros((12, 12))
    L = length
    k[np.ix_([0, 6], [0, 6])] = E * A / L * np.array([[1, -1], [-1, 1]])
    k[np.ix_([3, 9], [3, 9])] = G * J / L * np.array([[1, -1], [-1, 1]])
    for w, t, inertia, s in ((1, 5, Iz, 1.0), (2, 4, Iy, -1.0)):
        c = E * inertia / L**3
        idx = [w, t, w + 6, t + 6]
        k[np.ix_(idx, idx)] = c * np.array([
            [12, s * 6 * L, -12, s * 6 * L],
            [s * 6 * L, 4 * L**2, -s * 6 * L, 2 * L**2],
            [-12, -s * 6 * L, 12, -s * 6 * L],
            [s * 6 * L, 2 * L**2, -s * 6 * L, 4 * L**2],
        ])
    half = rho * A * L / 2.0
    rot = rho * L / 2.0 * np.array([J, Iy + A * L**2 / 12.0, Iz + A * L**2 / 12.0])
    m = np.diag(np.tile(np.r_[half, half, half, rot], 2))
    t = sla.block_diag(*([lam] * 4))
    return t.T @ k @ t, t.T @ m @ t


def spring_element(xa, xb, stiffness6, at=None):
    """Six-component spring between grids a and b acting at point ``at`` (default: grid b).

    The relative motion at the spring point, δ = T_b u_b − T_a u_a with T = [[I, −S(p − x)], [0, I]], meets
    the diagonal stiffness ``stiffness6`` (basic axes), so the element is rigid-body invariant (like a CBUSH).
    Returns the (12, 12) stiffness.
    """
    p = np.asarray(xb if at is None else at, float)
    blocks = []
    for x, sign in ((xa, -1.0), (xb, 1.0)):
        t = np.eye(6)
        t[:3, 3:] = -skew(p - np.asarray(x, float))
        blocks.append(sign * t)
    b = np.hstack(blocks)
    return b.T @ np.diag(stiffness6) @ b


def toy_satellite(n: int = 5, *, actuator_step: int = 2, k_axial: float = 1.0e3, k_transverse: float = 6.0e6,
                  span: float = 1.0) -> ToySatellite:
    """Build the toy satellite with an ``n × n`` mirror (n ≥ 2).

    Parameters
    ----------
    n : int
        Grids per side of the mirror and back-plane grillages.
    actuator_step : int
        An actuator at every ``actuator_step``-th grid in both directions (``ceil(n/step)²`` actuators).
    k_axial, k_transverse : float
        Actuator spring stiffnesses [N/m] along and across the actuator axis (z).
    span : float
        Side length of the mirror and back-plane [m].
    """
    grids: dict[int, np.ndarray] = {_BUS: np.array([0.0, 0.0, -0.4]), _SENSOR: np.array([0.05, 0.0, -0.3])}
    component = {_BUS: 3, _SENSOR: 3}
    coords = np.linspace(-span / 2, span / 2, n)
    mirror, backplane = {}, {}
    for i, x in enumerate(coords):
        for j, y in enumerate(coords):
            mirror[i, j] = 1000 + i * n + j
            backplane[i, j] = 2000 + i * n + j
            grids[mirror[i, j]] = np.array([x, y, 0.2])
            grids[backplane[i, j]] = np.array([x, y, 0.1])
            component[mirror[i, j]], component[backplane[i, j]] = 0, 1
    spike = [3000 + k for k in range(5)]
    for k, gid in enumerate(spike):
        grids[gid] = np.array([0.02, 0.01, 0.15 + 0.25 * k])
        component[gid] = 2
    secondary = (3101, 3102, 3103)
    for k, gid in enumerate(secondary):
        a = 2 * np.pi * k / 3
        grids[gid] = grids[spike[-1]] + np.array([0.15 * np.cos(a), 0.15 * np.sin(a), 0.05])
        component[gid] = 2
    ids = np.array(sorted(grids))
    xyz = np.array([grids[i] for i in ids])
    pos = {int(g): r for r, g in enumerate(ids)}
    n_dof = 6 * ids.size
    K = sp.lil_matrix((n_dof, n_dof))
    M = sp.lil_matrix((n_dof, n_dof))

    def add(ga, gb, k12, m12=None):
        idx = np.r_[6 * pos[ga]:6 * pos[ga] + 6, 6 * pos[gb]:6 * pos[gb] + 6]
        K[np.ix_(idx, idx)] += k12
        if m12 is not None:
            M[np.ix_(idx, idx)] += m12

    def beam(ga, gb, **section):
        k12, m12 = frame_element(grids[ga], grids[gb], **section)
        add(ga, gb, k12, m12)

    glass = dict(E=9.0e10, G=3.6e10, A=4.0e-5, Iy=2.0e-10, Iz=2.0e-10, J=4.0e-10, rho=2.5e3)
    sandwich = dict(E=7.0e10, G=2.7e10, A=3.0e-4, Iy=8.0e-9, Iz=8.0e-9, J=1.6e-8, rho=2.0e3)
    tube = dict(E=2.0e11, G=8.0e10, A=6.0e-4, Iy=4.0e-7, Iz=4.0e-7, J=8.0e-7, rho=7.8e3)
    for grid_set, section in ((mirror, glass), (backplane, sandwich)):
        for i in range(n):
            for j in range(n):
                if i + 1 < n:
                    beam(grid_set[i, j], grid_set[i + 1, j], **section)
                if j + 1 < n:
                    beam(grid_set[i, j], grid_set[i, j + 1], **section)
    for a, b in zip(spike[:-1], spike[1:], strict=True):
        beam(a, b, **tube)
    for gid in secondary:
        beam(spike[-1], gid, **tube)
    beam(_BUS, _SENSOR, **tube)
    stiff = np.array([1e8, 1e8, 1e8, 1e7, 1e7, 1e7])
    centre = backplane[n // 2, n // 2]
    add(centre, spike[0], spring_element(grids[centre], grids[spike[0]], stiff))
    add(_SENSOR, centre, spring_element(grids[_SENSOR], grids[centre], stiff))
    add(_BUS, backplane[0, 0], spring_element(grids[_BUS], grids[backplane[0, 0]], stiff))
    actuator_spring = np.array([k_transverse, k_transverse, k_axial, 0.0, 0.0, 0.0])
    placed = [key for key in sorted(mirror) if key[0] % actuator_step == 0 and key[1] % actuator_step == 0]
    for key in placed:
        add(backplane[key], mirror[key], spring_element(grids[backplane[key]], grids[mirror[key]], actuator_spring))
    for gid, m, inertia in ((_BUS, 400.0, 60.0), (spike[-1], 8.0, 0.05)):
        r = 6 * pos[gid]
        for k in range(3):
            M[r + k, r + k] += m
            M[r + 3 + k, r + 3 + k] += inertia
    dofs = np.column_stack([np.repeat(ids, 6), np.tile(np.arange(1, 7), ids.size)]).astype(np.int64)
    matrices = FEMatrices(stiffness=K.tocsr(), mass=M.tocsr(), dofs=dofs, set_name="G")
    n_a = len(placed)
    actuators = ActuatorMap(
        spoint_ids=_SPOINT_BASE + np.arange(n_a), mirror_grid_ids=np.array([mirror[k] for k in placed]),
        body_grid_ids=np.array([backplane[k] for k in placed]), axes=np.tile([0.0, 0.0, 1.0], (n_a, 1)),
        group=np.zeros(n_a, dtype=np.int64), group_names=("mirror",),
    )
    fe = _fe_model(ids, xyz, np.array([component[i] for i in ids]), actuators, matrices, n)
    flex = fe.actuator_flexibility()
    return ToySatellite(fe=fe, matrices=matrices, bus_grid=_BUS, los_grids=(*secondary, _SENSOR), flexibility=flex)


#: The output frames :func:`in_cd_frames` gives the grids in turn: kind, rectangular axes (columns), origin [m].
_CD_FRAMES = (
    ("R", sla.expm(np.cross(np.eye(3), [0.3, -0.5, 0.8])), np.zeros(3)),
    ("C", sla.expm(np.cross(np.eye(3), [0.2, 0.4, 0.1])), np.array([0.7, -0.9, 0.3])),
    ("S", sla.expm(np.cross(np.eye(3), [-0.6, 0.1, 0.5])), np.array([-1.1, 0.8, 2.5])),
    None,
)


def in_cd_frames(toy: ToySatellite) -> ToySatellite:
    """The same toy with its grid DOFs in output (CD) frames: rotated rectangular, cylindrical, spherical and
    basic in turn along the grid ids. K and M become BᵀKB and BᵀMB with u_basic = B u_cd (B = blockdiag of each
    grid's T for translations and rotations); the FE model's results stay in basic, as the importer gives them."""
    fe = toy.fe
    rot = np.tile(np.eye(3), (fe.grid_ids.size, 1, 1))
    for k, x in enumerate(fe.grid_xyz):
        frame = _CD_FRAMES[k % len(_CD_FRAMES)]
        if frame is not None:
            rot[k] = frame_rotation(frame[0], frame[1], frame[2], x)
    b = sp.block_diag([sla.block_diag(t, t) for t in rot], format="csr")
    mats = toy.matrices
    if not np.array_equal(mats.dofs, np.column_stack([np.repeat(fe.grid_ids, 6), np.tile(np.arange(1, 7),
                                                                                          fe.grid_ids.size)])):
        raise ValueError("in_cd_frames: the matrices must hold all six DOFs of every grid, grid by grid")
    framed = mats.with_(stiffness=(b.T @ mats.stiffness @ b).tocsr(), mass=(b.T @ mats.mass @ b).tocsr())
    return ToySatellite(fe=fe.with_(grid_cd_rotation=rot), matrices=framed, bus_grid=toy.bus_grid,
                        los_grids=toy.los_grids, flexibility=toy.flexibility)


def _fe_model(ids, xyz, comp, actuators, matrices, n) -> FEModel:
    K = matrices.stiffness.toarray()
    M = matrices.mass.toarray()
    w2, phi = sla.eigh(K, M)
    U = actuator_output_map(matrices.dofs, actuators)
    n_g = ids.size
    grid_shapes = phi.T.reshape(-1, n_g, 6)
    spoint_shapes = (U @ phi).T
    bus = 6 * int(np.searchsorted(ids, _BUS))
    keep = np.setdiff1d(np.arange(K.shape[0]), np.arange(bus, bus + 6))
    flex = (U[:, keep] @ np.linalg.solve(K[np.ix_(keep, keep)], U[:, keep].T.toarray()))
    flex = 0.5 * (flex + flex.T)
    r0 = rigid_body_modes(matrices.dofs, ids, xyz)
    m_rigid = r0.T @ M @ r0
    mass = m_rigid[0, 0]
    cg = np.array([m_rigid[1, 5], m_rigid[2, 3], m_rigid[0, 4]]) / mass  # the T-R block is -m S(c)
    rc = rigid_body_modes(matrices.dofs, ids, xyz, about=cg)
    inertia = (rc.T @ M @ rc)[3:, 3:]
    return FEModel(
        name=f"toy-satellite-{n}", source="activemirror.fem_import.reduction.examples", deck_hash="",
        grid_ids=ids, grid_xyz=xyz, grid_cd_rotation=np.tile(np.eye(3), (n_g, 1, 1)), grid_component=comp,
        component_names=("mirror", "backplane", "spike", "bus"), spoint_ids=actuators.spoint_ids.copy(),
        actuators=actuators,
        modes=Modes(eigenvalues=w2, grid_shapes=grid_shapes, spoint_shapes=spoint_shapes, normalization="mass"),
        influence=Influence(load_spoint_ids=actuators.spoint_ids.copy(), spoint_displacements=flex),
        mass=MassProperties(mass=float(mass), center_of_mass=cg, inertia=inertia, source="toy K/M"),
        metadata={"bus_grid": str(_BUS), "los_grids": "3101,3102,3103,2"},
    )


@dataclass(frozen=True)
class NastranSatellite:
    """A small free-floating Nastran deck for the MYSTRAN route (built with pyNastran's card API).

    Attributes
    ----------
    bulk : pyNastran BDF
    case_control : tuple of str
        ``SPC = 1`` (a dummy SPC'd grid 999, see :func:`nastran_satellite`) and ``MPC = 2`` (actuator SPOINTs).
    components : dict
        Component map for :func:`activemirror.fem_import.actuators.component_map_from_dict`.
    bus_grid : int
    los_grids : tuple of int
    """

    bulk: object
    case_control: tuple[str, ...]
    components: dict
    bus_grid: int
    los_grids: tuple[int, ...]


def nastran_satellite(*, sensor_rbe2: bool = False) -> NastranSatellite:
    """CBAR mirror chain (PBAR 1) on three CBUSH actuators (PBUSH 10, SPOINT 901–903 = u_z mirror − u_z body by
    MPC 2) over a CBAR back-plane chain (PBAR 2); a bus grid 300 with a 50 kg CONM2 and a sensor grid 400 on
    stiff CBUSHes (PBUSH 11); CONM2 with rotary inertia on every grid, so every DOF has mass. Free-floating.

    With ``sensor_rbe2`` the sensor grid 400 hangs on the bus grid by an RBE2 (123456) instead of its CBUSH, so
    that it is eliminated from the A-set. Grid 999 is unconnected and SPC'd only so that the Case Control may carry ``SPC = 1``: the deck writer of
    :mod:`activemirror.fem_import.solve` (18.0) needs both an SPC and an MPC request when it keeps either.
    """
    b = new_bdf()
    n = 5
    for i in range(n):
        b.add_grid(100 + i, [0.25 * i, 0.0, 0.1])
        b.add_grid(200 + i, [0.25 * i, 0.0, 0.0])
        b.add_conm2(1100 + i, 100 + i, 0.3, I=[1e-4, 0.0, 1e-4, 0.0, 0.0, 1e-4])
        b.add_conm2(1200 + i, 200 + i, 1.0, I=[5e-4, 0.0, 5e-4, 0.0, 0.0, 5e-4])
    for i in range(n - 1):
        b.add_cbar(10 + i, 1, [100 + i, 101 + i], x=[0.0, 1.0, 0.0], g0=None)
        b.add_cbar(20 + i, 2, [200 + i, 201 + i], x=[0.0, 1.0, 0.0], g0=None)
    b.add_pbar(1, 1, A=2e-5, i1=2e-11, i2=5e-11, j=4e-11)
    b.add_pbar(2, 1, A=4e-4, i1=2e-8, i2=3e-8, j=4e-8)
    b.add_mat1(1, 7.0e10, None, 0.3, rho=2500.0)
    b.add_grid(300, [0.5, 0.0, -0.3])
    b.add_conm2(1300, 300, 50.0, I=[5.0, 0.0, 6.0, 0.0, 0.0, 7.0])
    b.add_grid(400, [0.5, 0.1, -0.2])
    b.add_conm2(1400, 400, 2.0, I=[1e-2, 0.0, 1e-2, 0.0, 0.0, 1e-2])
    b.add_pbush(10, k=[6e6, 6e6, 1e3, 10.0, 10.0, 10.0], b=[], ge=[])
    b.add_pbush(11, k=[1e8, 1e8, 1e8, 1e7, 1e7, 1e7], b=[], ge=[])
    for k, i in enumerate((0, 2, 4)):
        b.add_cbush(500 + k, 10, [200 + i, 100 + i], x=[1.0, 0.0, 0.0], g0=None, cid=0)
        b.add_spoint([901 + k])
        b.add_mpc(2, [901 + k, 100 + i, 200 + i], [1, 3, 3], [-1.0, 1.0, -1.0])
    b.add_cbush(510, 11, [300, 202], x=[1.0, 0.0, 0.0], g0=None, cid=0)
    if sensor_rbe2:
        b.add_rbe2(600, 300, "123456", [400])
    else:
        b.add_cbush(511, 11, [400, 300], x=[1.0, 0.0, 0.0], g0=None, cid=0)
    b.add_grid(999, [2.0, 0.0, 0.0])
    b.add_spc1(1, "123456", [999])
    components = {"components": {"mirror": {"pids": [1]}, "backplane": {"pids": [2]}, "bus": {"grids": [300, 400, 999]},
                                 "springs": {"pids": [10, 11], "connector": True}}}
    return NastranSatellite(bulk=b, case_control=("SPC = 1", "MPC = 2"), components=components, bus_grid=300,
                            los_grids=(400,))
