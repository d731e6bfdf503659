r"""The frequency check of the linearized Exudyn system against the finite-element modes.

The free-floating Exudyn system is linearized at rest (:func:`~.plant.linearized_system`, the
Euler-parameter constraints projected out, :func:`~.plant.linearized_modes`) and its lowest modes are named by
their strain energy (:func:`~.modes.name_modes`). The check: six rigid-body modes (below ``rigid_below_hz``),
the first ``n_elastic`` elastic frequencies within ``tolerance`` of the FE model's (e.g. MYSTRAN SOL 103 of the
full model: ``FEModel.modes.frequencies_hz``), and the hinge and spike modes identified by name.
:func:`linearized_check` returns the numbers as a :class:`LinearizedCheck` (for tests and for
``benchmarks/bench_exudyn.py``).

The window of the first ``n_elastic`` modes can cut a close pair of modes in two (on the standard reference
model the spike bending pair straddles the 30-mode window; ``docs/design/exudyn.md`` §9.8). The modes just
above the window (``n_beyond``) are therefore named as well and reported, with the FE frequency of the same
index, but not compared against the tolerance.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from activemirror.errors import ConfigError
from activemirror.exudyn_model.modes import name_modes
from activemirror.exudyn_model.plant import linearized_modes

__all__ = ["LinearizedCheck", "linearized_check", "reference_hinge_joints"]

logger = logging.getLogger(__name__)

#: Rigid-body modes expected in a free-floating system.
N_RIGID = 6


@dataclass(frozen=True)
class LinearizedCheck:
    """The linearized Exudyn system's modes against the FE modes.

    Attributes
    ----------
    rigid_hz : (6,) float64
        The six lowest frequencies [Hz] (rigid-body modes, numerically near zero).
    elastic_hz, fe_hz : (n,) float64
        The first n elastic frequencies [Hz] of the Exudyn system and of the FE model.
    names : tuple of str
        Name of each elastic mode (``"joint:<name>"``, ``"body:<name>"``, ``"actuators"``).
    hinge_hz, spike_hz : (k,) float64
        Elastic frequencies [Hz] among the first n named after a hinge joint / the spike body.
    tolerance : float
        Allowed relative frequency error [-].
    rigid_below_hz : float
        Rigid-body mode threshold [Hz].
    beyond_hz, beyond_fe_hz : (b,) float64
        The next b elastic frequencies [Hz] after the first n (Exudyn, FE of the same index): named, not checked.
    beyond_names : tuple of str
        Their names.
    hinge_beyond_hz, spike_beyond_hz : (k,) float64
        Frequencies [Hz] among ``beyond_hz`` named after a hinge joint / the spike body.
    """

    rigid_hz: np.ndarray
    elastic_hz: np.ndarray
    fe_hz: np.ndarray
    names: tuple
    hinge_hz: np.ndarray
    spike_hz: np.ndarray
    tolerance: float
    rigid_below_hz: float
    beyond_hz: np.ndarray
    beyond_fe_hz: np.ndarray
    beyond_names: tuple
    hinge_beyond_hz: np.ndarray
    spike_beyond_hz: np.ndarray

    @property
    def relative_error(self) -> np.ndarray:
        """(n,) elastic_hz / fe_hz − 1 [-]."""
        return self.elastic_hz / self.fe_hz - 1.0

    @property
    def max_relative_error(self) -> float:
        """Largest |relative error| of the first n elastic frequencies [-]."""
        return float(np.max(np.abs(self.relative_error)))

    @property
    def passed(self) -> bool:
        """Six rigid modes, every elastic frequency within the tolerance, hinge and spike modes found."""
        return bool(np.all(self.rigid_hz < self.rigid_below_hz) and self.max_relative_error < self.tolerance
                    and self.hinge_hz.size > 0 and self.spike_hz.size > 0)

    def _beyond(self, hz: np.ndarray, label: str) -> str:
        """'; k more <label> modes beyond the first n: elastic mode i x Hz (FE y Hz), ...' or ''."""
        if hz.size == 0:
            return ""
        n = self.elastic_hz.size
        idx = [int(np.flatnonzero(self.beyond_hz == f)[0]) for f in hz]
        items = ", ".join(f"elastic mode {n + 1 + i} {self.beyond_hz[i]:.4g} Hz (FE {self.beyond_fe_hz[i]:.4g} Hz)"
                          for i in idx)
        return f" (+{hz.size} {label} beyond the first {n}, not checked: {items})"

    def summary(self) -> str:
        """One line for a benchmark or a log: the checked window, and the named modes just beyond it."""
        spikes = ", ".join(f"{f:.4g}" for f in self.spike_hz)
        return (f"rigid ≤ {self.rigid_hz.max():.2g} Hz; first {self.elastic_hz.size} elastic within "
                f"{100 * self.max_relative_error:.3f} % of FE (tolerance {100 * self.tolerance:g} %); "
                f"{self.hinge_hz.size} hinge modes {self.hinge_hz.min(initial=np.inf):.3g}–"
                f"{self.hinge_hz.max(initial=-np.inf):.3g} Hz{self._beyond(self.hinge_beyond_hz, 'hinge')}, "
                f"{self.spike_hz.size} spike modes [{spikes}] Hz{self._beyond(self.spike_beyond_hz, 'spike')}; "
                f"{'pass' if self.passed else 'FAIL'}")


def reference_hinge_joints(structure) -> tuple[str, ...]:
    """Names of the hinge joints: those of kind ``"hinge"`` and, in a reference structure (where the hinge
    CBUSHes are ``"interface"`` joints), those joining a ``petal_backplane*`` body to ``central_backplane``."""
    names = [b.name for b in structure.bodies]
    out = []
    for j in structure.joints:
        pair = {names[j.body_a], names[j.body_b]}
        if j.kind == "hinge" or ("central_backplane" in pair and any(n.startswith("petal_backplane") for n in pair)):
            out.append(j.name)
    return tuple(out)


def linearized_check(plant, fe_frequencies_hz, *, n_elastic: int = 30, tolerance: float = 0.01,
                     rigid_below_hz: float = 0.05, hinge_joints=None, spike_body: str = "spike",
                     matrices=None, n_beyond: int = 8) -> LinearizedCheck:
    """The frequency check of an :class:`~.plant.ExudynPlant` at rest against FE frequencies (module docstring).

    Parameters
    ----------
    plant : ExudynPlant
        At its initial state (undeformed, at rest).
    fe_frequencies_hz : (m,) array_like
        FE frequencies [Hz], ascending, the six rigid-body modes first (``FEModel.modes.frequencies_hz``).
    n_elastic : int
        Elastic modes compared.
    tolerance : float
        Relative frequency tolerance [-] (the requirement: 1 %).
    rigid_below_hz : float
        [Hz] below which a mode counts as rigid.
    hinge_joints : sequence of str, optional
        Hinge joint names (default :func:`reference_hinge_joints`).
    spike_body : str
        Name of the spike body.
    matrices : tuple, optional
        The result of :func:`~.plant.linearized_system` for ``plant`` (saves the Jacobian).
    n_beyond : int
        Elastic modes after the first ``n_elastic`` also named and reported (at most as many as the FE model has
        beyond them), so that a pair cut by the window shows (module docstring); not checked.

    Raises
    ------
    ConfigError
        If the FE model has fewer than ``6 + n_elastic`` frequencies.
    """
    fe_hz = np.asarray(fe_frequencies_hz, float)
    if fe_hz.size < N_RIGID + n_elastic:
        raise ConfigError(f"linearized_check: the FE model has {fe_hz.size} frequencies, {N_RIGID + n_elastic} "
                          f"needed (6 rigid + n_elastic = {n_elastic}); lower n_elastic or keep more FE modes")
    n = N_RIGID + n_elastic
    n_all = n + max(0, min(int(n_beyond), fe_hz.size - n))
    w2, vec = linearized_modes(plant.exu, plant.mbs, plant.stepper.simulation_settings, n_all, matrices=matrices)
    f = np.sqrt(np.abs(w2)) / (2 * np.pi)
    names = name_modes(plant, vec, f, rigid_below_hz=rigid_below_hz)[N_RIGID:]
    hinges = set(reference_hinge_joints(plant.structure) if hinge_joints is None else hinge_joints)
    elastic = f[N_RIGID:]
    is_hinge = np.array([m.startswith("joint:") and m[6:] in hinges for m in names], dtype=bool)
    is_spike = np.array([m == f"body:{spike_body}" for m in names], dtype=bool)
    w = n_elastic
    check = LinearizedCheck(rigid_hz=f[:N_RIGID], elastic_hz=elastic[:w], fe_hz=fe_hz[N_RIGID:n],
                            names=tuple(names[:w]), hinge_hz=elastic[:w][is_hinge[:w]],
                            spike_hz=elastic[:w][is_spike[:w]], tolerance=float(tolerance),
                            rigid_below_hz=float(rigid_below_hz), beyond_hz=elastic[w:], beyond_fe_hz=fe_hz[n:n_all],
                            beyond_names=tuple(names[w:]), hinge_beyond_hz=elastic[w:][is_hinge[w:]],
                            spike_beyond_hz=elastic[w:][is_spike[w:]])
    logger.info("linearized check: %s", check.summary())
    return check
