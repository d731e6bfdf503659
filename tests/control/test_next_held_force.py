"""The next sample's held force, announced one sample early (MirrorCommand.force_next_held_n).

Reference: the force the next sample actually holds over its delay, ``force_held_n`` of step k + 1 (Fig. 4a:
the controller's output is delayed by τ, so that force is fixed at t_k), and the closed-form mean of the
first-order actuator over the delay (module docstring of :mod:`activemirror.control.actuator`).
"""

import dataclasses
import math

import numpy as np
import pytest

from activemirror.control import MirrorController, reference_groups, table2
from activemirror.control.actuator import ActuatorChain
from activemirror.control.config import ActuatorConfig

P = table2(4000)
DT = P.dt_s


def _controller(actuator: ActuatorConfig, seed: int = 0) -> MirrorController:
    groups = reference_groups()
    config = dataclasses.replace(P.config, actuator=actuator)
    return MirrorController(config, DT, np.random.default_rng(seed), groups,
                            stiffness_n_per_m=1e3 * np.eye(groups.size))


def _commands(controller: MirrorController, n: int = 400, seed: int = 1) -> list:
    """Outputs for random measured displacements (white, 2 µm rms, and 0.2 mm steps: some actuators saturate) and two commands."""
    rng = np.random.default_rng(seed)
    na = controller.n_actuators
    out = []
    for k in range(n):
        if k % 200 == 0:
            controller.command(k * DT, rng.uniform(-2e-4, 2e-4, na))
        out.append(controller.step(k * DT, 2e-6 * rng.standard_normal(na)))
    return out


@pytest.mark.parametrize("filter_hz", [500.0, None], ids=["lag", "ideal"])
def test_announced_force_is_the_next_held_force(filter_hz):
    # §7 noise and 16-bit D/A on (Table 2 defaults: 1e-5 N, LSB 6.1e-6 N), saturation at 0.2 N
    actuator = ActuatorConfig(filter_hz=filter_hz, noise_std_n=1e-5, bits=16, saturation_n=0.2)
    cmds = _commands(_controller(actuator))
    assert any(c.saturated.any() for c in cmds) and not all(c.saturated.all() for c in cmds)
    announced = np.array([c.force_next_held_n for c in cmds[:-1]])
    held = np.array([c.force_held_n for c in cmds[1:]])
    # round-off only: the same two products, summed in another order by BLAS at most
    np.testing.assert_allclose(announced, held, rtol=0, atol=4 * np.finfo(float).eps * 0.2)
    if filter_hz is None:  # an ideal actuator holds the previous command itself: bit for bit
        np.testing.assert_array_equal(announced, [c.force_n for c in cmds[:-1]])


def test_next_held_force_is_the_actuator_mean_over_the_delay():
    """Closed form: y(t) = u_k + (y_{k+1} − u_k) e^{−ω_a t} over the next delay τ, mean
    u_k + (y_{k+1} − u_k)(1 − e^{−ω_a τ})/(ω_a τ); y_{k+1} from u_{k−1}, u_k through the two pieces."""
    cfg = ActuatorConfig(filter_hz=500.0, noise_std_n=0.0, bits=None, saturation_n=None)
    chain = ActuatorChain(cfg, DT, 0.5, 1, np.random.default_rng(0))
    chain.step(np.array([0.0]), np.zeros(1))           # steady start at 0 N
    chain.step(np.array([0.1]), np.zeros(1))           # u_k = 0.1 N from t_k + τ
    w, tau = 2 * math.pi * 500.0, 0.5 * DT
    y_tau = 0.0                                        # y stays 0 over the delay (steady at u_{k-1} = 0)
    y_next = 0.1 + (y_tau - 0.1) * math.exp(-w * (DT - tau))
    expected = 0.1 + (y_next - 0.1) * (1 - math.exp(-w * tau)) / (w * tau)
    assert chain.next_held_force()[0] == pytest.approx(expected, rel=1e-14)


def test_unknown_with_coulomb_friction_or_before_the_first_sample():
    # friction −F_c sign(v) uses the next sample's displacements (module docstring of control.actuator)
    chain = ActuatorChain(ActuatorConfig(coulomb_friction_n=1e-3), DT, 0.5, 3, np.random.default_rng(0))
    assert chain.next_held_force() is None
    chain.step(np.zeros(3), np.zeros(3))
    assert chain.next_held_force() is None
    cmds = _commands(_controller(ActuatorConfig(coulomb_friction_n=1e-3)), n=3)
    assert all(c.force_next_held_n is None for c in cmds)
    fresh = ActuatorChain(ActuatorConfig(), DT, 0.5, 3, np.random.default_rng(0))
    assert fresh.next_held_force() is None  # the first step primes the state to its own command
