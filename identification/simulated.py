"""Simulated identification process (§9): settled-end averages of a closed-loop run without feedforward.

:class:`SettledAverages` is a recorder for any closed-loop runner that calls ``begin_step(index, t0, target)``,
``sample(t, cmd, torque, meas)`` (or ``sample_block(block)`` for many samples at once), ``end_step()`` and
``close(complete)`` — the protocol of
``activemirror.studies.engine.runner.run_closed_loop`` — so this module needs neither the runner nor the controller::

    rec = SettledAverages(n_act, dt, step_s, settle_fraction=0.5)
    run_closed_loop(plant, mirror_without_feedforward, history, attitude=attitude, recorder=rec)
    data = rec.steady_data()
    estimate = identify_ldl(data.p_bar_m, data.f_bar_n)

Per step it averages, over the last ``n`` samples of eq. (103), the position the local unit *measures*
(``cmd.measured_m``: sensor noise, filter and quantization included) and the force it commands
(``cmd.force_n``) — the two numbers a DSP can send to the supervisor (§9).  With ``keep_samples=True`` it also
keeps the settled samples, from which :meth:`SettledAverages.noise` extracts ``σ_p`` and ``σ_F`` of a
reference run at constant command (§9, first two bullets) for the static-response approach.
"""

from __future__ import annotations

import logging

import numpy as np

from activemirror.errors import IdentificationError
from activemirror.identification.static_response import NoiseModel, SteadyData, n_averaged

__all__ = ["SettledAverages"]

logger = logging.getLogger(__name__)


class SettledAverages:
    """Recorder of the settled-end averages of every command step (duck-typed runner recorder).

    Parameters
    ----------
    n_act : int
        Number of actuators.
    dt : float
        Control sample period [s].
    step_s : float
        Command step length ``dt_cmd`` [s].
    settle_fraction : float
        ``y`` of eq. (103): the first ``y`` of each step is left to settle, the rest averaged.
    keep_samples : bool
        Also keep the settled samples (memory ``2 n n_act`` floats per step) for :meth:`noise`.
    """

    def __init__(self, n_act: int, dt: float, step_s: float, settle_fraction: float, *,
                 keep_samples: bool = False):
        self.n_act = int(n_act)
        self.per_step = int(round(step_s / dt))
        self.n_avg = n_averaged(step_s, 1.0 / dt, settle_fraction)
        self._start = self.per_step - self.n_avg
        self._mid = self._start + self.n_avg // 2  # first sample of the window's second half
        self.keep_samples = keep_samples
        self._req, self._p, self._f, self._drift = [], [], [], []
        self._samples_p, self._samples_f = [], []
        self.complete = False

    def begin_step(self, index: int, t0: float, target_m: np.ndarray) -> None:
        self._req.append(np.array(target_m, dtype=float))
        self._i = 0
        self._psum = np.zeros(self.n_act)
        self._fsum = np.zeros(self.n_act)
        self._pfirst = np.zeros(self.n_act)  # positions summed over the window's first half
        self._kept_p, self._kept_f = [], []

    def sample(self, t: float, cmd, torque: np.ndarray, meas) -> None:
        if self._i >= self._start:
            self._psum += cmd.measured_m
            self._fsum += cmd.force_n
            if self._i < self._mid:
                self._pfirst += cmd.measured_m
            if self.keep_samples:
                self._kept_p.append(np.array(cmd.measured_m, dtype=float))
                self._kept_f.append(np.array(cmd.force_n, dtype=float))
        self._i += 1

    def rows_kept(self, m: int) -> np.ndarray:
        """None of the next ``m`` samples is kept for its attitude or LOS outputs (bool (m,), all False).

        A fused runner may then skip those outputs; the averages use only ``measured_m`` and ``force_n``.
        """
        return np.zeros(int(m), dtype=bool)

    def sample_block(self, block) -> None:
        """Consecutive samples at once (a fused runner's block: ``measured_m``, ``force_n`` (m, n_act), ``len``).

        The same sums as :meth:`sample` called for each row.
        """
        m = len(block)
        lo = max(self._start - self._i, 0)
        if lo < m:
            p, f = np.asarray(block.measured_m)[lo:], np.asarray(block.force_n)[lo:]
            self._psum += p.sum(axis=0)
            self._fsum += f.sum(axis=0)
            self._pfirst += p[:max(self._mid - self._i - lo, 0)].sum(axis=0)
            if self.keep_samples:
                self._kept_p.extend(np.array(p, dtype=float))
                self._kept_f.extend(np.array(f, dtype=float))
        self._i += m

    def end_step(self) -> None:
        count = self._i - self._start
        if count < 1:
            raise IdentificationError(f"a command step had {self._i} samples, fewer than the "
                                      f"{self.per_step - self.n_avg} settling ones: nothing averaged")
        self._p.append(self._psum / count)
        self._f.append(self._fsum / count)
        first, second = self.n_avg // 2, self.n_avg - self.n_avg // 2
        self._drift.append((self._psum - self._pfirst) / second - self._pfirst / max(first, 1))
        if self.keep_samples:
            self._samples_p.append(np.array(self._kept_p))
            self._samples_f.append(np.array(self._kept_f))

    def close(self, complete: bool = True) -> None:
        self.complete = bool(complete)
        if not complete:
            logger.warning("closed-loop run ended early: %d complete steps averaged", len(self._p))

    @property
    def n_steps(self) -> int:
        """Completed command steps."""
        return len(self._p)

    def steady_data(self) -> SteadyData:
        """Commands, averaged measured positions [m] and commanded forces [N] of the completed steps."""
        n = self.n_steps
        return SteadyData(np.array(self._req[:n]).reshape(n, self.n_act), np.array(self._p).reshape(n, self.n_act),
                          np.array(self._f).reshape(n, self.n_act))

    def window_drift(self) -> np.ndarray:
        """Per step, mean measured position over the second half of the averaging window minus the first [m].

        ``(n_steps, n_act)``.  Settled data with white measurement noise give a standard deviation of about
        ``2 σ_p / sqrt(n)`` (the two half-window means); motion still ringing in the window (a lightly damped
        mode excited by the command, §9) gives much more.  The supervisor can compute it from the same samples.
        """
        return np.array(self._drift).reshape(self.n_steps, self.n_act)

    def noise(self) -> NoiseModel:
        """``σ_p``, ``σ_F`` about each step's own mean over its settled samples, RMS over steps and actuators.

        Use it on a reference run with a constant command; the quantization is inside these ``σ`` (``lsb = 0``).
        """
        if not self.keep_samples or not self._samples_p:
            raise IdentificationError("noise() needs keep_samples=True and at least one completed step")
        if self.n_avg < 2:
            raise IdentificationError("noise() needs at least two settled samples per step")
        vp = np.mean([np.var(s, axis=0, ddof=1).mean() for s in self._samples_p])
        vf = np.mean([np.var(s, axis=0, ddof=1).mean() for s in self._samples_f])
        return NoiseModel(float(np.sqrt(vp)), float(np.sqrt(vf)))
