"""Concurrent spectrum slicing (rounds of two slices) against an analytically known plate spectrum.

The spectrum is that of simply supported thin plates, λ_mn = (D/ρh)·π⁴·((m/a)² + (n/b)²)² (Leissa, *Vibration
of Plates*, NASA SP-160, 1969, eq. 4.20): a rectangular plate (density per Hz roughly constant, like the
mirrors' bending modes) plus a square one, whose λ_mn = λ_nm are exact double roots, plus six rigid-body
roots. A fake slice solver returns the n roots nearest the shift, as MYSTRAN's shift-invert Lanczos does
(checked on the standard model: the 100/150/300 roots of a slice are exactly the nearest ones).
"""

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from activemirror.fem_import.reference.eigen import sliced_modes
from activemirror.fem_import.results import ModalResult

#: 1 mm Zerodur (E = 90.3 GPa, ν = 0.243, ρ = 2530 kg/m³): D/(ρh) [m⁴/s²]
_D_RHO_H = 90.3e9 * 1e-3**3 / (12 * (1 - 0.243**2)) / (2530.0 * 1e-3)
_CUTOFF_HZ = 400.0


def _plate_roots(a: float, b: float, k: int = 80) -> np.ndarray:
    m, n = np.meshgrid(np.arange(1, k + 1), np.arange(1, k + 1))
    return (_D_RHO_H * np.pi**4 * ((m / a) ** 2 + (n / b) ** 2) ** 2).ravel()


def _spectrum(cluster: bool = False) -> np.ndarray:
    # 4.0 × 2.9 m (about the mirrors' area) and 2 × 2 m: some 1800 roots below the cut-off
    lam = np.concatenate([np.zeros(6), _plate_roots(4.0, 2.9), _plate_roots(2.0, 2.0)])
    if cluster:  # a dense band (e.g. 120 nearly identical actuator-body modes) the density estimate cannot see
        lam = np.concatenate([lam, (2 * np.pi * np.linspace(215.0, 215.5, 120)) ** 2])
    lam = np.sort(lam)
    assert np.sqrt(lam[-1]) / (2 * np.pi) > 2 * _CUTOFF_HZ  # the k×k modes reach well past the cut-off
    return lam


class _Solver:
    """The n roots nearest σ; records the threads and the order in which slices finish.

    With ``reverse=True`` the first slice of a round waits for the next-planned one to finish first (if it
    starts within 0.2 s: it is not there in a round of one), so the results arrive in the opposite order of
    the plan.
    """

    def __init__(self, lam, reverse=False):
        self.lam, self.reverse = lam, reverse
        self.started, self.finished = {}, {}
        self.order, self.active, self.peak = [], 0, 0
        self.lock = threading.Lock()

    def _event(self, table, index):
        with self.lock:
            return table.setdefault(index, threading.Event())

    def __call__(self, n, sigma, index):
        with self.lock:
            self.active += 1
            self.peak = max(self.peak, self.active)
            first_of_round = index == 0 or (index - 1 in self.finished and self.finished[index - 1].is_set())
        self._event(self.started, index).set()
        if self.reverse and first_of_round and self._event(self.started, index + 1).wait(0.2):
            self._event(self.finished, index + 1).wait(5.0)
        s = -1.0 if sigma is None else sigma
        pick = np.sort(np.argsort(np.abs(self.lam - s), kind="stable")[:n])
        shapes = np.zeros((pick.size, 1, 6))
        shapes[:, 0, 0] = pick
        result = ModalResult(eigenvalues=self.lam[pick], point_ids=np.array([1]),
                             point_types=np.array([1], dtype=np.int8), shapes=shapes, normalization="mass",
                             generalized_mass=None, frame="basic", source=f"slice{index}")
        with self.lock:
            self.order.append(index)
            self.active -= 1
        self._event(self.finished, index).set()
        return result, None


def _solve(lam, workers=2, reverse=False, max_slices=60, n=80):
    solver = _Solver(lam, reverse)
    joined, runs = sliced_modes(solver, cutoff_hz=_CUTOFF_HZ, n_per_slice=n, max_slices=max_slices, budget_s=1e9,
                                workers=workers)
    return joined, runs, solver


def _assert_every_root_once(joined, lam):
    index = joined.shapes[:, 0, 0].astype(int)
    np.testing.assert_array_equal(index, np.arange(index.size))  # contiguous from the lowest, none twice
    np.testing.assert_array_equal(joined.eigenvalues, lam[index])
    assert joined.eigenvalues[-1] >= (2 * np.pi * _CUTOFF_HZ) ** 2


def test_two_workers_find_every_plate_root_exactly_once():
    lam = _spectrum()
    joined, runs, solver = _solve(lam)
    _assert_every_root_once(joined, lam)
    rounds = [r.round for r in runs]
    assert max(rounds.count(k) for k in set(rounds)) == 2 and len(set(rounds)) < len(runs)  # rounds of two
    assert solver.peak <= 2
    # exact double roots of the square plate are both kept
    doubles = np.flatnonzero(np.diff(joined.eigenvalues) == 0)
    assert doubles.size > 10


def test_result_does_not_depend_on_completion_order():
    lam = _spectrum()
    forward, runs_f, solver_f = _solve(lam)
    backward, runs_b, solver_b = _solve(lam, reverse=True)
    assert solver_b.order != sorted(solver_b.order)  # slices did finish out of plan order
    assert solver_b.peak == 2  # two slices ran at once
    assert [r.sigma for r in runs_f] == [r.sigma for r in runs_b]
    np.testing.assert_array_equal(forward.eigenvalues, backward.eigenvalues)
    np.testing.assert_array_equal(forward.shapes, backward.shapes)


def test_workers_change_the_slices_not_the_roots():
    lam = _spectrum()
    one, runs_1, _ = _solve(lam, workers=1)
    two, runs_2, _ = _solve(lam, workers=2)
    cut = (2 * np.pi * _CUTOFF_HZ) ** 2
    np.testing.assert_array_equal(one.eigenvalues[one.eigenvalues <= cut], two.eigenvalues[two.eigenvalues <= cut])
    assert runs_2[-1].round + 1 < len(runs_1)  # fewer rounds than sequential slices


def test_a_dense_cluster_is_filled_by_a_gap_slice():
    """120 roots in 0.5 Hz make the slice that meets them fall short of the next planned one: a gap slice
    (a shift below one already run) fills the hole and the roots are still found exactly once."""
    lam = _spectrum(cluster=True)
    joined, runs, _ = _solve(lam)
    _assert_every_root_once(joined, lam)
    sigmas = [r.sigma for r in runs]
    assert any(s < max(sigmas[:k]) for k, s in enumerate(sigmas) if k), "no gap-filling slice was needed"


@pytest.mark.parametrize("workers", [1, 2])
def test_max_slices_ends_the_search_with_contiguous_roots(workers):
    lam = _spectrum()
    joined, runs, _ = _solve(lam, workers=workers, max_slices=5)
    assert len(runs) == 5
    index = joined.shapes[:, 0, 0].astype(int)
    np.testing.assert_array_equal(index, np.arange(index.size))
    assert joined.eigenvalues[-1] < (2 * np.pi * _CUTOFF_HZ) ** 2


def test_mystran_slicer_writes_one_deck_at_a_time(monkeypatch, tmp_path):
    """The reference deck writer edits one shared BDF while it writes a deck (deck._extra_cards): two slices
    of a round must not write their decks at once, while their solver runs may overlap."""
    from activemirror.fem_import.reference import eigen

    lam = _spectrum()
    state = {"writing": 0, "most_writing": 0, "solving": 0, "most_solving": 0}
    lock = threading.Lock()

    def deck_for(n, sigma):
        with lock:
            state["writing"] += 1
            state["most_writing"] = max(state["most_writing"], state["writing"])
        threading.Event().wait(0.01)
        with lock:
            state["writing"] -= 1
        return f"{n} {sigma}"

    partner = threading.Barrier(2, timeout=0.3)

    def fake_run(text, *, name, timeout_s):
        with lock:
            state["solving"] += 1
            state["most_solving"] = max(state["most_solving"], state["solving"])
        try:
            partner.wait()  # both slices of a round are inside the solver at once
        except threading.BrokenBarrierError:
            partner.reset()  # a round of one slice
        with lock:
            state["solving"] -= 1
        n, sigma = text.split()
        return SimpleNamespace(op2=(int(n), None if sigma == "None" else float(sigma)), wall_s=0.0, from_cache=False)

    def fake_read(request):
        n, sigma = request
        return _Solver(lam)(n, sigma, 0)[0]

    monkeypatch.setattr(eigen, "run_mystran", fake_run)
    monkeypatch.setattr(eigen, "read_op2_modes", fake_read)
    solve = eigen.mystran_slicer(deck_for, name="plate", timeout_s=1.0)
    joined, runs = sliced_modes(solve, cutoff_hz=_CUTOFF_HZ, n_per_slice=80, max_slices=9, budget_s=1e9, workers=2)
    assert state["most_writing"] == 1 and state["most_solving"] == 2
    assert len(runs) == 9


def test_standard_preset_plan_reaches_1000_hz_on_the_standard_spectrum():
    """Replay the standard preset's slicing (roots per slice, workers, max_slices) on the real spectrum of
    the standard model (data/standard_spectrum.txt: 3921 roots to 1190 Hz, with the petals' near-double roots
    and the density falling above 400 Hz where the mesh runs out of modes): every root up to 1000 Hz once,
    within max_slices, in rounds of two."""
    from pathlib import Path

    from activemirror.fem_import.reference.params import reference_params

    lam = np.loadtxt(Path(__file__).parent / "data" / "standard_spectrum.txt")
    s = reference_params("standard").solve
    solver = _Solver(lam)
    joined, runs = sliced_modes(solver, cutoff_hz=s.cutoff_hz, n_per_slice=s.n_modes, max_slices=s.max_slices,
                                budget_s=1e9, workers=s.workers)
    index = joined.shapes[:, 0, 0].astype(int)
    np.testing.assert_array_equal(index, np.arange(index.size))
    assert joined.eigenvalues[-1] >= (2 * np.pi * s.cutoff_hz) ** 2
    assert np.count_nonzero(joined.eigenvalues <= (2 * np.pi * s.cutoff_hz) ** 2) == 3812
    assert len(runs) < s.max_slices
    assert runs[-1].round + 1 <= 0.55 * len(runs)  # nearly every round ran two slices
