"""Shared steps of the Exudyn tests: the reductions' toy satellite split into Craig–Bampton bodies, the FFRF
statics tests' two sides (K̄⁻¹ from scipy on an imported model's A-set, the Exudyn plant's C, B and K at rest), and
K̄⁻¹ of a structure's linearized matrices (the interface reduction tests)."""

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.exudyn_model.interface import actuator_pair_loads, motion_basis
from activemirror.exudyn_model.plant import linearized_system
from activemirror.exudyn_model.structure import linearized_matrices
from activemirror.fem_import.reduction import assemble_components, component_models, split_components
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.fem_import.reduction.linalg import constrained_static
from activemirror.fem_import.reduction.matrices import actuator_output_map, rigid_body_modes

#: Fixed-interface modes kept per component (small bodies, fast tests).
N_FIXED = 6


@pytest.fixture(scope="session")
def toy():
    """Toy satellite (5 × 5 mirror, 9 actuators, k_axial = 1000 N/m): exact K, M, modes and K̄⁻¹."""
    return toy_satellite(5)


@pytest.fixture(scope="session")
def toy_parts(toy):
    """(split, components, assembled CB model) of the toy."""
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, n_modes=N_FIXED)
    return split, comps, assemble_components(toy.fe, split, comps)


@pytest.fixture(scope="session")
def toy_parts_fine(toy):
    """As :func:`toy_parts` with fixed-interface modes up to 2 kHz (for the comparison with the full FE)."""
    split = split_components(toy.fe, toy.matrices)
    comps = component_models(toy.fe, toy.matrices, cutoff_hz=2000.0)
    return split, comps, assemble_components(toy.fe, split, comps)


@pytest.fixture(scope="session")
def mirror_mass(toy_parts) -> float:
    """Mass of the toy mirror [kg]."""
    return float(next(c.total_mass for c in toy_parts[1] if c.name == "mirror"))


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="session")
def kernel_statics():
    """A function of an ExudynPlant with one path group giving (C, B, K) in the null space N of its constraints:
    C = ∂s/∂q N by forward differences of the exact actuator measurement, B = Nᵀ × the compiled path kernel's
    loads of a unit force per actuator, K = Nᵀ K_sym N from Exudyn's stiffness Jacobian at rest; the FFRF
    statics are C K⁺ B."""

    def statics(plant):
        sy = plant.system
        _, k, g = linearized_system(plant.exu, plant.mbs, plant.stepper.simulation_settings)
        q0 = sy.q_total()
        s0 = sy.actuator_displacement(q0)
        c = np.zeros((s0.size, q0.size))
        for j in range(q0.size):
            dq = q0.copy()
            dq[j] += 1e-7
            c[:, j] = (sy.actuator_displacement(dq) - s0) / 1e-7
        b = np.zeros((q0.size, s0.size))
        (group,) = sy.paths.groups
        local = q0[group.ltg] - group.q_ref
        for i in range(s0.size):
            sy.paths.set_force(np.eye(s0.size)[i])
            b[group.ltg, i] = group.user_force(local, np.zeros(local.size))
        sy.paths.set_force(np.zeros(s0.size))
        n = sla.null_space(g) if g.shape[0] else np.eye(k.shape[0])
        return c @ n, n.T @ b, n.T @ (0.5 * (k + k.T)) @ n

    return statics


@pytest.fixture(scope="session")
def structure_flexibility():
    """K̄⁻¹ [m/N] at the actuators of a :class:`~activemirror.exudyn_model.Structure`'s linearized matrices, a
    function of the structure: the static responses to the actuator force pairs with the bus frame held (the pairs
    are self-equilibrated), in the null space of its rigid joints."""

    def flexibility(structure):
        _, k, blocks = linearized_matrices(structure)
        f = actuator_pair_loads(structure, blocks)
        b = motion_basis(structure, blocks, hold_bus=True)
        return (b.T @ f).T @ np.linalg.solve(b.T @ k @ b, b.T @ f)

    return flexibility


@pytest.fixture(scope="session")
def scipy_flexibility():
    """The reference K̄⁻¹ of the FFRF statics tests on an imported model: a function of its FEModel and A-set
    matrices (``load_femodel``, ``load_matrices`` of the folder) giving the actuator flexibility from scipy.

    It computes K̄⁻¹ = U K⁺ Uᵀ [m/N] on the A-set MYSTRAN wrote (null DOFs dropped), with U the actuators' output
    map S = nᵀ(u_mirror − u_reaction) of the FE model (study eq. (34)–(39), RBE2 links and held grids of the
    set): a plain dense solve when the import step found no rigid-body mode (a clamped model), else the static
    response in mean axes (Rᵀ M x = 0, R the six rigid-body fields on the set's grids; relative displacements
    do not depend on that choice, study end of §4). It reads only the FE model's K, M and grid geometry and
    never the FFRF bodies, joints, paths, their linearization or Exudyn, so it checks the structure built from
    the model and the plant built on it from outside.
    """

    def flexibility(fe, mats):
        """K̄⁻¹ of ``fe`` on its A-set ``mats``.

        Parameters
        ----------
        fe : activemirror.fem_import.model.FEModel
            The imported model: actuators, grid geometry and CD frames, ``metadata["n_rigid_modes"]``.
        mats : activemirror.fem_import.reduction.matrices.FEMatrices
            Its A-set K [N/m] and M [kg] (``matrices.npz`` of the folder).

        Returns
        -------
        (n_a, n_a) numpy.ndarray
            The actuator flexibility [m/N].
        """
        m = mats.without_null_dofs()
        u = actuator_output_map(m.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                                rigid_links=m.rigid_links, grid_rotation=fe.grid_cd_rotation,
                                held_grids=m.held_grids).toarray()
        k = m.stiffness.toarray()
        if int(fe.metadata.get("n_rigid_modes", "0")) == 0:
            return u @ np.linalg.solve(k, u.T)
        r = rigid_body_modes(m.dofs, fe.grid_ids, fe.grid_xyz, grid_rotation=fe.grid_cd_rotation,
                             actuators=fe.actuators)
        return u @ constrained_static(k, m.mass.toarray(), r, u.T)

    return flexibility
