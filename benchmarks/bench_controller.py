"""Microseconds per MirrorController.step for 186 actuators with the full chain, beside a per-actuator loop.

The full chain is the Table 2 (4000 Hz) preset: sensor filter, position noise and 16-bit A/D, derivative
cascade, PD², shaped static and dynamic feedforward (central/petal gains), parabolic delay compensation, force
noise, 16-bit D/A, saturation and actuator dynamics, with a new command every 0.5 s so shaping is active.
The reference runs the same arithmetic as a plain Python loop over the actuators (scalars only), in the same
run, so the printed ratio compares the two under the same conditions.  The two are timed in interleaved rounds
(400 controller samples, then 10 loop samples), and the best round of each is reported (best-of-N, as
``timeit`` does), to discount other jobs on a shared machine.

Usage: ``python benchmarks/bench_controller.py [--rounds N] [--check]``; ``--check`` verifies that the loop
reference and the vectorized controller agree (noise and quantization off) before timing.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from activemirror.control import MirrorController, reference_groups, table2
from activemirror.control.config import ActuatorConfig, SensorConfig
from activemirror.control.quantize import NoiseSource
from activemirror.control.shaping import profile


def _quantize(x, q):
    """``x`` through a :class:`~activemirror.control.quantize.QuantizerState` (scalar arithmetic)."""
    if not q.enabled:
        return x
    code = round(x * q.inverse_lsb)
    return min(max(code, q.lowest_code), q.highest_code) * q.lsb


class PerActuatorLoop:
    """The vectorized controller's per-sample arithmetic, one actuator at a time, in plain Python floats.

    Supports what the benchmark uses: linear PD² with equal gains, constant dynamic feedforward, extrapolation
    with δ = 0, no friction.  Shaping and static-feedforward targets are read from the vectorized controller's
    shapers at command time (they change only at command steps).
    """

    def __init__(self, ctrl: MirrorController, rng: np.random.Generator):
        self.c = ctrl
        n = self.n = ctrl.n_actuators
        cfg = ctrl.config
        self.sensor = None if ctrl.sensor is None else ctrl.sensor.ss
        self.deriv = ctrl.derivative.ss
        self.kp, self.kda, self.kd2a = (float(v[0]) for v in (ctrl.kp, ctrl.kda, ctrl.kd2a))
        self.gv, self.ga = ctrl.dynamic.gv.tolist(), ctrl.dynamic.ga.tolist()
        co = ctrl.extrapolator.coefficients
        self.w = (co.epsilon, co.zeta, co.eta)
        self.lag = ctrl.actuator.lag.tolist()
        self.sat = cfg.actuator.saturation_n or math.inf
        self.qp, self.qf = ctrl.position_quantizer.kernel_state(), ctrl.actuator.quantizer.kernel_state()
        self.pnoise = NoiseSource(rng, cfg.sensor.noise_std_m, n)
        self.fnoise = NoiseSource(rng, cfg.actuator.noise_std_n, n)
        self.xs = [0.0] * n
        self.xd = [[0.0, 0.0] for _ in range(n)]
        self.hist = [[0.0, 0.0] for _ in range(n)]  # F^C_{k-1}, F^C_{k-2}
        self.act = [[0.0, 0.0] for _ in range(n)]  # u_{k-1}, y
        self.primed = False
        self.cmd = []  # (t, jump list) of the position shaper
        self.frc = []
        self.pbase, self.fbase = [0.0] * n, [0.0] * n
        self.ptarget, self.ftarget = [0.0] * n, [0.0] * n

    def command(self, t, p_req, f_target):
        p_req, f_target = list(map(float, p_req)), list(map(float, f_target))
        self.cmd.append((t, [a - b for a, b in zip(p_req, self.ptarget, strict=True)]))
        self.frc.append((t, [a - b for a, b in zip(f_target, self.ftarget, strict=True)]))
        self.ptarget, self.ftarget = p_req, f_target

    def _shape(self, steps, base, cfg, t, i):
        v = base[i]
        d1 = d2 = 0.0
        for tj, jump in steps:
            phi, a, b, _ = profile(cfg, t - tj)
            v += jump[i] * phi
            d1 += jump[i] * a
            d2 += jump[i] * b
        return v, d1, d2

    def step(self, t, s):
        cfg = self.c.config
        wp, wf = self.pnoise.sample(), self.fnoise.sample()
        sa, sb, sc, sd = (0, 0, 0, 1) if self.sensor is None else (
            self.sensor.a[0, 0], self.sensor.b[0], self.sensor.c[0, 0], self.sensor.d[0])
        da, db, dc, dd = self.deriv.a, self.deriv.b, self.deriv.c, self.deriv.d
        e0, e1, e2 = self.w
        lag = self.lag
        held, new = [0.0] * self.n, [0.0] * self.n
        for i in range(self.n):
            si = float(s[i])
            if not self.primed:
                self.xs[i] = sb / (1 - sa) * si if self.sensor is not None else 0.0
            pf = sc * self.xs[i] + sd * si
            self.xs[i] = sa * self.xs[i] + sb * si
            pm = _quantize(pf + wp[i], self.qp)
            x0, x1 = self.xd[i]
            if not self.primed:
                x0, x1 = (db[0] / (1 - da[0, 0])) * pm, 0.0
                x1 = (da[1, 0] * x0 + db[1] * pm) / (1 - da[1, 1])
            v = dc[0, 0] * x0 + dc[0, 1] * x1 + dd[0] * pm
            acc = dc[1, 0] * x0 + dc[1, 1] * x1 + dd[1] * pm
            self.xd[i] = [da[0, 0] * x0 + da[0, 1] * x1 + db[0] * pm, da[1, 0] * x0 + da[1, 1] * x1 + db[1] * pm]
            r, rd, rdd = self._shape(self.cmd, self.pbase, cfg.command_shaping, t, i)
            f2 = self._shape(self.frc, self.fbase, cfg.force_shaping, t, i)[0]
            f1 = self.kp * (r - pm) - self.kda * v - self.kd2a * acc
            fc = f1 + f2 + self.gv[i] * rd + self.ga[i] * rdd
            f_prev, f_prev2 = self.hist[i] if self.primed else (fc, fc)
            fapp = e0 * fc + e1 * f_prev + e2 * f_prev2
            self.hist[i] = [fc, f_prev]
            u = min(max(_quantize(fapp + wf[i], self.qf), -self.sat), self.sat)
            up, y = self.act[i] if self.primed else (u, u)
            held[i] = lag[0][0] * up + lag[0][1] * y + lag[0][2] * u
            new[i] = lag[1][0] * up + lag[1][1] * y + lag[1][2] * u
            self.act[i] = [u, lag[2][0] * up + lag[2][1] * y + lag[2][2] * u]
        self.primed = True
        return held, new


def _setup(noise_free: bool):
    """Controller and loop reference on the Table 2 preset with an SPD stand-in stiffness [N/m].

    The static feedforward uses eq. (56) (``absolute``) so that the loop reference can be handed the same
    static targets at each command; everything else is the preset's full chain.
    """
    preset = table2(4000)
    cfg = preset.config
    cfg = replace(cfg, static_feedforward=replace(cfg.static_feedforward, mode="absolute"))
    if noise_free:
        cfg = replace(cfg, sensor=SensorConfig(500.0, 0.0, None),
                      actuator=ActuatorConfig(500.0, 0.0, None, saturation_n=None))
    g = reference_groups()
    n = g.size
    a = np.random.default_rng(0).standard_normal((n, n))
    k = a @ a.T / n + 1e3 * np.eye(n)
    ctrl = MirrorController(cfg, preset.dt_s, np.random.default_rng(1), g, stiffness_n_per_m=k)
    ref = PerActuatorLoop(ctrl, np.random.default_rng(1).spawn(1)[0])  # the controller's child stream
    return preset.dt_s, ctrl, ref


def _drive(obj, ctrl, steps, dt, seed):
    """Run ``obj`` (controller or reference) on random measurements, a new command every 0.5 s; the forces."""
    rng = np.random.default_rng(seed)
    meas = rng.uniform(-2e-6, 2e-6, (steps, ctrl.n_actuators))
    cmds = rng.uniform(-2e-6, 2e-6, (steps // 2000 + 1, ctrl.n_actuators))
    is_ref = isinstance(obj, PerActuatorLoop)
    out = []
    for i in range(steps):
        t = i * dt
        if i % 2000 == 0:
            p = cmds[i // 2000]
            if is_ref:
                obj.command(t, p, ctrl.stiffness @ p)
            else:
                obj.command(t, p)
        r = obj.step(t, meas[i])
        out.append(r if is_ref else (r.force_held_n, r.force_n))
    return out


def check(steps: int = 300) -> float:
    """Max relative difference of the forces of the loop reference and the vectorized controller (noise-free)."""
    dt, ctrl, ref = _setup(noise_free=True)
    a = _drive(ctrl, ctrl, steps, dt, 5)
    b = _drive(ref, ctrl, steps, dt, 5)
    va = np.array([np.concatenate(x) for x in a])
    vb = np.array([np.concatenate(x) for x in b])
    return float(np.abs(va - vb).max() / np.abs(va).max())


class _Runner:
    """Steps a controller or the loop reference through a fixed random run, a block of samples at a time."""

    def __init__(self, obj, ctrl, dt, seed, steps):
        rng = np.random.default_rng(seed)
        self.obj, self.ctrl, self.dt = obj, ctrl, dt
        self.meas = rng.uniform(-2e-6, 2e-6, (steps, ctrl.n_actuators))
        self.cmds = rng.uniform(-2e-6, 2e-6, (steps // 2000 + 1, ctrl.n_actuators))
        self.is_ref = isinstance(obj, PerActuatorLoop)
        self.i = 0

    def block(self, n) -> float:
        """Run ``n`` samples; seconds per sample."""
        obj, dt = self.obj, self.dt
        t0 = time.perf_counter()
        for i in range(self.i, self.i + n):
            t = i * dt
            if i % 2000 == 0:
                p = self.cmds[i // 2000]
                if self.is_ref:
                    obj.command(t, p, self.ctrl.stiffness @ p)
                else:
                    obj.command(t, p)
            obj.step(t, self.meas[i])
        self.i += n
        return (time.perf_counter() - t0) / n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20, help="interleaved timing rounds")
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    if args.check:
        print(f"loop reference vs vectorized controller: max relative difference {check():.2e}")
    dt, ctrl, ref = _setup(noise_free=False)
    vec_block, ref_block = 400, 10
    vec = _Runner(ctrl, ctrl, dt, 3, vec_block * (args.rounds + 1))
    loop = _Runner(ref, ctrl, dt, 3, ref_block * (args.rounds + 1))
    vec.block(vec_block)  # warm-up
    loop.block(ref_block)
    # interleaved rounds run under the same conditions; the best round of each is reported (best-of-N, as timeit does)
    t_vec, t_ref = [], []
    for _ in range(args.rounds):
        t_vec.append(vec.block(vec_block))
        t_ref.append(loop.block(ref_block))
    us_vec, us_ref = min(t_vec) * 1e6, min(t_ref) * 1e6
    print(f"MirrorController.step, {ctrl.n_actuators} actuators, full chain (Table 2, 4000 Hz): {us_vec:8.1f} us/step")
    print(f"plain per-actuator Python loop, same arithmetic:                {us_ref:8.1f} us/step")
    print(f"ratio loop / vectorized: {us_ref / us_vec:.1f}x; target < 50 us/step: "
          f"{'met' if us_vec < 50 else 'NOT met'} (a 4 kHz sample is 250 us)")


if __name__ == "__main__":
    main()
