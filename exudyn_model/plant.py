r"""The Exudyn FFRF plant: the :class:`~activemirror.plant.Plant` protocol on a multibody system.

Two ways to run it:

* **runner-driven** (``activemirror.studies.engine.runner``): :meth:`ExudynPlant.step_split` advances one
  control sample, the held force over the delay τ and the new one over the rest, in ``dt / h`` integrator
  steps with centred node forces (:func:`~.settings.split_pieces`); :meth:`ExudynPlant.step` advances ``dt``
  with actuator forces [N] and attitude torques [N·m] held; :meth:`ExudynPlant.measure` returns the
  :class:`~activemirror.plant.Measurement` at the current time;
* **PreStep controller hook** (:meth:`ExudynPlant.run_controlled`, study §7, Fig. 4a): Exudyn integrates the
  run and calls the discrete mirror controller once per control sample from ``mbs.SetPreStepUserFunction``,
  in the persistent step loop of :class:`~.stepper.Stepper` (or one ``SolveSteps`` call); the forces reach
  the integrator as :meth:`ExudynPlant.step_split` gives them; the attitude controller runs every
  ``attitude.dt``.

Actuator forces act equal and opposite on mirror (+) and back-plane (−) along the actuator axis: compiled
paths (:mod:`.paths`, default), one force vector (:mod:`.actuation`) or each connector's spring offset
(:mod:`.connectors`). The attitude torque acts on the bus, body-fixed, about the principal axes (§6). All
outputs are exact functions of the state (:mod:`.system`). The linear analysis at rest is here too:
:func:`linearized_system`, :func:`linearized_damping`, :func:`linearized_modes`, :func:`damped_modes`.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.actuation import ActuatorLoads
from activemirror.exudyn_model.connectors import actuator_offset
from activemirror.exudyn_model.joint_motion import joint_motion
from activemirror.exudyn_model.settings import SolverSettings, split_pieces, steps_per
from activemirror.exudyn_model.stepper import Stepper
from activemirror.exudyn_model.structure import Structure
from activemirror.exudyn_model.system import build_system
from activemirror.plant import Measurement

__all__ = ["ExudynPlant", "linearized_damping", "linearized_modes", "linearized_system", "damped_modes",
           "massive_basis", "MASSLESS_TOL"]

logger = logging.getLogger(__name__)


def _sample_forces(cmd, n_delay: int, n_sub: int, centred: bool) -> dict:
    """``{r: force}``: the node force [N] from step ``r`` of a sample of ``n_sub`` steps on (Fig. 4a).

    The pieces of :func:`~.settings.split_pieces` for a delay of ``n_delay`` steps, the next sample's held force
    from ``cmd.force_next_held_n`` where the command has one; ``cmd.force_n`` throughout without a delay.
    """
    if not n_delay:
        return {0: cmd.force_n}
    forces, r = {}, 0
    for f, steps in split_pieces(cmd.force_held_n, cmd.force_n, n_delay, n_sub,
                                 next_force=getattr(cmd, "force_next_held_n", None), centred=centred):
        forces[r] = f
        r += steps
    return forces


class ExudynPlant:
    """Free-floating Exudyn multibody plant of a :class:`~.structure.Structure` (module docstring).

    Parameters
    ----------
    structure : Structure
    settings : SolverSettings
    angular_velocity : (3,) [rad/s]
        Initial rigid rotation rate of the whole satellite (e.g. for the invariance check).
    about : (3,) [m], optional
        Centre of that initial rotation.
    measure_joints : bool
        Measure the relative motion of every joint (:attr:`~activemirror.plant.Measurement.joint_motion`,
        :func:`~.joint_motion.joint_motion`), in the order of :attr:`joint_names`.

    Attributes
    ----------
    joint_names : tuple of str
        The measured joints (``structure.joints`` names; empty without ``measure_joints``).
    """

    def __init__(self, structure: Structure, settings: SolverSettings | None = None, *,
                 angular_velocity=(0.0, 0.0, 0.0), about=None, measure_joints: bool = False):
        self.settings = settings or SolverSettings()
        self.structure = structure
        self.system = build_system(structure, fast_module=self.settings.fast_module,
                                   angular_velocity=angular_velocity, about=about,
                                   rotation_parameters=self.settings.rotation_parameters,
                                   actuator_input=self.settings.actuator_input,
                                   rigid_marker_nodes=self.settings.rigid_marker_nodes,
                                   actuator_paths=self.settings.actuator_paths,
                                   compiled_measurement=self.settings.compiled_measurement,
                                   compiled_joints=self.settings.compiled_joints)
        self.exu, self.mbs = self.system.exu, self.system.mbs
        self._loads = ActuatorLoads(self.system) if self.system.load_object is not None else None
        self.stepper = Stepper(self.exu, self.mbs, self.settings)
        self.n_actuators = structure.actuators.n
        self.n_los = len(structure.los)
        self.joint_names = tuple(j.name for j in structure.joints) if measure_joints else ()
        self._axis = np.asarray(structure.actuators.axis, float)
        self._k_axial = float(structure.actuators.k_axial)
        if self.system.paths is None and self.system.load_object is None and not self._k_axial > 0:
            raise ConfigError("actuator_input = 'offset' needs actuator paths with k_axial > 0 (the force enters "
                              "through the spring offset); these actuators are bare force pairs: use the compiled "
                              "paths or actuator_input = 'vector'")
        self._body_fixed = structure.actuators.formulation == "body"
        self._torque_map = structure.bodies[structure.bus].rotation.T @ structure.principal_axes
        self._force = np.zeros(self.n_actuators)
        self._torque = np.zeros(3)
        self.reset()

    # ---------------------------------------------------------------- inputs
    def _set_force(self, force: np.ndarray) -> None:
        force = np.asarray(force, dtype=float)
        if force.shape != (self.n_actuators,):
            raise ConfigError(f"actuator_force must have shape ({self.n_actuators},), got {force.shape}")
        if self.system.paths is not None:     # compiled paths read the array: no Exudyn call
            self.system.paths.set_force(force)
            self._force = force.copy()
            return
        if self._loads is not None:
            # one call; re-evaluated whenever forces act, so that they follow the body-fixed axes (ZOH)
            if np.any(force) or np.any(self._force):
                self._loads.apply(force)
                self._force = force.copy()
            return
        changed = np.flatnonzero(force != self._force)
        if changed.size:
            set_param = self.mbs.SetObjectParameter
            objects = self.system.actuator_objects
            if self._body_fixed:   # offset (0, 0, u/k_a, 0, 0, 0) in the actuator frame
                for i, f in zip(changed.tolist(), (force[changed] / self._k_axial).tolist(), strict=True):
                    set_param(objects[i], "offset", [0.0, 0.0, f, 0.0, 0.0, 0.0])
            else:
                offsets = actuator_offset(self._axis[changed], force[changed], self._k_axial)
                for i, off in zip(changed.tolist(), offsets.tolist(), strict=True):
                    set_param(objects[i], "offset", off)
            self._force = force.copy()

    def _set_torque(self, torque: np.ndarray) -> None:
        torque = np.asarray(torque, dtype=float)
        if torque.shape != (3,):
            raise ConfigError(f"attitude_torque must have shape (3,), got {torque.shape}")
        if np.any(torque != self._torque):
            self.mbs.SetLoadParameter(self.system.torque_load, "loadVector", (self._torque_map @ torque).tolist())
            self._torque = torque.copy()

    # ---------------------------------------------------------------- protocol
    def reset(self) -> None:
        """Back to the initial state (undeformed, at rest unless an initial rotation rate was given)."""
        self._set_force(np.zeros(self.n_actuators))
        self._set_torque(np.zeros(3))
        self.stepper.initialize()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.stepper.time

    def step(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> None:
        """Advance ``dt`` [s] (a whole multiple of h) with forces [N] and torques [N·m] held.

        Raises
        ------
        ConfigError
            If ``dt`` is not a whole number of integrator steps h.
        """
        n = steps_per(dt, self.stepper.h, "plant step dt")
        if n == 0:
            return
        self._set_force(actuator_force)
        self._set_torque(attitude_torque)
        self.stepper.advance(n)

    def step_split(self, held_force: np.ndarray, force: np.ndarray, attitude_torque: np.ndarray, tau: float,
                   dt: float, next_force: np.ndarray | None = None) -> None:
        """Advance one sample of ``dt`` [s]: ``held_force`` [N] for the delay ``tau`` [s], then ``force`` (Fig. 4a).

        With ``settings.centred_split`` (default) the integrator gets centred node forces
        (:func:`~.settings.split_pieces`; ``next_force`` [N]: the force the next sample holds over its delay,
        default ``force``), so that the zero-order hold reaches the structure without the integrator's h/2 lag;
        otherwise the same as :meth:`step` with ``held_force`` for ``tau``, then with ``force`` for ``dt − tau``.

        Raises
        ------
        ConfigError
            If ``tau`` or ``dt`` is not a whole number of integrator steps h, or ``tau > dt``.
        """
        h = self.stepper.h
        n1, n = steps_per(tau, h, "computational delay"), steps_per(dt, h, "plant step dt")
        if n1 > n:
            raise ConfigError(f"delay {tau} s longer than the sample {dt} s")
        self._set_torque(attitude_torque)
        for f, steps in split_pieces(held_force, force, n1, n, next_force=next_force,
                                     centred=self.settings.centred_split):
            self._set_force(f)
            self.stepper.advance(steps)

    def measure(self) -> Measurement:
        """Outputs at the current time."""
        sy = self.system
        q = sy.q_total()
        return Measurement(actuator_displacement=sy.actuator_displacement(q), attitude=sy.attitude(q),
                           attitude_rate=sy.attitude_rate(), los_points=sy.los_points(q),
                           joint_motion=joint_motion(sy, q) if self.joint_names else np.zeros((0, 6)))

    def advance(self, actuator_force: np.ndarray, attitude_torque: np.ndarray, dt: float) -> Measurement:
        """:meth:`step` then :meth:`measure`."""
        self.step(actuator_force, attitude_torque, dt)
        return self.measure()

    # ---------------------------------------------------------------- PreStep controller hook
    def run_controlled(self, mirror, duration_s: float, *, attitude=None, on_sample=None,
                       solve_steps: bool = False) -> int:
        """Run ``duration_s`` [s] with ``mirror`` called from Exudyn's PreStep function (module docstring).

        Parameters
        ----------
        mirror : activemirror.control.MirrorController
            Any object with ``dt``, ``delay_s`` and ``step(t, measured) -> command`` (requests set beforehand
            with ``mirror.command``) where the command has ``force_held_n`` and ``force_n`` [N], and optionally
            ``force_next_held_n`` [N], the force the next sample holds over its delay, or None
            (:class:`~activemirror.control.MirrorCommand`).
        duration_s : float
            A whole number of control periods.
        attitude : activemirror.control.AttitudeController, optional
            ``step(t, angles) -> command.torque_nm`` every ``attitude.dt`` (a whole multiple of ``mirror.dt``).
        on_sample : callable(t, measured, command), optional
            Called after each mirror sample (logging).
        solve_steps : bool
            Integrate in one Exudyn ``SolveSteps`` call (new Jacobian) instead of the persistent step loop.

        Returns
        -------
        int
            Number of control samples taken.

        Raises
        ------
        ConfigError
            If the control period or the delay is not a whole number of integrator steps h, or the attitude
            period not a whole number of control periods.

        Notes
        -----
        Each sample's integrator steps get the node forces of :func:`~.settings.split_pieces` (Fig. 4a), the
        same as :meth:`step_split` with ``next_force = command.force_next_held_n``, the call of the study
        runner: with ``settings.centred_split`` (default) the step that ends the delay holds
        ``(force_held_n + force_n) / 2`` and the one that ends the sample ``(force_n + force_next_held_n) / 2``
        (``force_n`` when that is None), so that generalized-α sees the zero-order hold without its h/2 lag;
        otherwise ``force_held_n`` on the delay's steps and ``force_n`` on the rest. Without a delay,
        ``force_n`` on every step (the runner's :meth:`step`).
        """
        h = self.stepper.h
        n_sub = steps_per(mirror.dt, h, "control period")
        n_delay = steps_per(float(mirror.delay_s), h, "computational delay")
        if n_sub < 1 or n_delay >= n_sub:
            raise ConfigError(f"control period {mirror.dt} s must be >= h = {h} s and the delay {mirror.delay_s} s "
                              "shorter than the period")
        ratio = 0 if attitude is None else steps_per(attitude.dt, mirror.dt, "attitude period")
        n_samples = steps_per(duration_s, mirror.dt, "run duration")
        sy = self
        centred = self.settings.centred_split
        state = {"forces": {}, "samples": 0, "first": None}

        def pre_step(mbs, t):
            step = int(round(t / h)) - 1  # index of the step [t - h, t] about to be computed
            if state["first"] is None:
                state["first"] = step     # the run starts with a sample
            i, r = divmod(step - state["first"], n_sub)
            if r == 0:
                ts = step * h
                q = sy.system.q_total()
                y = sy.system.actuator_displacement(q)
                cmd = mirror.step(ts, y)
                state["forces"] = _sample_forces(cmd, n_delay, n_sub, centred)
                state["samples"] += 1
                if attitude is not None and i % ratio == 0:
                    sy._set_torque(attitude.step(ts, sy.system.attitude(q)).torque_nm)
                if on_sample is not None:
                    on_sample(ts, y, cmd)
            force = state["forces"].get(r)
            if force is not None:
                sy._set_force(force)
            return True

        self.mbs.SetPreStepUserFunction(pre_step)
        try:
            if solve_steps:
                self.stepper.solve_steps(n_samples * n_sub)
            else:
                self.stepper.advance(n_samples * n_sub)
        finally:
            self.mbs.SetPreStepUserFunction(0)
        return state["samples"]

    # ---------------------------------------------------------------- energy
    def mechanical_energy(self) -> tuple[float, float]:
        r"""Kinetic and potential energy [J] of the current state.

        :math:`T = \tfrac12\dot q^TM(q)\dot q` with the solver's FFRF mass matrix; :math:`V` = modal strain
        energy :math:`\tfrac12\zeta^TK_{ff}\zeta` of every body + :math:`\tfrac12\sum k\,\delta^2` of the
        actuator paths (offsets included, so with actuator forces V holds their spring part) +
        :math:`\tfrac12 x^TKx` of every joint, x = (local displacement, rotation parameters) (small rotations).
        Evaluating the mass matrix overwrites the solver's: the next step recomputes its Jacobian.
        """
        exu, mbs, sy = self.exu, self.mbs, self.system
        solver = self.stepper.solver
        solver.ComputeMassMatrix(mbs)
        mass = np.array(solver.GetSystemMassMatrix())
        solver.conv.jacobianUpdateRequested = True
        v = np.asarray(mbs.systemData.GetODE2Coordinates_t())
        q = np.asarray(mbs.systemData.GetODE2Coordinates())
        kinetic = 0.5 * v @ mass @ v
        potential = 0.0
        for b, data in zip(sy.bodies, self.structure.bodies, strict=True):
            if b.flexible:
                z = q[b.modal_coords]
                potential += 0.5 * z @ data.stiffness_reduced @ z
        acts = self.structure.actuators
        out = exu.OutputVariableType
        if sy.paths is not None:
            potential += sy.paths.potential_energy(sy.q_total())
        offset = np.zeros(self.n_actuators) if self._loads is not None else self._force / acts.k_axial
        for i, o in enumerate(sy.actuator_objects):
            if self._body_fixed:
                d = np.asarray(mbs.GetObjectOutput(o, out.DisplacementLocal)) - [0.0, 0.0, offset[i]]
                k = np.array([acts.k_transverse, acts.k_transverse, acts.k_axial])
            else:
                d = np.asarray(mbs.GetObjectOutput(o, out.Displacement))
                k = np.where(np.abs(acts.axis[i]) > 0.5, acts.k_axial, acts.k_transverse)
            potential += 0.5 * np.sum(k * d * d)
        compiled = None if sy.joints is None else sy.joints.coordinates(sy.q_total())
        for k, (o, j) in enumerate(zip(sy.joint_objects, self.structure.joints, strict=True)):
            x = compiled[k] if o is None else np.r_[mbs.GetObjectOutput(o, out.DisplacementLocal),
                                                    mbs.GetObjectOutput(o, out.Rotation)]
            potential += 0.5 * x @ j.stiffness @ x
        return float(kinetic), float(potential)

    # ---------------------------------------------------------------- linear analysis
    def eigenfrequencies_hz(self, n: int | None = None, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Free-free eigenfrequencies [Hz] of the system linearized at the initial state, and the mode shapes.

        Both methods solve the pencil of :func:`linearized_modes` (constraints projected out, massless
        directions following statically): ``method = "dense"`` all its modes by ``eigh``, ``"lanczos"`` the
        lowest ``n`` by shift-invert Lanczos; ``"auto"``: Lanczos for more than 1000 coordinates when ``n`` is
        given, else dense. Exudyn's own ``mbs.ComputeODE2Eigenvalues`` is not used: it needs the projected mass
        definite, and a flat body whose set holds no drilling stiffness has a direction with neither mass nor
        stiffness (the frame's rotation about the normal with its translations undone by the modes), which
        makes its pencil singular (docs/design/exudyn.md §10).
        """
        if method not in ("auto", "dense", "lanczos"):
            raise ConfigError(f"method = {method!r}; allowed: 'auto', 'dense', 'lanczos'")
        if method == "lanczos" or (method == "auto" and n is not None and self.mbs.systemData.ODE2Size() > 1000):
            if n is None:
                raise ConfigError("the Lanczos eigen solution needs the number of modes n")
            ev, vec = linearized_modes(self.exu, self.mbs, self.stepper.simulation_settings, n)
        else:
            ev, vec = linearized_modes(self.exu, self.mbs, self.stepper.simulation_settings, None)
        f = np.sqrt(np.abs(np.asarray(ev))) / (2 * np.pi)
        vec = np.asarray(vec)
        if n is not None:
            f, vec = f[:n], vec[:, :n]
        return f, vec


def linearized_system(exu, mbs, simulation_settings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exudyn's mass matrix M, stiffness Jacobian K = −∂f/∂q (ODE2 × ODE2) and the algebraic-constraint
    Jacobian (AE × ODE2) of ``mbs`` at its initial state (as ``ComputeODE2Eigenvalues`` forms them)."""
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, simulation_settings)
    n2, nae = solver.GetODE2size(), solver.GetAEsize()
    solver.ComputeMassMatrix(mbs)
    m = np.array(solver.GetSystemMassMatrix())
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1, scalarFactor_ODE2_t=0, scalarFactor_ODE1=0)
    if nae:
        solver.ComputeJacobianAE(mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                                 velocityLevel=False)
    jac = np.array(solver.GetSystemJacobian())
    solver.FinalizeSolver(mbs, simulation_settings)
    return m, jac[:n2, :n2], jac[n2:n2 + nae, :n2]


def linearized_damping(exu, mbs, simulation_settings) -> np.ndarray:
    r"""Exudyn's damping Jacobian :math:`C = -\partial f/\partial\dot q` (ODE2 × ODE2) of ``mbs`` at its initial state.

    The companion of :func:`linearized_system` (same static solver, same coordinates; as Exudyn's
    ``mbs.ComputeLinearizedSystem`` forms D): the numerical Jacobian of the ODE2 right-hand side with respect
    to the velocities, i.e. the bodies' modal damping (``dampingMatrixReduced`` on their modal coordinates),
    the joints' damping matrices and the actuator paths' dampers, all at rest. With M and K of
    :func:`linearized_system` the linearized equations are :math:`M\ddot q + C\dot q + Kq = B u`
    (constraint Jacobian as there). A separate call because it costs a second numerical Jacobian, which is
    expensive on the reference models.
    """
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, simulation_settings)
    n2 = solver.GetODE2size()
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=0, scalarFactor_ODE2_t=-1, scalarFactor_ODE1=0)
    jac = np.array(solver.GetSystemJacobian())
    solver.FinalizeSolver(mbs, simulation_settings)
    return jac[:n2, :n2]


def damped_modes(mass, stiffness, damping, constraint_jacobian, f_min_hz: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    r"""Undamped frequencies [Hz] and damping ratios [-] of :math:`M\ddot q + C\dot q + Kq = 0` from its
    complex eigenvalues, ascending in frequency.

    The constraints (Jacobian G, e.g. the Euler-parameter norms) are projected out through the null space N of
    G; then the first-order pencil of :math:`(N^TMN, N^TCN, N^TKN)`: each complex pair
    :math:`\lambda = -\zeta\omega \pm i\omega\sqrt{1-\zeta^2}` gives :math:`\omega = |\lambda|` and
    :math:`\zeta = -\operatorname{Re}\lambda / |\lambda|` (one per pair, Im λ > 0; overdamped real roots
    are left out). Roots with ω below ``f_min_hz`` (rigid-body modes) are dropped. Dense: for systems of a few
    thousand coordinates at most.
    """
    g = np.asarray(constraint_jacobian)
    basis = sla.null_space(g) if g.shape[0] else np.eye(np.shape(mass)[0])
    mn, kn, cn = (basis.T @ np.asarray(x) @ basis for x in (mass, stiffness, damping))
    n = mn.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-kn, -cn]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), mn]])
    lam = sla.eig(a, b, right=False)
    lam = lam[np.isfinite(lam) & (lam.imag > 0)]
    w = np.abs(lam)
    keep = w > 2 * np.pi * f_min_hz
    lam, w = lam[keep], w[keep]
    order = np.argsort(w)
    return w[order] / (2 * np.pi), -lam.real[order] / w[order]


def linearized_modes(exu, mbs, simulation_settings, n: int | None, shift: float = -1.0,
                     matrices=None) -> tuple[np.ndarray, np.ndarray]:
    r"""Lowest ``n`` eigenvalues ω² [rad²/s²] and ODE2 mode shapes of ``mbs`` linearized at its initial state.

    The matrices of :func:`linearized_system` (or ``matrices`` = its result); the algebraic constraints
    (Euler-parameter norms, the generic joints holding bodies to ground) are projected out through the null
    space N of their Jacobian; the massless directions z of :math:`N^TMN` follow the massive ones m
    statically, :math:`T = V_m - V_z (V_z^TKV_z)^+ V_z^TKV_m` (exact: no inertia acts on them; directions
    with neither mass nor stiffness, which no force reaches, drop out). Then ``eigsh`` in shift-invert mode
    about ``shift`` (negative: below the six rigid modes), or a dense ``eigh`` of all modes when ``n`` is None.
    """
    m, k, c_ae = linearized_system(exu, mbs, simulation_settings) if matrices is None else matrices
    basis = sla.null_space(c_ae) if c_ae.shape[0] else np.eye(m.shape[0])
    mn = basis.T @ (0.5 * (m + m.T)) @ basis
    kn = basis.T @ (0.5 * (k + k.T)) @ basis
    t = massive_basis(mn, kn)
    basis, mn, kn = basis @ t, t.T @ mn @ t, t.T @ kn @ t
    mn, kn = 0.5 * (mn + mn.T), 0.5 * (kn + kn.T)
    if n is None or n >= mn.shape[0] - 1:
        w2, v = sla.eigh(kn, mn)
        w2, v = (w2, v) if n is None else (w2[:n], v[:, :n])
    else:
        w2, v = spla.eigsh(kn, k=n, M=mn, sigma=shift, which="LM")
    order = np.argsort(w2)
    return w2[order], basis @ v[:, order]


#: A direction of the projected mass below this fraction of its largest eigenvalue is massless.
MASSLESS_TOL = 1e-12


def massive_basis(mass, stiffness) -> np.ndarray:
    r"""Columns :math:`T = V_m - V_z (V_z^TKV_z)^+ V_z^TKV_m` spanning the massive directions of ``mass`` with
    the massless ones (eigenvalues below :data:`MASSLESS_TOL` of the largest) following statically; the
    identity when every direction has mass. :math:`T^TMT` is positive definite and the pencil
    :math:`(T^TKT, T^TMT)` has the finite eigenvalues of (K, M)."""
    s, v = np.linalg.eigh(0.5 * (mass + mass.T))
    massless = s <= MASSLESS_TOL * max(s.max(), 1e-300)
    if not massless.any():
        return np.eye(mass.shape[0])
    vm, vz = v[:, ~massless], v[:, massless]
    k = 0.5 * (stiffness + stiffness.T)
    follow = -np.linalg.lstsq(vz.T @ k @ vz, vz.T @ k @ vm, rcond=1e-12)[0]
    return vm + vz @ follow
