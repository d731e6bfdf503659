"""Interface reduction (``exudyn_model.interface.reduce_interfaces`` with :data:`MODEL_INTERFACE`, the default of a
study's FFRF plant on a user's model) of the FFRF bodies
of user-style decks: the clamped truss mirror (two held bodies), the free-free spacecraft, the free-free hinged
bodies with CBUSH hinges and with RBE2 hinges (two rigid joints), each imported by
:func:`activemirror.fem_import.importer.import_deck` (MYSTRAN A-set, SOL 101).

References: the unreduced Craig–Bampton structure of :func:`~activemirror.exudyn_model.from_map.structure_from_model`
(the reduced one is a Rayleigh–Ritz subspace of it: frequencies never lower, the static shapes in it); the FE
model's frequencies from the import step (scipy shift-invert on the folder's A-set K and M) and K̄⁻¹ = U K⁺ Uᵀ from
scipy on the A-set (mean axes for a free model, a plain solve for the clamped one); for the RBE2 hinges, the
Exudyn plant's own eigen-analysis of the reduced structure.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.interface import (
    MODEL_INTERFACE,
    actuator_pair_loads,
    motion_basis,
    reduce_interfaces,
)
from activemirror.exudyn_model.plant import ExudynPlant
from activemirror.exudyn_model.settings import SolverSettings
from activemirror.exudyn_model.structure import linearized_matrices, rigid_joint_rows
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.craig_bampton import dense_modes
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.sample_decks import hinged_bodies, sample_deck, write_sample

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

#: The controller band (study §3) [Hz]: the modes below it are compared.
BAND_HZ = 500.0
CASES = ("truss-mirror", "free-spacecraft", "free-spacecraft-basic", "hinged-bodies", "hinged-rbe2")


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """``{case: (FEModel, FEMatrices, unreduced Structure, reduced Structure)}``, each deck in CP/CD frames (the
    spacecraft also in basic frames)."""
    root = tmp_path_factory.mktemp("interface_user_models")
    out = {}
    for case in CASES:
        if case == "hinged-rbe2":
            sample = hinged_bodies("local", hinge="rbe2")
        else:
            sample = sample_deck(case.removesuffix("-basic"), "basic" if case.endswith("-basic") else "local")
        deck, comps = write_sample(sample, root / f"{case}-src")
        import_deck(deck, out_dir=root / case, components=comps)
        fe, mats = load_femodel(root / case / "femodel.h5"), load_matrices(root / case / "matrices.npz")
        st = structure_from_model(fe, mats)
        red = structure_from_model(fe, mats, interface=MODEL_INTERFACE)       # what a study's plant gets
        assert [b.n_modes for b in red.bodies] == [b.n_modes for b in reduce_interfaces(st, MODEL_INTERFACE).bodies]
        out[case] = (fe, mats, st, red)
    return out


def _frequencies_hz(st):
    """Frequencies of the structure's linearization in the coordinates it moves in (held frames out, rigid joints'
    null space), by the dense pencil."""
    m, k, blocks = linearized_matrices(st)
    b = motion_basis(st, blocks)
    w2, _ = dense_modes(b.T @ k @ b, b.T @ m @ b)
    return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)


def _flexibility(st):
    """Actuator flexibility of the structure's linearization (held frames, or the bus frame of a free one, out;
    rigid joints' null space)."""
    m, k, blocks = linearized_matrices(st)
    b = motion_basis(st, blocks, hold_bus=not st.ground)
    f = b.T @ actuator_pair_loads(st, blocks)
    return f.T @ np.linalg.pinv(b.T @ k @ b, rcond=1e-13) @ f


def _size(st):
    return sum(6 + b.n_modes for b in st.bodies)


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("case", CASES)
def test_reduced_structure_keeps_the_band_modes_and_the_statics(models, case, scipy_flexibility):
    fe, mats, st, red = models[case]
    assert bool(st.ground) == (case == "truss-mirror")                    # the truss's two held bodies
    assert any(j.rigid for j in st.joints) == (case == "hinged-rbe2")    # the two RBE2 hinges
    # coordinates before -> after (measured: truss 255 -> 135, spacecraft 163 -> 107 (basic frames 179 -> 107),
    # hinged 144 -> 81, RBE2-hinged 148 -> 91)
    assert _size(red) < 0.7 * _size(st)
    n_rigid = 0 if st.ground else 6
    f_cb, f_red = _frequencies_hz(st)[n_rigid:], _frequencies_hz(red)[n_rigid:]
    f_fe = fe.modes.frequencies_hz[n_rigid:]        # scipy shift-invert on the A-set (the import step)
    band = int(np.count_nonzero(f_fe < BAND_HZ))
    assert band >= 9
    # Rayleigh-Ritz on a subspace of the unreduced structure: never lower, and the band modes within 2e-4
    # (measured at most 9.1e-5, the hinged bodies)
    assert np.all(f_red[:band] >= f_cb[:band] * (1 - 1e-9))
    assert np.abs(f_red[:band] / f_cb[:band] - 1).max() < 2e-4
    # against the FE model: what the unreduced bodies give (their fixed-interface cutoff) plus at most 2e-4
    err_cb = np.abs(f_cb[:band] / f_fe[:band] - 1)
    assert np.all(np.abs(f_red[:band] / f_fe[:band] - 1) <= err_cb + 2e-4)
    # statics: the actuator force pairs' static shapes are in the bases, K̄⁻¹ of the unreduced structure kept to
    # 1e-7 (measured up to 1.2e-8, the truss), and so the FE model's as far as the unreduced structure has it
    # (measured 2e-11 … 4e-9 on the hinged decks and the spacecraft in either writing; 4.1e-5 on the truss in
    # either writing, the unreduced structure's own: the FE model's curved shells, test_fe_invariance)
    ref = scipy_flexibility(fe, mats)
    flex_cb, flex_red = _flexibility(st), _flexibility(red)
    assert rel(flex_red, flex_cb) < 1e-7
    assert rel(flex_red, ref) < rel(flex_cb, ref) + 1e-7
    if case != "truss-mirror":
        assert rel(flex_cb, ref) < 1e-8 and rel(flex_red, ref) < 1e-8


def test_band_modes_of_the_user_models_meet_the_fe_model(models):
    """The FE model's frequencies (scipy on the A-set) in the band, from the reduced structure: within 0.6 % on the
    truss, the spacecraft in either writing and the hinged bodies (measured 1.8e-3, 5.1e-3 in both writings,
    5.4e-3 and 4.6e-3: the unreduced bodies' own error, their fixed-interface cut-off)."""
    for case in ("truss-mirror", "free-spacecraft", "free-spacecraft-basic", "hinged-bodies", "hinged-rbe2"):
        fe, _, st, red = models[case]
        n_rigid = 0 if st.ground else 6
        f_fe = fe.modes.frequencies_hz[n_rigid:]
        band = int(np.count_nonzero(f_fe < BAND_HZ))
        assert np.abs(_frequencies_hz(red)[n_rigid:n_rigid + band] / f_fe[:band] - 1).max() < 6e-3, case


def test_rigid_joints_keep_their_rank_and_the_exudyn_plant_runs_them(models):
    """The reduced bodies keep the reaction shapes of the RBE2 joints: the joints' rows keep full rank, and the
    Exudyn plant of the reduced structure (generic joints, numerical Jacobians) has the structure's frequencies."""
    _, _, st, red = models["hinged-rbe2"]
    for s in (st, red):
        _, _, blocks = linearized_matrices(s)
        g = rigid_joint_rows(s, blocks)
        assert g.shape[0] == 10 and np.linalg.matrix_rank(g, tol=1e-9 * np.abs(g).max()) == 10
    plant = ExudynPlant(red, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
    f, _ = plant.eigenfrequencies_hz(20)
    f_red = _frequencies_hz(red)
    assert np.all(f[:6] < 0.01)
    assert np.abs(f[6:20] / f_red[6:20] - 1).max() < 1e-5


@pytest.mark.parametrize("case", ["truss-mirror", "free-spacecraft"])
def test_reduced_exudyn_plant_steps_as_the_unreduced_one(models, case):
    """50 ms of a unit force on the first actuator, bodies damped at ζ = 0.005 (study §3), one modified-Newton
    iteration per step on the Jacobian at rest (the massless combinations of the reduced truss bodies carry
    MASSLESS_MASS_SHARE of a mass, without which those steps blow up): the actuator displacements of the reduced
    plant against the unreduced plant's."""
    fe, mats, _, _ = models[case]
    out = []
    for s in (structure_from_model(fe, mats, zeta=0.005),
              structure_from_model(fe, mats, zeta=0.005, interface=MODEL_INTERFACE)):
        plant = ExudynPlant(s, SolverSettings(step_s=1 / 8000, newton_tolerance=None))
        force = np.zeros(fe.actuators.count)
        force[0] = 1.0
        for _ in range(400):
            plant.step(force, np.zeros(3), 1 / 8000)
        out.append(plant.measure().actuator_displacement)
    # measured 1.4e-5 (truss) and 7.1e-5 (spacecraft) of the largest displacement
    assert np.all(np.isfinite(out[1]))
    assert np.abs(out[1] - out[0]).max() < 2e-4 * np.abs(out[0]).max()
