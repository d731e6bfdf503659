"""Advance an Exudyn system step by step with one persistent implicit solver.

``SolveSteps`` requests a new Jacobian at every call (``docs/design/exudyn.md`` §6), so a plant advanced
sample by sample cannot call it per sample. :class:`Stepper` initializes the generalized-α solver once and
then runs Exudyn's own step sequence (``InitializeStep`` → ``DiscontinuousIteration`` → ``FinishStep``) for as
many steps of the fixed size h as asked; the modified-Newton Jacobian is kept across calls. A PreStep user
function registered on the system is called by ``InitializeStep`` as usual (``docs/design/exudyn.md`` §9.2).
In the linear Newton mode the Python user forces are computed once per step (:mod:`.residual_reuse`) where
``settings.reuse_user_forces`` asks for it.
"""

from __future__ import annotations

import logging

from activemirror.errors import UnstableLoopError
from activemirror.exudyn_model._exudyn import SolverError
from activemirror.exudyn_model.residual_reuse import ResidualReuse
from activemirror.exudyn_model.settings import SolverSettings, apply_settings

__all__ = ["Stepper"]

logger = logging.getLogger(__name__)

_HORIZON_STEPS = 10**12


class Stepper:
    """Fixed-step implicit integration of ``mbs`` (module docstring).

    Parameters
    ----------
    exu : module
    mbs : exudyn.MainSystem
        Assembled.
    settings : SolverSettings
    """

    def __init__(self, exu, mbs, settings: SolverSettings):
        self.exu, self.mbs, self.settings = exu, mbs, settings
        self.h = settings.step_s
        self.simulation_settings = apply_settings(exu, settings)
        ti = self.simulation_settings.timeIntegration
        # Exudyn cannot set the start-of-step algorithmic accelerations from Python, so a modified-Newton
        # *restart* (which rewinds to the start of the step) would use stale ones in the manual step loop:
        # never restart, update the Jacobian in place instead (after maxModifiedNewtonIterations).
        ti.newton.modifiedNewtonContractivity = 1.0e30
        ti.newton.maxModifiedNewtonIterations = 6
        ti.newton.maxModifiedNewtonRestartIterations = 100
        ti.newton.maxIterations = 50
        ti.numberOfSteps = _HORIZON_STEPS
        ti.endTime = _HORIZON_STEPS * self.h
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.steps = 0
        self._initialized = False
        # the second residual of a step is unused in the linear mode only (module docstring of .residual_reuse)
        linear = settings.newton_tolerance is None
        reuse = ResidualReuse(mbs) if linear and getattr(settings, "reuse_user_forces", True) else None
        self.reuse = reuse if reuse is not None and reuse.objects else None

    def initialize(self) -> None:
        """(Re)start from the system's initial state at t = 0 (computes the first Jacobian on the next step)."""
        s = self.simulation_settings
        if not self.solver.InitializeSolver(self.mbs, s):
            raise UnstableLoopError("Exudyn could not initialize the solver: " + self.solver.GetErrorString())
        it = self.solver.it
        it.currentStepSize = self.h
        it.maxStepSize = self.h
        it.currentStepIndex = 1
        self.solver.conv.jacobianUpdateRequested = True
        self.steps = 0
        self._initialized = True

    @property
    def time(self) -> float:
        """Current time k·h [s]."""
        return self.steps * self.h

    def advance(self, n_steps: int) -> None:
        """Integrate ``n_steps`` steps of h.

        Raises
        ------
        UnstableLoopError
            If Newton fails to converge (the state diverged or the step is far too large).
        """
        if not self._initialized:
            self.initialize()
        solver, mbs, s = self.solver, self.mbs, self.simulation_settings
        it = solver.it
        reuse = self.reuse
        try:
            for _ in range(n_steps):
                # no start-of-step copy from Python (sd.SetSystemState(sd.GetSystemState(current), StartOfStep)):
                # Exudyn's own step sequence keeps the start-of-step state (docs/design/exudyn.md §9.2;
                # tests/exudyn_model/test_controller_hook.py: equal to SolveSteps)
                solver.InitializeStep(mbs, s)
                if reuse is not None:       # never in a step that computes a Jacobian
                    reuse.begin_step(not solver.conv.jacobianUpdateRequested)
                try:
                    converged = solver.DiscontinuousIteration(mbs, s)
                except SolverError as err:    # e.g. a singular Jacobian once the state has diverged
                    raise UnstableLoopError(f"Exudyn's solver stopped at t = {self.time + self.h:.6g} s (h = "
                                            f"{self.h} s): {err}; the response diverged or h is too large") from err
                if not converged:
                    raise UnstableLoopError(f"Exudyn Newton iteration failed at t = {self.time + self.h:.6g} s "
                                            f"(h = {self.h} s): {solver.GetErrorString() or 'no convergence'}; the "
                                            "response diverged, h is too large, or the Newton tolerance "
                                            f"{s.timeIntegration.newton.absoluteTolerance:g} is below the round-off "
                                            "level of the residual (use 1e-5 … 1e-4)")
                solver.FinishStep(mbs, s)
                it.currentStepIndex += 1
                self.steps += 1
        finally:
            if reuse is not None:
                reuse.end()
        it.startTime = self.steps * self.h         # keep t = startTime + index · h exact over long runs
        it.currentStepIndex = 1

    def jacobian_count(self) -> int:
        """Jacobians computed since :meth:`initialize`."""
        return int(self.solver.it.newtonJacobiCount)

    def solve_steps(self, n_steps: int) -> None:
        """Integrate ``n_steps`` steps in one ``SolveSteps`` call (one new Jacobian; PreStep-driven runs)."""
        if not self._initialized:
            self.initialize()
        if self.reuse is not None:
            self.reuse.end()        # SolveSteps' steps are not marked: every evaluation computes
        s = self.simulation_settings
        it = self.solver.it
        t0 = self.steps * self.h
        t_end = (self.steps + n_steps) * self.h
        # SolveSteps counts its step index from 0 and computes t = startTime + index · h
        it.startTime = t0
        s.timeIntegration.endTime = t_end
        it.endTime = t_end
        ok = self.solver.SolveSteps(self.mbs, s)
        s.timeIntegration.endTime = _HORIZON_STEPS * self.h
        done = int(round((it.currentTime - t0) / self.h))
        self.steps += done
        it.startTime = self.steps * self.h   # the manual loop continues from here with index 1
        it.currentStepIndex = 1
        it.currentStepSize = self.h
        if not ok:
            raise UnstableLoopError(f"Exudyn SolveSteps failed before t = {t_end:.6g} s: {self.solver.GetErrorString()}")
