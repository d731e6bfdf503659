"""Python user forces computed once per step where Exudyn's second residual of the step is not used.

In the linear Newton mode (``SolverSettings(newton_tolerance=None)``: one modified-Newton iteration per step on
the Jacobian at rest, no convergence test) Exudyn's Newton loop still evaluates the residual a second time,
after its one update, for a convergence test that mode does not use: the step's result does not depend on it
(``tests/exudyn_model/test_residual_reuse.py``: second evaluations that return other values leave a run the
same bit for bit). :class:`ResidualReuse` wraps the Python ``forceUserFunction`` of every ``ObjectGenericODE2``
of an assembled system (the compiled actuator paths and joints, the system modal damper) so that, in a step the
:class:`~.stepper.Stepper` marks, each function computes at its first call and hands back that result at its
next calls. A step that computes a Jacobian (the first, or one requested) is never marked: its numerical
differentiation calls the functions at perturbed states; outside marked steps every call computes. Exudyn's
own items (the FFRF bodies) are evaluated twice as before.
"""

from __future__ import annotations

__all__ = ["ResidualReuse"]


class ResidualReuse:
    """The wrapped user forces of ``mbs`` and the mark of the current step (module docstring).

    Parameters
    ----------
    mbs : exudyn.MainSystem
        Assembled; its ``ObjectGenericODE2`` items with a Python ``forceUserFunction`` are wrapped in place.

    Attributes
    ----------
    objects : list of int
        The wrapped object numbers.
    """

    def __init__(self, mbs):
        self.step = 0
        self.active = False
        self.objects = []
        for i in range(mbs.systemData.NumberOfObjects()):
            if mbs.GetObject(i).get("objectType") != "GenericODE2":
                continue
            uf = mbs.GetObjectParameter(i, "forceUserFunction")
            if isinstance(uf, dict) and uf.get("type") == "Python" and callable(uf.get("function")):
                mbs.SetObjectParameter(i, "forceUserFunction", self._wrap(uf["function"]))
                self.objects.append(i)

    def _wrap(self, function):
        last = [-1, None]          # (step of the stored result, result)

        def force(mbs_, t, item, q, q_t):
            if self.active and last[0] == self.step:
                return last[1]
            out = function(mbs_, t, item, q, q_t)
            last[0], last[1] = self.step, out
            return out

        return force

    def begin_step(self, reuse: bool) -> None:
        """A new step; ``reuse``: its later calls may hand back the first call's result."""
        self.step += 1
        self.active = bool(reuse)

    def end(self) -> None:
        """Outside the marked steps: every call computes."""
        self.active = False
