"""``activemirror reduce`` on a user's Nastran model that is not the reference satellite.

Model: ``plate_py`` of ``shared/validation/nastran-examples`` (README there): a free-free 2 × 1 × 0.125 in steel
plate, 20 × 10 CQUAD4, with its NX Nastran OP2 (mass-normalised modes, no LAMA). NX frequencies (README):
6333.01, 7495.46, 16238.46, 17161.51 Hz. As a user would, three actuator SPOINTs are added to the deck by MPC
(S = n·(u_a − u_b), n along the line from b to a, so each force pair is self-equilibrated; one on a diagonal,
an inclined axis) and the two cards MYSTRAN cannot take are removed (MAT4, thermal; PARAM,POST). The path is
the user's: ``import_results`` of the BDF and the NX OP2 into a FEModel, then ``reduce --deck`` (MYSTRAN's
A-set K, M of the deck; K̄⁻¹ from them, the model has no SOL 101).

References: the NX frequencies; the Rayleigh quotients of the NX shapes with MYSTRAN's K and M (within 0.3 %
of NX, docs/design/nastran-io.md §11); the Rayleigh–Ritz bound against the dense eigensolution of MYSTRAN's own K, M.
"""

import argparse
import json

import numpy as np
import pytest

from activemirror.fem_import.model import save_femodel
from activemirror.fem_import.reduction import cli
from activemirror.fem_import.reduction.linalg import elastic_frequencies_hz, generalized_eigh
from activemirror.fem_import.reduction.master_boundary import master_boundary_model
from activemirror.fem_import.reduction.matrices import actuator_output_map, load_matrices
from activemirror.fem_import.reduction.report import direct_frf, flexibility_error
from activemirror.fem_import.solve import import_results, read_bulk

pytestmark = pytest.mark.mystran

NX_HZ = np.array([6333.01, 7495.46, 16238.46, 17161.51])  # README of nastran-examples, plate_py
#: actuator pairs (a, b) picked by position [in]: along x, along y, and on a diagonal
PAIRS_XY = [((1.8, 0.2), (0.2, 0.2)), ((1.0, 0.9), (1.0, 0.1)), ((1.5, 0.8), (0.9, 0.2))]
SLAVE_HZ = (40000.0, 80000.0)
#: fixed-interface cutoff of the report's Craig-Bampton row [Hz] (the plate's first NX mode is at 6.3 kHz)
CB_CUTOFF_HZ = 80000.0


def actuated_deck(source, folder):
    """The plate deck with three actuator SPOINTs defined by MPC (free field), MAT4 and PARAM,POST removed."""
    text = source.read_text()
    bulk = read_bulk(source)
    xyz = {n: bulk.nodes[n].get_position() for n in bulk.nodes}

    def nearest(p):
        return min(xyz, key=lambda n: np.linalg.norm(xyz[n][:2] - np.asarray(p)))

    cards = []
    for k, (pa, pb) in enumerate(PAIRS_XY):
        a, b = nearest(pa), nearest(pb)
        n = (xyz[a] - xyz[b]) / np.linalg.norm(xyz[a] - xyz[b])
        terms = [(a, c + 1, -n[c]) for c in range(3) if abs(n[c]) > 1e-12]
        terms += [(b, c + 1, n[c]) for c in range(3) if abs(n[c]) > 1e-12]
        fields = ["MPC", "1", str(9001 + k), "0", "1."] + [f for g, c, v in terms for f in (str(g), str(c), f"{v:.10e}")]
        lines, rest = [",".join(fields[:8])], fields[8:]
        while rest:
            lines.append(",," + ",".join(rest[:6]))
            rest = rest[6:]
        cards += [f"SPOINT,{9001 + k}", *lines]
    kept = [line for line in text.splitlines() if not line.startswith(("MAT4", "PARAM,POST"))]
    body = "\n".join(kept).replace("ENDDATA", "\n".join(cards) + "\nENDDATA").replace("  METHOD = 1",
                                                                                       "  METHOD = 1\n  MPC = 1")
    path = folder / "plate_actuated.dat"
    path.write_text(body + "\n")
    return path


@pytest.fixture(scope="module")
def user_report(validation_dir, mystran_exe, tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_plate")
    src = validation_dir / "plate_py"
    deck = actuated_deck(src / "plate_py.dat", folder)
    fe = import_results(deck, modes_op2=src / "plate_py.op2")
    save_femodel(fe, folder / "femodel.h5")
    out = folder / "report"
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["reduce", str(folder), "--report", str(out), "--deck", str(deck), "--cutoff-hz", "20000",
                              "--frf-max-hz", "20000", "--frf-points", "30", "--cb-cutoff-hz", str(CB_CUTOFF_HZ),
                              "--guyan-slave-hz", *map(str, SLAVE_HZ)])
    assert args.func(args) == 0
    data = json.loads((out / "report.json").read_text())
    return fe, load_matrices(out / cli.MATRICES_FILE), data, {m["method"]: m for m in data["methods"]}


def test_the_imported_modes_are_the_nastran_modes(user_report):
    fe, mats, data, _ = user_report
    assert fe.actuators.count == 3 and np.allclose(fe.actuators.axes[2], [2**-0.5, 2**-0.5, 0.0])
    assert np.allclose(data["full_frequencies_hz"], NX_HZ, rtol=2e-6)  # README values to their printed digits
    # the NX shapes (mass-normalised in the OP2) with MYSTRAN's K, M: generalized masses 1 and Rayleigh
    # quotients within 0.3 % of NX (docs/design/nastran-io.md §11)
    rows = np.flatnonzero(mats.dofs[:, 1] > 0)
    phi = fe.modes.grid_shapes[6:][:, fe.grid_index(mats.dofs[rows, 0]), mats.dofs[rows, 1] - 1].T
    mu = np.einsum("im,im->m", phi, mats.mass[rows][:, rows] @ phi)
    assert np.allclose(mu, 1.0, atol=1e-4)
    rayleigh = np.sqrt(np.einsum("im,im->m", phi, mats.stiffness[rows][:, rows] @ phi) / mu) / (2 * np.pi)
    assert np.all(np.abs(rayleigh / NX_HZ - 1) < 3e-3)


def test_guyan_is_exact_in_statics_and_converges_to_the_nastran_frequencies(user_report):
    _, mats, _, methods = user_report
    rows = [methods["Guyan"]] + [methods[f"Guyan, fixed-interface >= {f:g} Hz"] for f in SLAVE_HZ]
    # the actuator DOFs (two per actuator) leave the out-of-plane rigid motions free: three mechanism masters
    assert "6 actuator, 3 mechanism" in rows[0]["notes"] and rows[0]["coordinates"] == 9
    for row in rows:
        assert row["static_flexibility_error"] < 1e-12  # against U K⁺ Uᵀ of the same K (round-off)
    # Rayleigh–Ritz: above MYSTRAN's own frequencies (dense eigensolution of its K, M, 6 rigid modes dropped)
    m = mats.without_null_dofs()
    w2 = generalized_eigh(m.stiffness.toarray(), m.mass.toarray())[0]  # rotations are massless: M singular
    full = np.sqrt(np.abs(w2[6:10])) / (2 * np.pi)
    for row in rows[1:]:
        assert np.all(np.asarray(row["frequencies_hz"]) >= full * (1 - 1e-9))
    # against NX: the study's masters have no bending mode near the NX ones (first above 5 %: mode 1); the
    # errors fall as masters are added, to within 1 % at an 80 kHz fixed-interface frequency (MYSTRAN vs NX
    # accounts for up to 0.3 % of it)
    assert rows[0]["first_frequency_over_5pct"]["mode"] == 1
    errors = [np.abs(np.asarray(r["frequencies_hz"]) / NX_HZ - 1).max() for r in rows[1:]]
    assert errors[1] < errors[0] and errors[1] < 0.01
    assert rows[2]["first_frequency_over_5pct"] is None


def test_modal_models_on_the_nastran_modes(user_report):
    # all NX elastic modes kept (20 kHz cutoff): exact frequencies; residualized statics exact; the truncated
    # model misses the in-plane actuator flexibility entirely (the four NX modes are bending modes)
    _, _, _, methods = user_report
    res, trunc = methods["modal, residualized"], methods["modal, truncated"]
    assert np.allclose(res["frequencies_hz"], NX_HZ, rtol=2e-6)
    assert res["static_flexibility_error"] < 1e-12
    assert trunc["static_flexibility_error"] == pytest.approx(1.0, abs=1e-6)


def test_craig_bampton_row_of_a_one_body_model(user_report):
    """One component, no connectors: the Craig-Bampton boundary is the Guyan masters (6 actuator DOFs and the 3
    mechanism masters), with the fixed-interface modes up to 80 kHz beside them."""
    _, _, data, methods = user_report
    assert "Craig-Bampton" not in [s["method"] for s in data["skipped"]]
    cb = methods["Craig-Bampton"]
    assert cb["notes"].startswith("one component: boundary = the Guyan masters (6 actuator, 3 mechanism)")
    n_modes = int(cb["coordinate_kind"].split("(")[1].split()[0])
    assert n_modes > 0 and cb["coordinates"] == 9 + n_modes
    assert cb["static_flexibility_error"] < 1e-12  # loads on the boundary: exact against U K⁺ Uᵀ of the same K
    # against NX (README), partly MYSTRAN's K, M against NX's (checked in the next test)
    assert np.all(np.abs(np.asarray(cb["frequencies_hz"]) / NX_HZ - 1) < 0.01)
    assert cb["first_frequency_over_5pct"] is None


def test_one_body_craig_bampton_converges_to_the_full_model(user_report):
    """Rayleigh–Ritz on nested bases: as the fixed-interface cutoff rises the first four frequencies fall
    monotonically onto MYSTRAN's own (dense eigensolution of its K, M), staying above them; the static flexibility
    at the actuators is exact at every cutoff, even with no fixed-interface mode at all (then it is Guyan)."""
    fe, mats, data, _ = user_report
    m = mats.without_null_dofs()
    w2 = generalized_eigh(m.stiffness.toarray(), m.mass.toarray())[0]
    full = np.sqrt(np.abs(w2[6:10])) / (2 * np.pi)
    assert np.all(np.abs(full / NX_HZ - 1) < 3e-3)  # MYSTRAN vs NX, docs/design/nastran-io.md §11
    flex = cli_flexibility(fe, mats)
    errors = []
    for cutoff in (500.0, 2e4, 4e4, 8e4, 1.6e5):
        asm, masters, hz = master_boundary_model(fe, mats, cutoff_hz=cutoff)
        assert masters.rows.size == 9 and np.all(hz <= cutoff)
        assert flexibility_error(asm.static_response(), flex) < 1e-12
        f = elastic_frequencies_hz(asm.eigenvalues(), asm.rigid_modes.shape[1])[:4]
        errors.append(np.r_[f / full[: f.size] - 1, np.full(4 - f.size, np.inf)])
    errors = np.array(errors)
    assert np.all(errors >= -1e-9)
    assert np.all(np.diff(errors, axis=0) <= 1e-9)
    assert errors[-1].max() < 1e-4


def cli_flexibility(fe, mats):
    """K̄⁻¹ at the actuators as the report computes it without SOL 101: U K⁺ Uᵀ in mean axes."""
    from activemirror.fem_import.reduction.report import _with_influence

    return _with_influence(fe.with_(influence=None), mats)[0].actuator_flexibility()


def test_direct_frf_on_the_plate_equals_the_sum_of_all_its_modes(user_report):
    """The report's direct-solve FRF reference (``report.direct_frf``, used above 3000 DOFs) on a real shell model:
    against every mode of the dense eigensolution of MYSTRAN's K, M, with which the structural-damping FRF is
    exactly Σ_m x_m² / (ω_m²(1 + 2jξ) − Ω²) (x_m = u_aᵀφ_m). The plate mixes translations and rotations, whose
    K diagonals differ by orders of magnitude: the case the Jacobi scaling and diagonal pivots are for."""
    fe, mats, _, _ = user_report
    m = mats.without_null_dofs()
    ut = actuator_output_map(m.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz).T.toarray()
    w2, phi = generalized_eigh(m.stiffness.toarray(), m.mass.toarray())
    finite = np.isfinite(w2)
    x, w2 = ut.T @ phi[:, finite], np.maximum(w2[finite], 0.0)
    f = np.sqrt(w2) / (2 * np.pi)
    freqs = np.array([50.0, f[6], 0.5 * (f[6] + f[7]), f[9], f[40], 2e5])
    h = direct_frf(m.stiffness, m.mass, ut, freqs, 0.005)
    ref = np.einsum("am,fm->fa", x**2, 1.0 / (w2 * (1 + 0.01j) - (2 * np.pi * freqs[:, None]) ** 2))
    # round-off of the eigensolution: ε (f_max / f_1)² (the spread of the elastic spectrum squared)
    tol = np.finfo(float).eps * (f.max() / f[6]) ** 2
    assert tol < 1e-6
    assert np.allclose(h, ref, rtol=tol, atol=0.0)
