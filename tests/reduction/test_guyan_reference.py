"""Guyan condensation of the coarse reference satellite (MYSTRAN A-set K, M; study §5).

References: the FE modes of the same modal deck (scipy slices on the A-set K, M that MYSTRAN assembled for
it) and its SOL 101 influence functions (K̄⁻¹, single precision in the OP2: relative rounding 2⁻²⁴ ≈ 6e-8); the
Rayleigh–Ritz theorem (a Guyan model is a Ritz model of the full one, so each of its frequencies bounds the
full one of the same index from above, and nested master sets give nested Ritz spaces); scipy's own
shift-invert Lanczos for the fixed-interface frequencies.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from activemirror.fem_import.reduction.guyan import MasterSelection, fixed_interface_masters, guyan_model
from activemirror.fem_import.reduction.linalg import elastic_frequencies_hz
from activemirror.fem_import.reduction.matrices import dof_index
from activemirror.fem_import.reduction.report import flexibility_error

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

#: Relative precision of the OP2 single-precision results (frequencies squared, influence functions).
SINGLE = 2.0**-24


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    """``(fe, matrices)`` of the coarse baseline reference model (MYSTRAN runs cached by deck hash)."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reduction.nastran import deck_matrices
    from activemirror.fem_import.reference.build import build_reference_model

    out = tmp_path_factory.mktemp("guyan_coarse")
    build_reference_model("coarse", hinge="baseline", out_dir=out, figures=False)
    fe = load_femodel(out / "femodel.h5")
    return fe, deck_matrices(out / "deck" / "reference_modes.bdf", out)


@pytest.fixture(scope="module")
def study_masters(coarse):
    fe, mats = coarse
    return guyan_model(fe, mats)


def fe_hz(fe, n=50):
    return elastic_frequencies_hz(fe.modes.eigenvalues, 6)[:n]


def guyan_hz(model, n=50):
    return elastic_frequencies_hz(model.eigenvalues(), model.rigid_modes.shape[1])[:n]


def test_study_masters_are_exact_in_statics_and_miss_the_solar_panel_modes(coarse, study_masters):
    # §5: with the actuator DOFs as masters the Guyan model is exact in statics (K̄⁻¹ from SOL 101); the
    # solar-panel modes (FE modes 8 and 9, 1.67 / 1.77 Hz) have no masters and are lost
    fe, _ = coarse
    gm = study_masters
    n_a = fe.actuators.count
    assert gm.master_sources.count("actuator") == 2 * n_a and "mechanism" not in gm.master_sources
    assert flexibility_error(gm.static_response(), fe.actuator_flexibility()) < 16 * SINGLE
    full, red = fe_hz(fe), guyan_hz(gm)
    assert np.all(red[:7] / full[:7] - 1 < 1e-3)  # the seven modes below 0.6 Hz are kept
    assert 1.6 < full[7] < 1.8 and 1.7 < full[8] < 1.9
    assert red[7] > 3.0 * full[8]  # the next Guyan mode is the petal hinge group near 5.7 Hz


def test_frequencies_converge_to_the_full_model_as_masters_are_added(coarse, study_masters):
    # the masters chosen for a 20 Hz fixed-interface cutoff, added in the order chosen: nested master sets,
    # so by Rayleigh–Ritz every Guyan frequency is >= the FE one and does not rise from one stage to the next
    fe, mats = coarse
    m = mats.without_null_dofs()
    base_rows = dof_index(m.dofs, study_masters.master_dofs[:, 0], study_masters.master_dofs[:, 1])
    added = fixed_interface_masters(m.stiffness, m.mass, base_rows, 20.0)
    labels = [tuple(x) for x in m.dofs[added].tolist()]
    full = fe_hz(fe, 30)
    stages = [0, len(labels) // 4, len(labels) // 2, len(labels)]
    models = [study_masters] + [guyan_model(fe, mats, masters=MasterSelection(extra=tuple(labels[:k])))
                                for k in stages[1:]]
    freqs = [guyan_hz(gm, 30) for gm in models]
    # round-off of the dense eigensolution of each Guyan model: backward error ε‖K̃‖, i.e. ε ω²_max/ω_i² relative
    # on ω_i² (the stinger DOFs put ω_max near 1e6 rad/s: about 5e-7 relative at 25 Hz)
    w2_max = max(np.max(gm.eigenvalues()[np.isfinite(gm.eigenvalues())]) for gm in models)
    round_off = 100 * np.finfo(float).eps * w2_max / (2 * np.pi * full) ** 2
    for f in freqs:
        assert np.all(f >= full * (1 - 2 * SINGLE - round_off))  # FE ω² in single precision
    for coarser, finer in zip(freqs, freqs[1:], strict=False):
        assert np.all(finer <= coarser * (1 + round_off))
    errors = [np.abs(f[:10] / full[:10] - 1).max() for f in freqs]
    assert errors == sorted(errors, reverse=True) and errors[0] > 1.0
    # all masters of the 20 Hz cutoff: the solar panel modes come back and the first ten modes are
    # within 1e-3
    assert errors[-1] < 1e-3


def test_slave_cutoff_reaches_its_fixed_interface_frequency(coarse, study_masters):
    # the lowest fixed-interface frequency after slave_cutoff_hz = 10 Hz, recomputed with scipy's own
    # shift-invert Lanczos (its default LU), is at least 10 Hz; before, it is the 1.63 Hz solar panel mode
    fe, mats = coarse
    gm = guyan_model(fe, mats, masters=MasterSelection(slave_cutoff_hz=10.0))
    m = mats.without_null_dofs()

    def lowest_hz(master_dofs):
        rows = dof_index(m.dofs, master_dofs[:, 0], master_dofs[:, 1])
        s = np.setdiff1d(np.arange(m.size), rows)
        w2 = spla.eigsh(m.stiffness[s][:, s].tocsc(), k=3, M=m.mass[s][:, s].tocsc(), sigma=-1.0,
                        which="LM", return_eigenvectors=False)
        return np.sqrt(np.sort(w2)[0]) / (2 * np.pi)

    assert lowest_hz(study_masters.master_dofs) < 1.7
    assert lowest_hz(gm.master_dofs) >= 10.0
    assert 0 < gm.master_sources.count("slave mode") < 30
    # statics stay exact, and the frequencies below a fifth of the cutoff are within 1e-2
    assert flexibility_error(gm.static_response(), fe.actuator_flexibility()) < 16 * SINGLE
    full, red = fe_hz(fe), guyan_hz(gm)
    low = full < 2.0
    assert np.all(np.abs(red[low] / full[low] - 1) < 1e-2) and low.sum() >= 9


def test_report_numbers_recomputed_another_way(coarse):
    # the reduce report on coarse (modal and Guyan rows; 4 FRF points: 1, 10, 100, 1000 Hz), two of its numbers
    # recomputed independently of the code that produced them
    from activemirror.fem_import.reduction.matrices import actuator_output_map
    from activemirror.fem_import.reduction.modal import model_grids
    from activemirror.fem_import.reduction.report import reduction_report

    fe, mats = coarse
    bus, los = model_grids(fe, None, None)
    rep = reduction_report(fe, mats, n_frf=4, bus_grid=bus, los_grids=los, craig_bampton=False)
    methods = {m.method: m for m in rep.methods}
    m = mats.without_null_dofs()
    U = actuator_output_map(m.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                            rigid_links=m.rigid_links).tocsc()
    # (1) Guyan static flexibility error: Guyan is exact in statics, so its error against the SOL 101 K̄⁻¹ equals
    # that of the exact flexibility, here from the full K with the bus grid's six DOFs clamped (a statically
    # determinate support: relative displacements do not depend on it) instead of the report's mean-axis solve
    held = dof_index(m.dofs, np.full(6, bus), np.arange(1, 7))
    free = np.setdiff1d(np.arange(m.size), held)
    x = spla.splu(m.stiffness[free][:, free].tocsc()).solve(U[:, free].T.toarray())
    exact = U[:, free] @ x
    expected = flexibility_error(0.5 * (exact + exact.T), fe.actuator_flexibility())
    # both are dominated by the single-precision OP2 (about 3e-7); they differ by the round-off of the two full
    # solves (stinger 2e11 N/m next to 2 N/m pistons)
    assert methods["Guyan"].static_flexibility_error == pytest.approx(expected, abs=1e-7)
    assert expected < 16 * SINGLE
    # (2) the full-model FRF reference (direct sparse solve with structural damping) at 1 and 10 Hz against the
    # superposition of every FE mode with modal damping 0.005 plus the static residual of K̄⁻¹ (eq. (26)): the
    # two damping models differ by at most 2ξ = 1 % off resonance
    acts = np.asarray(rep.frf_actuators)
    f = np.asarray(rep.frf_frequencies_hz)[:2]
    assert np.allclose(f, [1.0, 10.0])
    el = fe.modes.eigenvalues > (2 * np.pi * 1e-2) ** 2
    w2 = fe.modes.eigenvalues[el]
    x_a = fe.modes.spoint_shapes[el][:, fe.spoint_index(fe.actuators.spoint_ids[acts])]
    flex = np.diag(fe.actuator_flexibility())[acts]
    w = 2 * np.pi * f[:, None]
    modal = np.einsum("ma,fm->fa", x_a**2, 1.0 / (w2 - w**2 + 2j * 0.005 * np.sqrt(w2) * w))
    residual = flex - np.einsum("ma,m->a", x_a**2, 1.0 / w2)
    h_modal = modal + residual
    assert np.all(np.abs(np.abs(rep.frf_full[:2]) / np.abs(h_modal) - 1) < 0.01)
