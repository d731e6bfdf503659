"""Why compare-plants' Exudyn plants responded more to the §7 noise than the modal engine: the integrator's
input timing, checked on the coarse reference model's Guyan path against a second method.

The second method is the modal engine (exact zero-order-hold transition, :mod:`activemirror.studies.engine.modal_engine`)
on the Guyan model's *own* undamped modes with its own damping (C̃ = βK̃: ζ_i = βω_i/2), so both integrate the
same linear plant. Closed loop: compare-plants' controller (Table 2 at 4 kHz with the §7 sensor/actuator noise
and 16-bit converters, Table 1 attitude loop), 2 × 0.5 s steps of 1 µm; the noise response is the noise run
minus the noise-free run (same plant, same seed), RMS over all actuators after the first 0.1 s.

Measured (seeds 0–3): the Exudyn Guyan path with the previous node forces is 9–11 % above the exact hold and
within 0.5–1.7 % of the exact hold with its input delayed by h/2 (h = 1/8000 s); with centred node forces
(without the next held force) 3.3–4.5 % above the exact hold, the part left being the sample-end node (about
half the lag) and the integrator's second-order error, (ωh)² = 5.6 % at 300 Hz, where the loop's noise response
lies (200–500 Hz). Standard model (4 × 0.5 s, seeds 0–2): 11.1 nm before, 8.6 nm centred, 7.76 nm exact. The
runner now passes the next held force (``MirrorCommand.force_next_held_n``) for the sample-end node: seed 0,
0.4 % below the exact hold (4.5 % above without it).
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.mystran, pytest.mark.slow]

DT = 1 / 4000


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    """(FE model, model folder, Guyan model) of the coarse baseline reference model (MYSTRAN cached)."""
    from activemirror.fem_import.model import load_femodel
    from activemirror.fem_import.reference import build_reference_model
    from activemirror.studies.setup.plants import reduced_guyan

    folder = tmp_path_factory.mktemp("coarse_model")
    fe = load_femodel(build_reference_model("coarse", out_dir=folder, figures=False))
    return fe, folder, reduced_guyan(fe, folder)


def _own_modes(gm):
    """ModalModel of the Guyan model's undamped modes (K̃φ = ω²M̃φ, φᵀM̃φ = 1), ζ from C̃ = αM̃ + βK̃."""
    import scipy.linalg as sla

    from activemirror.fem_import.reduction.modal import ModalModel

    w2, phi = sla.eigh(0.5 * (gm.K + gm.K.T), 0.5 * (gm.M + gm.M.T))
    w = np.sqrt(np.where(np.abs(w2) < 1e-9 * np.abs(w2).max(), 0.0, w2))
    rigid = w == 0
    zeta = np.where(rigid, 0.0, (gm.alpha + gm.beta * w**2) / (2 * np.where(rigid, 1.0, w)))
    return ModalModel(omega=w, zeta=zeta, B=phi.T @ gm.B, C_q=gm.C_q @ phi,
                      D=np.zeros((gm.C_q.shape[0], gm.B.shape[1])), inputs=gm.inputs, outputs=gm.outputs,
                      mode_numbers=np.arange(1, w.size + 1), rigid=rigid, cutoff_hz=float(w.max() / 2 / np.pi),
                      residualized=False)


class _Delayed:
    """A plant whose whole piecewise-constant force signal arrives ``lag`` [s] late."""

    def __init__(self, plant, lag):
        self.plant, self.lag = plant, lag
        self.n_actuators, self.n_los = plant.n_actuators, 4
        self._previous = np.zeros(plant.n_actuators)

    def reset(self):
        self.plant.reset()
        self._previous = np.zeros(self.n_actuators)

    def measure(self):
        return self.plant.measure()

    def step_split(self, held, force, torque, tau, dt, next_force=None):
        for f, t in ((self._previous, self.lag), (held, tau), (force, dt - tau - self.lag)):
            self.plant.step(f, torque, t)
        self._previous = np.array(force)


class _WithoutNext:
    """A plant whose ``step_split`` ignores ``next_force``: the wrapped plant gets none (its default)."""

    def __init__(self, plant):
        self.plant, self.n_actuators, self.n_los = plant, plant.n_actuators, 4

    def reset(self):
        self.plant.reset()

    def measure(self):
        return self.plant.measure()

    def step(self, force, torque, dt):
        self.plant.step(force, torque, dt)

    def step_split(self, held, force, torque, tau, dt, next_force=None):
        self.plant.step_split(held, force, torque, tau, dt)


def _noise_rms(plant, fe, seed=0):
    """RMS [m] of the noise response (noise run − noise-free run) at the actuators after 0.1 s."""
    from activemirror.studies.engine.recorder import Recorder
    from activemirror.studies.engine.runner import run_closed_loop
    from activemirror.studies.setup.config import ControllerConfig, HistoryConfig
    from activemirror.studies.setup.study import make_controllers, make_history, with_shaping

    runs = []
    for noisy in (True, False):
        history = make_history(HistoryConfig(kind="step", amplitude_m=1e-6, steps=2, step_s=0.5, seed=seed), fe)
        mirror, attitude = make_controllers(ControllerConfig(noise=noisy, quantization=noisy, seed=seed), fe, 0.5)
        mirror = with_shaping(mirror, 4.0, seed=seed)   # as compare_plants.run_plant
        rec = Recorder(plant.n_actuators, DT, 0.5, decimate=1, n_los=4)
        run_closed_loop(plant, mirror, history, attitude=attitude, recorder=rec, progress=False)
        runs.append(rec.history("displacement_m"))
    x = (runs[0] - runs[1])[400:]
    return float(np.sqrt(np.mean(x**2)))


@pytest.fixture(scope="module")
def noise(coarse):
    from activemirror.exudyn_model import GUYAN_SETTINGS, GuyanPlant
    from activemirror.studies.engine.modal_engine import ModalEngine

    fe, _, gm = coarse
    own = _own_modes(gm)
    plants = {"exact": ModalEngine(own), "delayed": _Delayed(ModalEngine(own), DT / 4),
              "centred": GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=DT / 2)),
              "previous": GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=DT / 2, centred_split=False)),
              "no_next": _WithoutNext(GuyanPlant.from_model(gm, GUYAN_SETTINGS.with_(step_s=DT / 2)))}
    return {k: _noise_rms(p, fe) for k, p in plants.items()}


def test_previous_node_forces_respond_as_the_hold_delayed_by_half_a_step(noise):
    # measured seed 0: previous 5.833 nm, delayed hold 5.864 nm, exact hold 5.279 nm
    assert abs(noise["previous"] / noise["delayed"] - 1) < 0.03
    assert noise["previous"] / noise["exact"] - 1 > 0.06


def test_centred_node_forces_follow_the_exact_hold(noise):
    # without the next held force: measured seed 0: 5.514 nm (+4.4 %); bound (ωh)² at 300 Hz, h = 1/8000 s
    excess = noise["no_next"] / noise["exact"] - 1
    assert abs(excess) < (2 * np.pi * 300 * DT / 2) ** 2
    # about half the lag is left (the sample-end node): at most 60 % of the previous excess (measured 0.42)
    assert excess < 0.6 * (noise["previous"] / noise["exact"] - 1)


def test_next_held_force_brings_the_centred_nodes_closer_to_the_exact_hold(noise):
    # the sample-end node (force + next held force)/2 instead of the force continued; measured seed 0:
    # 5.259 nm (−0.38 %) given the next held force, 5.514 nm (+4.45 %) without: a twelfth of the excess left
    with_next = abs(noise["centred"] / noise["exact"] - 1)
    assert with_next < 0.25 * abs(noise["no_next"] / noise["exact"] - 1)


def _chung_hulbert_pole(omega, h, rho):
    """(frequency error, damping ratio) of generalized-α's principal discrete pole for q̈ + ω²q = 0.

    Reference: J. Chung, G. M. Hulbert, J. Appl. Mech. 60 (1993) 371–375: α_m = (2ρ∞ − 1)/(ρ∞ + 1),
    α_f = ρ∞/(ρ∞ + 1), γ = ½ − α_m + α_f, β = ¼(1 − α_m + α_f)²; the amplification matrix of (q, q̇, q̈) from the
    Newmark updates and the equation of motion at the weighted times; pole s = ln(λ)/h of its complex pair.
    """
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    g, b, k = 0.5 - am + af, 0.25 * (1 - am + af) ** 2, omega**2
    left = np.array([[1, 0, -b * h * h], [0, 1, -g * h], [(1 - af) * k, 0, 1 - am]])
    right = np.array([[1, h, (0.5 - b) * h * h], [0, 1, (1 - g) * h], [-af * k, 0, -am]])
    lam = np.linalg.eigvals(np.linalg.solve(left, right))
    s = np.log(lam[np.argmax(lam.imag)]) / h
    return abs(s) / omega - 1, -s.real / abs(s)


@pytest.mark.parametrize("rho", [0.8, 1.0])
def test_integrator_pole_shift_at_the_ffrf_noise_peak(rho):
    """The integrator step of the FFRF decomposition (module docstring of compare_plants): Exudyn's
    generalized-α moves a 340 Hz mode (the standard FFRF noise peak) to the Chung–Hulbert discrete pole, a
    period elongation of −0.62 % at h = 1/8000 s (ρ∞ = 0.8: −0.6203 %, numerical ζ 1.29e-5; ρ∞ = 1: −0.5880 %,
    no damping; measured agreement 1e-8). The free vibration of one undamped coordinate integrated by Exudyn
    (the Guyan plant's ObjectGenericODE2, the same solver as the FFRF plant) gives the pole by a least-squares
    fit of x_{k+1} = a x_k − b x_{k−1} (the spurious root decays within the first 20 steps)."""
    from activemirror.exudyn_model import GUYAN_SETTINGS, GuyanPlant

    h, omega = DT / 2, 2 * np.pi * 340.0
    plant = GuyanPlant([[1.0]], [[0.0]], [[omega**2]], [[1.0]], np.zeros((1, 3)), [[1.0]], np.zeros((3, 1)),
                       settings=GUYAN_SETTINGS.with_(step_s=h, spectral_radius=rho))
    plant.step(np.array([omega**2 * 1e-6]), np.zeros(3), h)      # one step of force, then free
    x = []
    for _ in range(400):
        plant.step(np.zeros(1), np.zeros(3), h)
        x.append(plant.measure().actuator_displacement[0])
    x = np.array(x[20:])
    a, b = np.linalg.lstsq(np.column_stack([x[1:-1], -x[:-2]]), x[2:], rcond=None)[0]
    r = np.sqrt(b)
    theta = np.arccos(a / (2 * r))
    freq_error, zeta = theta / h / omega - 1, -np.log(r) / theta
    ref_error, ref_zeta = _chung_hulbert_pole(omega, h, rho)
    assert abs(freq_error - ref_error) < 1e-3 * abs(ref_error)
    assert abs(zeta - ref_zeta) < 1e-7
    # the shift is the −(ωh)²/12-like elongation that the docstring's 92 → 76 nm step rests on (0.5–0.7 %)
    assert -0.007 < freq_error < -0.005
