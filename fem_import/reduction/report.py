r"""Accuracy report of the reduced models against the full finite-element solution.

Per method (modal truncated, modal residualized, Guyan, Craig–Bampton assembly):

* the number of coordinates (modes or DOFs);
* the static flexibility error at the actuators against K̄⁻¹ of the FE influence functions,
  ``max_j ‖F_red[:, j] − F[:, j]‖_∞ / ‖F[:, j]‖_∞`` (the worst load case, relative to its largest response);
* the first 50 elastic frequencies against the FE modes, and the first one whose error exceeds 5 % (§5);
* driving-point FRFs (force → SPOINT displacement) at three actuators up to 1 kHz against the full model,
  summarised as the median and largest relative error ``|H_red − H|/|H|`` over the frequency grid.

The full-model FRF sums every mode of the full K, M with modal damping ξ when a dense eigensolution fits
(:data:`DENSE_FULL_LIMIT` DOFs), else solves ``(K(1 + 2jξ) − Ω²M) u = Uᵀ`` directly (structural damping,
:func:`direct_frf`); without K and M it is every FE mode plus the static residual of K̄⁻¹. Every reduced
model's FRF uses the damping model of that reference (:data:`STRUCTURAL` or :data:`MODAL`), so that the error
measures the reduction, not a difference of damping models; the FRF with each model's own damping is reported
beside it (``frf_own_damping_*``). The damping forms of each method: ``docs/design/fem_import.md``,
"The reduction report".
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from activemirror.atomic import atomic_write
from activemirror.errors import ConfigError, NastranImportError
from activemirror.fem_import.model import Influence
from activemirror.fem_import.reduction.component_prep import prepare_user_components
from activemirror.fem_import.reduction.craig_bampton import (
    assemble_components,
    component_models,
    split_components,
)
from activemirror.fem_import.reduction.guyan import DEFAULT_REFERENCE_HZ, MasterSelection, guyan_model
from activemirror.fem_import.reduction.linalg import (
    elastic_frequencies_hz,
    free_rigid_modes,
    generalized_eigh,
)
from activemirror.fem_import.reduction.master_boundary import master_boundary_model
from activemirror.fem_import.reduction.matrices import (
    actuator_output_map,
    rigid_body_modes,
    set_rows_from_basic,
)
from activemirror.fem_import.reduction.modal import (
    DEFAULT_CUTOFF_HZ,
    DEFAULT_DAMPING,
    find_rigid_modes,
    modal_model,
)

__all__ = ["MethodAccuracy", "ReductionReport", "reduction_report", "write_report", "flexibility_error"]

logger = logging.getLogger(__name__)

N_FREQUENCIES = 50
#: Largest full model whose FRF reference is computed from all its modes (dense eigensolution).
DENSE_FULL_LIMIT = 3000
#: Most frequencies of a direct-solve FRF reference (each costs a complex sparse LU of the full model).
MAX_DIRECT_FRF = 300
#: Diagonal pivot threshold of the direct FRF solves (on the Jacobi-scaled matrix; SuperLU keeps a diagonal pivot
#: at least this fraction of the largest entry of its column).
DIRECT_PIVOT_THRESH = 1e-3
#: Backward error above which a direct FRF solve is repeated with partial pivoting.
DIRECT_BACKWARD_TOL = 1e-12
FREQUENCY_TOLERANCE = 0.05
#: Damping models of the FRF comparison (module docstring).
STRUCTURAL, MODAL = "structural", "modal"
#: Largest Craig–Bampton assembly whose FRF is the sum over all its modes (dense eigensolution, as
#: :meth:`AssembledModel.modes`); larger ones with structural damping are solved directly (:func:`direct_frf`).
DENSE_REDUCED_LIMIT = 6000
#: Default fixed-interface cutoff of the Craig–Bampton components [Hz]: the 500 Hz controller band of §3. The
#: components keep every boundary DOF (static constraint modes) beside these modes, so the assembly is exact in
#: statics and the FRF above the band is carried by the constraint modes; a higher cutoff adds many coordinates
#: for little gain in the first frequencies (tests/reduction/test_cb_reference.py checks them at this cutoff).
DEFAULT_CB_CUTOFF_HZ = 500.0


@dataclass(frozen=True)
class MethodAccuracy:
    """Accuracy numbers of one reduced model (see the module docstring for the definitions)."""

    method: str
    coordinates: int
    coordinate_kind: str
    static_flexibility_error: float
    frequencies_hz: list
    frequency_errors: list
    first_frequency_over_5pct: dict | None
    frf_median_error: list
    frf_max_error: list
    notes: str = ""
    #: The FRF errors of the model with its own damping (module docstring) and that damping, in words.
    frf_own_damping_median_error: list = field(default_factory=list)
    frf_own_damping_max_error: list = field(default_factory=list)
    own_damping: str = ""


@dataclass(frozen=True)
class ReductionReport:
    """All numbers of the report plus the FRF curves for the figures (not written to JSON)."""

    model: str
    full_dofs: int | None
    full_frequencies_hz: list
    frf_actuators: list
    frf_frequencies_hz: list
    frf_reference: str
    flexibility_reference: str
    methods: list
    #: :data:`STRUCTURAL` or :data:`MODAL`: the damping model of the reference and of every method's FRF.
    frf_damping: str = MODAL
    skipped: list = field(default_factory=list)
    #: :func:`flexibility_error` of the symmetrised K̄⁻¹ against K̄⁻¹ itself: the floor of every symmetric model's
    #: static error (the residualized modal model uses the symmetrised K̄⁻¹, eq. (26)).
    flexibility_asymmetry: float = 0.0
    frf_full: np.ndarray = field(repr=False, default=None)
    frf_methods: dict = field(repr=False, default_factory=dict)

    def to_dict(self) -> dict:
        """The JSON-serialisable numbers."""
        return {"model": self.model, "full_dofs": self.full_dofs, "full_frequencies_hz": self.full_frequencies_hz,
                "frf_actuators": self.frf_actuators, "frf_reference": self.frf_reference,
                "frf_damping": self.frf_damping,
                "flexibility_reference": self.flexibility_reference,
                "flexibility_asymmetry": self.flexibility_asymmetry,
                "frf_frequencies_hz": self.frf_frequencies_hz,
                "methods": [asdict(m) for m in self.methods], "skipped": self.skipped}


def flexibility_error(reduced: np.ndarray, reference: np.ndarray) -> float:
    """max over load cases j of ‖ΔF[:, j]‖_∞ / ‖F[:, j]‖_∞."""
    return float(np.max(np.abs(reduced - reference).max(axis=0) / np.abs(reference).max(axis=0)))


def _frequency_table(reduced_hz: np.ndarray, full_hz: np.ndarray) -> tuple[list, list, dict | None]:
    n = min(N_FREQUENCIES, reduced_hz.size, full_hz.size)
    err = reduced_hz[:n] / full_hz[:n] - 1.0
    over = np.flatnonzero(np.abs(err) > FREQUENCY_TOLERANCE)
    first = None if not over.size else {"mode": int(over[0] + 1), "full_hz": float(full_hz[over[0]]),
                                        "reduced_hz": float(reduced_hz[over[0]]), "error": float(err[over[0]])}
    return reduced_hz[:n].tolist(), err.tolist(), first


def _frf_errors(h: np.ndarray, h_full: np.ndarray) -> tuple[list, list]:
    rel = np.abs(h - h_full) / np.abs(h_full)
    return np.median(rel, axis=0).tolist(), rel.max(axis=0).tolist()


def _stiffness_factor(damping_model: str, damping: float) -> complex:
    """(1 + 2jξ) for structural damping (it multiplies every stiffness, so it divides every flexibility), else 1."""
    return 1.0 + 2j * damping if damping_model == STRUCTURAL else 1.0


def mode_sum(left, right, w2, zeta, frequencies_hz, damping_model: str) -> np.ndarray:
    r"""Driving-point modal sums :math:`H_a = \sum_m l_{am} r_{ma} / d_m(\Omega)`, (n_f, n_a) [m/N].

    :math:`d_m = \omega_m^2(1 + 2j\xi_m) - \Omega^2` (:data:`STRUCTURAL`, exact for :math:`K(1 + 2j\xi)`) or
    :math:`\omega_m^2 - \Omega^2 + 2j\xi_m\omega_m\Omega` (:data:`MODAL`, eq. (1)); ``left`` (n_a, n_m) [m],
    ``right`` (n_m, n_a) [1], ``w2`` ω² [rad²/s²], ``zeta`` ξ (scalar or per mode).
    """
    w = 2.0 * np.pi * np.asarray(frequencies_hz, dtype=float)[:, None]
    w2 = np.asarray(w2, dtype=float)
    if damping_model == STRUCTURAL:
        denom = w2 * (1.0 + 2j * np.asarray(zeta)) - w**2
    elif damping_model == MODAL:
        denom = w2 - w**2 + 2j * np.asarray(zeta) * np.sqrt(w2) * w
    else:
        raise ConfigError(f"frf_damping = {damping_model!r}; give {STRUCTURAL!r} or {MODAL!r}")
    return np.einsum("am,fm,ma->fa", left, 1.0 / denom, right)


def _modal_frf(mm, acts, freqs, damping: float, damping_model: str) -> np.ndarray:
    """Driving-point FRFs of a modal model with ``damping_model`` (module docstring); (n_f, n_a)."""
    rows, cols = mm.outputs.rows("actuator_displacement")[acts], mm.inputs.rows("actuator_force")[acts]
    h = mode_sum(mm.C_q[rows], mm.B[:, cols], mm.omega**2, mm.zeta, freqs, damping_model)
    return h + mm.D[rows, cols][None, :] / _stiffness_factor(damping_model, damping)


def _matrix_frf(modes, left, right, static, n_rigid: int, freqs, damping: float, damping_model: str) -> np.ndarray:
    """Driving-point FRFs of a reduced model from all its modes, outputs ``left`` (n_a, n), loads ``right`` (n, n_a).

    ``modes`` = (ω², Φ) of every finite mode, mass-normalised, the ``n_rigid`` rigid ones first. The sum over the
    elastic ones (:func:`mode_sum`) plus ``(static − Σ x²/ω²)/(1 + 2jξ)``: the part of the exact static response
    ``static`` (n_a,) that no finite mode carries (massless coordinates; round-off otherwise).
    """
    w2, phi = modes
    keep = np.isfinite(w2) & (np.arange(w2.size) >= n_rigid)
    w2, phi = np.maximum(w2[keep], np.finfo(float).tiny), phi[:, keep]
    lx, rx = left @ phi, phi.T @ right
    residual = static - np.einsum("am,ma->a", lx / w2, rx)
    logger.debug("reduced FRF: static part outside the modes %.1e of the static response",
                 np.abs(residual).max() / np.abs(static).max())
    return mode_sum(lx, rx, w2, damping, freqs, damping_model) + \
        residual[None, :] / _stiffness_factor(damping_model, damping)


def _full_frf(fe, matrices, actuators: np.ndarray, freqs: np.ndarray, damping: float, bus_grid=None,
              los_grids=None, damping_model: str | None = None) -> tuple[np.ndarray, str, str]:
    """Driving-point FRFs of the full model, a sentence saying how, and the damping model (:data:`STRUCTURAL`
    or :data:`MODAL`; default: modal unless the model is solved directly)."""
    if matrices is None:
        damping_model = damping_model or MODAL
        full = modal_model(fe, cutoff_hz=np.inf, damping=damping, bus_grid=bus_grid, los_grids=los_grids)
        return _modal_frf(full, actuators, freqs, damping, damping_model), \
            (f"all {fe.modes.count} FE modes with {damping_model} damping {damping:g} plus the static residual of "
             "K̄⁻¹ (no K, M: this is the residualized modal model with every FE mode, so it checks truncation, not "
             "the modes)"), damping_model
    mats = matrices.without_null_dofs()
    ut = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                             rigid_links=mats.rigid_links, grid_rotation=fe.grid_cd_rotation,
                             held_grids=mats.held_grids)[actuators].T.toarray()
    if mats.size <= DENSE_FULL_LIMIT:
        damping_model = damping_model or MODAL
        w2, phi = generalized_eigh(mats.stiffness.toarray(), mats.mass.toarray())
        finite = np.isfinite(w2)
        x = ut.T @ phi[:, finite]
        h = mode_sum(x, x.T, np.maximum(w2[finite], 0.0), damping, freqs, damping_model)
        return h, (f"all {int(finite.sum())} modes of the full K, M with {damping_model} damping "
                   f"{'2ξ = ' if damping_model == STRUCTURAL else 'ξ = '}"
                   f"{(2 if damping_model == STRUCTURAL else 1) * damping:g}"), damping_model
    if damping_model not in (None, STRUCTURAL):
        raise ConfigError(f"frf_damping = {damping_model!r}: the {mats.size}-DOF full model (over "
                          f"{DENSE_FULL_LIMIT}) is solved directly, with structural damping only; give "
                          f"{STRUCTURAL!r} or leave it out")
    out = direct_frf(mats.stiffness, mats.mass, ut, freqs, damping)
    return out, f"direct solve of the full {mats.size}-DOF K, M with structural damping 2ξ = {2 * damping:g}", \
        STRUCTURAL


def direct_frf(stiffness, mass, ut: np.ndarray, frequencies_hz, damping: float) -> np.ndarray:
    r"""Driving-point FRFs :math:`H_a(\Omega) = u_a^T (K(1 + 2j\xi) - \Omega^2 M)^{-1} u_a` by direct sparse solves.

    One LU per frequency of the full complex-symmetric matrix, made cheap by three choices that
    ``benchmarks/bench_full_frf.py`` compares on the standard model: the matrix is Jacobi-scaled,
    :math:`S = D A D` with :math:`D = \mathrm{diag}(K)^{-1/2}` (rotations and translations differ by many orders
    of magnitude in K), so that diagonal pivots are stable and SuperLU keeps them; one fill-reducing symmetric
    ordering (minimum degree on :math:`A + A^T`) is computed at the first frequency and reused (SuperLU's default
    COLAMD ordering with partial pivoting fills the factors much more); and the factorisations run
    with one BLAS thread (the small supernodes of a shell model only spin the other threads). Each solution is
    refined once and its backward error checked; a frequency where it stays above :data:`DIRECT_BACKWARD_TOL`
    is solved again with partial pivoting (logged).

    Parameters
    ----------
    stiffness, mass : (n, n) sparse
        Full K [N/m …] and M [kg …].
    ut : (n, n_a) float64
        Actuator load vectors :math:`U^T` (one column per actuator force pair) [1].
    frequencies_hz : (n_f,) float64
        [Hz].
    damping : float
        ξ; the structural loss factor is 2ξ.

    Returns
    -------
    (n_f, n_a) complex128
        [m/N].
    """
    diag = np.asarray(stiffness.diagonal(), dtype=float)
    scale = np.where(diag > 0.0, 1.0 / np.sqrt(np.where(diag > 0.0, diag, 1.0)), 1.0)
    d = sp.diags(scale)
    ks, ms = (d @ sp.csc_matrix(stiffness) @ d).tocsc(), (d @ sp.csc_matrix(mass) @ d).tocsc()
    rhs = (scale[:, None] * ut).astype(complex)
    out = np.empty((np.size(frequencies_hz), ut.shape[1]), dtype=complex)
    order, worst = None, 0.0
    with threadpool_limits(limits=1, user_api="blas"):
        for i, f in enumerate(np.asarray(frequencies_hz, dtype=float)):
            a = (ks * (1 + 2j * damping) - (2 * np.pi * f) ** 2 * ms).tocsc()
            if order is None:  # the ordering, once; then every matrix is formed in it (NATURAL order)
                lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=DIRECT_PIVOT_THRESH,
                               options={"SymmetricMode": True})
                order, position = np.argsort(lu.perm_c), lu.perm_c
                ks, ms, rhs = ks[order][:, order].tocsc(), ms[order][:, order].tocsc(), rhs[order]
                a = a[order][:, order].tocsc()
                solve = _permuted_solve(lu, order, position)
            else:
                solve = spla.splu(a, permc_spec="NATURAL", diag_pivot_thresh=DIRECT_PIVOT_THRESH,
                                  options={"SymmetricMode": True}).solve
            x = _refined(solve, a, rhs)
            error = _backward_error(a, x, rhs)
            if error > DIRECT_BACKWARD_TOL:
                logger.warning("direct FRF at %.6g Hz: backward error %.1e with diagonal pivots; solved again with "
                               "partial pivoting", f, error)
                x = _refined(spla.splu(a).solve, a, rhs)
                error = _backward_error(a, x, rhs)
            worst = max(worst, error)
            out[i] = np.einsum("na,na->a", rhs, x)
    logger.info("direct FRF of %d DOFs at %d frequencies: largest backward error %.1e", a.shape[0], out.shape[0], worst)
    return out


def _permuted_solve(lu, order, position):
    """Solve of the reordered system ``a[order][:, order] y = b`` with the factors ``lu`` of the original ``a``."""

    def solve(b):
        return lu.solve(b[position])[order]

    return solve


def _refined(solve, a, b):
    """One step of iterative refinement of ``solve(b)`` for ``a x = b``."""
    x = solve(b)
    return x + solve(b - a @ x)


def _backward_error(a, x, b) -> float:
    """Normwise backward error max_j ‖b_j − A x_j‖_∞ / (‖A‖_∞ ‖x_j‖_∞ + ‖b_j‖_∞)."""
    norm_a = abs(a).sum(axis=1).max()
    r = np.abs(b - a @ x).max(axis=0)
    return float(np.max(r / (norm_a * np.abs(x).max(axis=0) + np.abs(b).max(axis=0))))


def _with_influence(fe, matrices):
    """``fe`` with influence functions: its own (SOL 101), else U K⁺ Uᵀ in mean axes from K, M."""
    if fe.influence is not None:
        return fe, "FE influence functions (unit SLOAD per SPOINT)"
    if matrices is None or fe.actuators is None:
        raise NastranImportError(f"model {fe.name!r} has no influence functions (SOL 101) and no K, M to compute "
                                 "K̄⁻¹ from; run `activemirror solve DECK --sol 101` or give matrices")
    mats = matrices.without_null_dofs()
    U = actuator_output_map(mats.dofs, fe.actuators, grid_ids=fe.grid_ids, grid_xyz=fe.grid_xyz,
                            rigid_links=mats.rigid_links, grid_rotation=fe.grid_cd_rotation,
                            held_grids=mats.held_grids)
    R = free_rigid_modes(mats.stiffness, rigid_body_modes(mats.dofs, fe.grid_ids, fe.grid_xyz,
                                                          grid_rotation=fe.grid_cd_rotation, actuators=fe.actuators))
    mr = sp.csr_matrix(mats.mass @ R)
    big = sp.bmat([[mats.stiffness, mr], [mr.T, None]], format="csc") if R.shape[1] else mats.stiffness.tocsc()
    rhs = np.vstack([U.T.toarray(), np.zeros((R.shape[1], U.shape[0]))])
    flex = U @ spla.splu(big).solve(rhs)[: mats.size]
    cols = fe.spoint_index(fe.actuators.spoint_ids)
    disp = np.zeros((U.shape[0], fe.spoint_ids.size))
    disp[:, cols] = 0.5 * (flex + flex.T)
    influence = Influence(load_spoint_ids=fe.actuators.spoint_ids.copy(), spoint_displacements=disp)
    return fe.with_(influence=influence), f"U K⁺ Uᵀ of the {mats.set_name}-set K, M (the model has no SOL 101)"


def mass_normalised(fe, matrices):
    r"""``fe`` with mass-normalised modes when its file did not say (``normalization != "mass"``).

    A user's OP2 without LAMA does not tell mass from max normalisation. With K, M at hand the generalized
    masses :math:`\mu_i = \phi_i^T M \phi_i` (grid rows of the shapes gathered on the matrix DOFs) decide:
    the shapes are divided by :math:`\sqrt{\mu_i}` and logged; the spread of μ is in the log.

    Raises
    ------
    NastranImportError
        If a mode has no generalized mass on the matrices (its grids are not in the set).
    """
    if fe.modes is None or fe.modes.normalization == "mass" or matrices is None:
        return fe
    mats = matrices.without_null_dofs()
    try:
        fe.grid_index(mats.dofs[mats.dofs[:, 1] > 0, 0])
    except KeyError as err:
        raise NastranImportError(f"model {fe.name!r}: the {mats.set_name}-set matrices name points that are not "
                                 f"its grids: {err.args[0]}; use the matrices of this very deck") from err
    phi = set_rows_from_basic(fe.modes.grid_shapes, mats.dofs, fe.grid_ids, fe.grid_cd_rotation)
    mu = np.einsum("im,im->m", phi, mats.mass @ phi)
    if np.any(mu <= 0.0):
        raise NastranImportError(f"model {fe.name!r}: modes {np.flatnonzero(mu <= 0.0)[:5].tolist()} have no "
                                 f"generalized mass on the {mats.set_name}-set M; give mass-normalised modes")
    logger.info("model %r: modes normalised %r; generalized masses on the %s-set M from %.6g to %.6g, shapes "
                "scaled to unit modal mass", fe.name, fe.modes.normalization, mats.set_name, mu.min(), mu.max())
    scale = 1.0 / np.sqrt(mu)
    modes = replace(fe.modes, grid_shapes=fe.modes.grid_shapes * scale[:, None, None],
                    spoint_shapes=fe.modes.spoint_shapes * scale[:, None], normalization="mass")
    return fe.with_(modes=modes)


def reduction_report(fe, matrices=None, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                     cb_cutoff_hz: float = DEFAULT_CB_CUTOFF_HZ, damping: float = DEFAULT_DAMPING,
                     reference_hz: float = DEFAULT_REFERENCE_HZ, masters: MasterSelection | None = None,
                     guyan_slave_hz=(), bus_grid=None, los_grids=None,
                     frf_actuators=None, n_frf: int = 300, frf_max_hz: float = 1000.0,
                     cb_prepare=None, craig_bampton: bool = True, frf_damping: str | None = None) -> ReductionReport:
    """Build every reduced model of ``fe`` and measure it against the full FE solution.

    Guyan and Craig–Bampton need ``matrices`` (K, M); without them only the modal models are reported.
    ``masters`` selects the Guyan masters (default: the study's, §5); each frequency of ``guyan_slave_hz``
    [Hz] adds a Guyan row whose masters are extended until the lowest fixed-interface frequency reaches it
    (:attr:`MasterSelection.slave_cutoff_hz`). ``craig_bampton=False`` leaves the Craig–Bampton row out.
    ``frf_actuators`` are actuator indices (default: first, middle, last). ``cb_prepare(fe, matrices)`` returns
    the :class:`~activemirror.fem_import.reduction.component_prep.PreparedComponents` of the Craig–Bampton split
    (the reference model: :func:`activemirror.fem_import.reference.components.prepare_craig_bampton`); by
    default the FE model's own components are split as they are. ``frf_damping`` (:data:`STRUCTURAL` or
    :data:`MODAL`) sets the damping model of the FRF comparison; by default that of the full-model reference
    (structural above :data:`DENSE_FULL_LIMIT` DOFs, else modal).
    """
    if fe.modes is None or fe.actuators is None:
        what = "modes (SOL 103)" if fe.modes is None else "actuators (SPOINTs defined by MPC)"
        raise NastranImportError(f"model {fe.name!r} ({fe.source}) has no {what}; the reduction report compares "
                                 "reduced models with the FE modes: import the deck with modes and influence "
                                 "functions (`activemirror import`)")
    fe = mass_normalised(fe, matrices)
    fe, flex_source = _with_influence(fe, matrices)
    flex = fe.actuator_flexibility()
    n_a = fe.actuators.count
    acts = np.asarray(frf_actuators if frf_actuators is not None else sorted({0, n_a // 2, n_a - 1}), dtype=np.int64)
    if matrices is not None and matrices.size > DENSE_FULL_LIMIT and n_frf > MAX_DIRECT_FRF:
        logger.info("full model of %d DOFs: FRF grid reduced from %d to %d points (one sparse LU each)",
                    matrices.size, n_frf, MAX_DIRECT_FRF)
        n_frf = MAX_DIRECT_FRF
    freqs = np.geomspace(1.0, frf_max_hz, n_frf)
    n_rigid = find_rigid_modes(fe, 1e-4).size
    full_hz = elastic_frequencies_hz(fe.modes.eigenvalues, n_rigid)
    h_full, frf_reference, dmodel = _full_frf(fe, matrices, acts, freqs, damping, bus_grid, los_grids, frf_damping)
    methods, curves = [], {}
    for residualize in (False, True):
        mm = modal_model(fe, cutoff_hz=cutoff_hz, damping=damping, residualize=residualize, bus_grid=bus_grid,
                         los_grids=los_grids)
        name = "modal, residualized" if residualize else "modal, truncated"
        h = _modal_frf(mm, acts, freqs, damping, dmodel)
        curves[name] = h
        table = _frequency_table(np.sort(mm.frequencies_hz[~mm.rigid]), full_hz)
        own = _own_errors(mm.frequency_response(freqs)[:, acts, acts], h_full,
                          f"modal xi = {damping:g}" + (" plus a real residual D" if residualize else ""))
        methods.append(MethodAccuracy(name, mm.n_modes, f"modes ({int(mm.rigid.sum())} rigid rotations)",
                                      flexibility_error(mm.static_response(), flex), *table, *_frf_errors(h, h_full),
                                      notes=f"elastic modes up to {cutoff_hz:g} Hz (exact FE frequencies; highest "
                                            f"kept {mm.frequencies_hz.max(initial=0.0):.4g} Hz)", **own))
    skipped = []
    if matrices is None:
        skipped += [{"method": m, "reason": "no K and M (matrices.npz or a deck for MYSTRAN)"} for m in
                    ("Guyan", "Craig-Bampton")]
    else:
        common = dict(flex=flex, full_hz=full_hz, freqs=freqs, acts=acts, h_full=h_full, damping=damping,
                      dmodel=dmodel)
        base = MasterSelection() if masters is None else masters
        builds = [("Guyan", lambda: _guyan(fe, matrices, base, bus_grid, los_grids, reference_hz, **common))]
        builds += [(f"Guyan, fixed-interface >= {f:g} Hz",
                    lambda f=f: _guyan(fe, matrices, replace(base, slave_cutoff_hz=float(f)), bus_grid, los_grids,
                                       reference_hz, **common)) for f in guyan_slave_hz]
        if craig_bampton:
            builds += [("Craig-Bampton", lambda: _craig_bampton(fe, matrices, cb_cutoff_hz, cb_prepare, base, bus_grid,
                                                                los_grids, **common))]
        for name, build in builds:
            try:
                accuracy, h = build()
            except (NastranImportError, ConfigError) as err:
                logger.warning("%s model not built: %s", name, err)
                skipped.append({"method": name, "reason": str(err)})
                continue
            methods.append(accuracy)
            curves[name] = h
    return ReductionReport(model=fe.name, full_dofs=None if matrices is None else int(matrices.size),
                           full_frequencies_hz=full_hz[:N_FREQUENCIES].tolist(), frf_actuators=acts.tolist(),
                           frf_reference=frf_reference, frf_damping=dmodel, flexibility_reference=flex_source,
                           frf_frequencies_hz=freqs.tolist(), methods=methods, skipped=skipped, frf_full=h_full,
                           frf_methods=curves, flexibility_asymmetry=flexibility_error(0.5 * (flex + flex.T), flex))


def _own_errors(h_own, h_full, what: str) -> dict:
    """The ``frf_own_damping_*`` fields of :class:`MethodAccuracy`."""
    median, largest = _frf_errors(h_own, h_full)
    return dict(frf_own_damping_median_error=median, frf_own_damping_max_error=largest, own_damping=what)


def _guyan(fe, matrices, masters, bus_grid, los_grids, reference_hz, *, flex, full_hz, freqs, acts, h_full, damping,
           dmodel):
    gm = guyan_model(fe, matrices, masters=masters, bus_grid=bus_grid, los_grids=los_grids, damping=damping,
                     reference_hz=reference_hz)
    rows, cols = gm.outputs.rows("actuator_displacement")[acts], gm.inputs.rows("actuator_force")[acts]
    static = np.diag(gm.static_response())[acts]
    h = _matrix_frf(generalized_eigh(gm.K, gm.M), gm.C_q[rows], gm.B[:, cols], static, gm.rigid_modes.shape[1], freqs,
                    damping, dmodel)
    own = _own_errors(gm.frequency_response(freqs)[:, acts, acts], h_full,
                      f"C = beta K, xi = {damping:g} at {reference_hz:g} Hz")
    table = _frequency_table(elastic_frequencies_hz(gm.eigenvalues(), gm.rigid_modes.shape[1]), full_hz)
    name = "Guyan" if masters.slave_cutoff_hz is None else f"Guyan, fixed-interface >= {masters.slave_cutoff_hz:g} Hz"
    kinds = ", ".join(f"{gm.master_sources.count(k)} {k}" for k in dict.fromkeys(gm.master_sources))
    return MethodAccuracy(name, gm.n_dofs, "master DOFs", flexibility_error(gm.static_response(), flex),
                          *table, *_frf_errors(h, h_full), notes=f"masters: {kinds}", **own), h


def _craig_bampton(fe, matrices, cb_cutoff_hz, cb_prepare, masters, bus_grid, los_grids, *, flex, full_hz, freqs,
                   acts, h_full, damping, dmodel):
    prep = cb_prepare(fe, matrices) if cb_prepare is not None else None
    own_map = prep is None
    if own_map and np.any(fe.grid_component < 0):
        prep = prepare_user_components(fe, matrices)  # grids only connectors use
    fe_cb, mats = (prep.fe, prep.matrices) if prep is not None else (fe, matrices)
    split = split_components(fe_cb, mats)
    if own_map and len(split.names) == 1:
        return _one_body(fe, matrices, cb_cutoff_hz, masters, bus_grid, los_grids, flex=flex, full_hz=full_hz,
                         freqs=freqs, acts=acts, h_full=h_full, damping=damping, dmodel=dmodel)
    comps = component_models(fe_cb, mats, cutoff_hz=cb_cutoff_hz, split=split)
    asm = assemble_components(fe_cb, split, comps, actuator_map=None if prep is None else prep.actuator_map)
    h, h_own = _assembly_frf(asm, acts, freqs, damping, dmodel)
    static = asm.static_response()
    notes = [f"{len(comps)} components, fixed-interface modes up to {cb_cutoff_hz:g} Hz"]
    if prep is not None and prep.residual_flexibility is not None:
        static = static + prep.residual_flexibility  # the condensed grids' own flexibility (ends held)
        h = h + np.diag(prep.residual_flexibility)[acts][None, :] / _stiffness_factor(dmodel, damping)
        h_own = h_own + np.diag(prep.residual_flexibility)[acts][None, :]
    if prep is not None:
        notes += list(prep.notes)
    notes.append("coordinates per body: " + ", ".join(f"{c.name} {c.boundary_dofs.shape[0]}+{c.fixed_interface_hz.size}"
                                                      for c in comps))
    table = _frequency_table(elastic_frequencies_hz(asm.eigenvalues(), asm.rigid_modes.shape[1]), full_hz)
    n_modes = sum(c.fixed_interface_hz.size for c in comps)
    return MethodAccuracy("Craig-Bampton", asm.size, f"coordinates ({n_modes} fixed-interface modes)",
                          flexibility_error(static, flex), *table, *_frf_errors(h, h_full),
                          notes="; ".join(notes), **_own_errors(h_own, h_full, _CB_OWN.format(damping))), h


_CB_OWN = "modes to twice the top frequency with modal xi = {:g} plus an undamped static residual"


def _assembly_frf(asm, acts, freqs, damping, dmodel):
    """Driving-point FRFs of a Craig–Bampton assembly: with ``dmodel`` and with its own damping
    (:meth:`AssembledModel.frequency_response`).

    Up to :data:`DENSE_REDUCED_LIMIT` coordinates from all its modes (:func:`_matrix_frf`; the assembly's own
    dense eigensolver, since its M is too ill-conditioned for a Cholesky); larger assemblies with structural
    damping by :func:`direct_frf`, with modal damping not at all (:class:`ConfigError`).
    """
    u = asm.actuator_map[acts]
    if asm.size <= DENSE_REDUCED_LIMIT:
        static = np.diag(asm.static_response())[acts]
        h = _matrix_frf(asm.modes(max_hz=np.inf), u, u.T, static, asm.rigid_modes.shape[1], freqs, damping, dmodel)
    elif dmodel == STRUCTURAL:
        h = direct_frf(asm.K, asm.M, u.T, freqs, damping)
    else:
        raise ConfigError(f"a {asm.size}-coordinate Craig-Bampton assembly has no dense modal FRF (limit "
                          f"{DENSE_REDUCED_LIMIT}); use frf_damping={STRUCTURAL!r}")
    diag = np.arange(acts.size)
    return h, asm.frequency_response(freqs, damping=damping, actuators=acts)[:, diag, diag]


def _one_body(fe, matrices, cb_cutoff_hz, masters, bus_grid, los_grids, *, flex, full_hz, freqs, acts, h_full,
              damping, dmodel):
    """The Craig–Bampton row of a one-component model: the Guyan masters as the boundary (:mod:`.master_boundary`)."""
    asm, ms, hz = master_boundary_model(fe, matrices, cutoff_hz=cb_cutoff_hz, masters=masters, bus_grid=bus_grid,
                                        los_grids=los_grids)
    h, h_own = _assembly_frf(asm, acts, freqs, damping, dmodel)
    table = _frequency_table(elastic_frequencies_hz(asm.eigenvalues(), asm.rigid_modes.shape[1]), full_hz)
    kinds = ", ".join(f"{ms.sources.count(k)} {k}" for k in dict.fromkeys(ms.sources))
    notes = (f"one component: boundary = the Guyan masters ({kinds}), fixed-interface modes up to {cb_cutoff_hz:g} Hz "
             f"({hz.size})")
    return MethodAccuracy("Craig-Bampton", asm.size, f"coordinates ({hz.size} fixed-interface modes)",
                          flexibility_error(asm.static_response(), flex), *table, *_frf_errors(h, h_full),
                          notes=notes, **_own_errors(h_own, h_full, _CB_OWN.format(damping))), h


_DAMPING_WORDS = {STRUCTURAL: "structural, loss factor 2ξ on every stiffness (modal sums ω²(1 + 2jξ) − Ω², residual "
                               "flexibilities divided by 1 + 2jξ, reduced K̃(1 + 2jξ) − Ω²M̃)",
                  MODAL: "modal, ratio ξ on every mode of each model (Guyan and Craig–Bampton: all their own modes; "
                         "the residual D real)"}


def _markdown(report: ReductionReport) -> str:
    lines = [f"# Reduced models of {report.model}", "",
             f"Full model: {report.full_dofs or 'n/a'} DOFs; {len(report.full_frequencies_hz)} elastic FE frequencies "
             "compared.", "", f"K̄⁻¹ reference: {report.flexibility_reference}; its asymmetry, the floor of a symmetric "
             f"model's static error: {report.flexibility_asymmetry:.2e}.", "",
             f"FRF reference: {report.frf_reference}; FRFs at actuators {report.frf_actuators}. Damping model of "
             f"every FRF in the table: {_DAMPING_WORDS[report.frf_damping]}, as the reference's.", "",
             "| method | coordinates | static flexibility error | max freq. error (first n) | "
             "first > 5 % | FRF median / max rel. error |", "|---|---|---|---|---|---|"]
    for m in report.methods:
        first = "none" if m.first_frequency_over_5pct is None else \
            f"mode {m.first_frequency_over_5pct['mode']} ({m.first_frequency_over_5pct['full_hz']:.2f} Hz)"
        ferr = f"{np.max(np.abs(m.frequency_errors)):.2e} (n={len(m.frequency_errors)})" if m.frequency_errors else "n/a"
        frf = ", ".join(f"{a:.1e}/{b:.1e}" for a, b in zip(m.frf_median_error, m.frf_max_error, strict=True))
        lines.append(f"| {m.method} | {m.coordinates} {m.coordinate_kind} | {m.static_flexibility_error:.2e} | {ferr} "
                     f"| {first} | {frf} |")
    for skip in report.skipped:
        lines.append(f"| {skip['method']} | not computed: {skip['reason']} | | | | |")
    lines += ["", "## FRF errors of each model with its own damping", "",
              "Against the same reference: what the damping model, not the reduction, adds.", "",
              "| method | own damping | FRF median / max rel. error |", "|---|---|---|"]
    for m in report.methods:
        frf = ", ".join(f"{a:.1e}/{b:.1e}" for a, b in zip(m.frf_own_damping_median_error, m.frf_own_damping_max_error,
                                                            strict=True))
        lines.append(f"| {m.method} | {m.own_damping} | {frf} |")
    lines += ["", "## First frequencies [Hz]", "", "| mode | full | " + " | ".join(m.method for m in report.methods) + " |",
              "|---" * (2 + len(report.methods)) + "|"]
    for i, f in enumerate(report.full_frequencies_hz):
        cells = [f"{m.frequencies_hz[i]:.3f} ({100 * m.frequency_errors[i]:+.2f} %)" if i < len(m.frequencies_hz)
                 else "–" for m in report.methods]
        lines.append(f"| {i + 1} | {f:.3f} | " + " | ".join(cells) + " |")
    lines += ["", "Figures: `frequency_errors.png`, `frf.png`; FRF curves: `frf.npz`.", ""]
    return "\n".join(lines)


def _figures(report: ReductionReport, out: Path) -> None:
    matplotlib.use("Agg")
    fig, ax = plt.subplots(figsize=(7, 4))
    for m in report.methods:
        if m.frequency_errors:
            ax.semilogy(np.arange(1, len(m.frequency_errors) + 1), np.maximum(np.abs(m.frequency_errors), 1e-16),
                        ".-", label=m.method)
    ax.axhline(FREQUENCY_TOLERANCE, color="k", lw=0.8, ls="--")
    ax.set(xlabel="elastic mode", ylabel="|relative frequency error|", title=report.model)
    ax.legend()
    fig.tight_layout()
    atomic_write(out / "frequency_errors.png", lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    freqs = np.asarray(report.frf_frequencies_hz)
    fig, axes = plt.subplots(len(report.frf_actuators), 1, figsize=(7, 2.6 * len(report.frf_actuators)), squeeze=False)
    for k, (ax, act) in enumerate(zip(axes[:, 0], report.frf_actuators, strict=True)):
        ax.loglog(freqs, np.abs(report.frf_full[:, k]), "k", lw=2, label="full")
        for name, h in report.frf_methods.items():
            ax.loglog(freqs, np.abs(h[:, k]), lw=1, label=name)
        ax.set(ylabel=f"|S/F| act. {act} [m/N]")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    atomic_write(out / "frf.png", lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)


def _save_frf(report: ReductionReport, path: Path) -> None:
    """The FRF curves behind the summary: ``frequencies_hz``, ``actuators``, ``full`` and one (n_f, 3) complex
    array per method (key: method name), [m/N]."""
    with open(path, "wb") as fh:
        np.savez(fh, frequencies_hz=np.asarray(report.frf_frequencies_hz), actuators=np.asarray(report.frf_actuators),
                 full=report.frf_full, **{f"method:{name}": h for name, h in report.frf_methods.items()})


def write_report(report: ReductionReport, out_dir) -> Path:
    """Write ``report.md``, ``report.json``, ``frf.npz`` (:func:`_save_frf`) and the figures to ``out_dir`` (each
    atomically); returns the folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "report.md", lambda tmp: tmp.write_text(_markdown(report)))
    atomic_write(out / "report.json", lambda tmp: tmp.write_text(json.dumps(report.to_dict(), indent=1)))
    atomic_write(out / "frf.npz", lambda tmp: _save_frf(report, tmp))
    _figures(report, out)
    logger.info("reduction report written to %s", out)
    return out
