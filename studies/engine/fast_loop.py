r"""The fused closed loop: mirror controller and linear modal engine in one compiled kernel.

It runs the loop of :func:`~.runner.run_closed_loop` on the *same objects* as the generic path, faster, and
leaves every object where the generic loop would have left it (the generic path can take over at any boundary):

* **Chunks.** A command step is cut at its boundaries (its start, the static-feedforward sub-steps of §8, the
  attitude samples of Table 1); the first sample of each chunk runs through the generic objects.
* **Time-only parts, vectorized** over the rest of the chunk: the shaped request ``p_req, ṗ_req, p̈_req``, the
  shaped static feedforward ``F2``, the dynamic feedforward ``F3`` (eq. (59)–(61)) and the noise rows (drawn
  from the controller's own sources in the generic order, so the streams are the same sample for sample).
* **The state-dependent chain, compiled** (numba, :func:`_kernel_source`): sensor filter eq. (17), A/D,
  derivative cascade eq. (53)–(54), PD² eq. (49)–(52), delay extrapolation eq. (63), actuator chain, settled-end
  averages, the exact ZOH modal step split at the delay (Fig. 4a) and the outputs eq. (26).  It reads and
  advances the elements' own state through their public ``kernel_state()`` / ``set_kernel_state()`` and the
  engine's :meth:`~.modal_engine.ModalEngine.operators`.
* **Divergence** is checked every sample; the chunk stops at the diverging sample, which is recorded before
  :class:`~activemirror.errors.UnstableLoopError` is raised (as in the generic loop).

Results equal the generic loop's to rounding (another summation order), as ``tests/studies/test_fast_loop.py``
checks.  The layout (memory traffic, blocks of four actuators): ``docs/design/closed-loop-engine.md``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from activemirror import interrupt
from activemirror.control.mirror import MirrorController
from activemirror.control.shaping import profile
from activemirror.studies.engine.modal_engine import ModalEngine
from activemirror.studies.engine.recorder import SampleBlock

__all__ = ["FusedLoop", "fused_unsupported_reason", "shaped_block"]

logger = logging.getLogger(__name__)

try:  # numba is a dependency; without it the runner keeps the generic loop
    import numba
except ImportError:  # pragma: no cover
    numba = None


def fused_unsupported_reason(plant, mirror) -> str | None:
    """Why the fused loop cannot run ``plant`` with ``mirror`` (None: it can)."""
    if numba is None:
        return "numba is not installed"
    if type(plant) is not ModalEngine:
        return f"the plant is a {type(plant).__name__}, the fused loop needs a ModalEngine"
    if type(mirror) is not MirrorController:
        return f"the controller is a {type(mirror).__name__}, the fused loop needs a MirrorController"
    if not plant.n_actuators == plant.n_actuator_outputs == mirror.n_actuators:
        return "the plant's actuator inputs, actuator outputs and the controller's actuators differ in number"
    if mirror.extrapolator.coefficients.delta != 0.0:
        return "the delay compensation has a recursive weight δ != 0 (eq. (63)), not in the fused kernel"
    return None


# ------------------------------------------------------------------------------------------ time-only parts
def shaped_block(shaper, times_s: np.ndarray, rows: int = 3, out: np.ndarray | None = None) -> np.ndarray:
    """``shaper.evaluate(t)[:rows]`` for every time of ``times_s`` (increasing), shape (rows, m, n).

    Uses the shaper's own state (:attr:`~activemirror.control.shaping.Shaper.base` and its steps in progress)
    and :func:`~activemirror.control.shaping.profile`; a step whose profile has finished stays at φ ≡ 1 (as
    ``evaluate`` folds it into the base).  Afterwards the shaper is folded at the last time, as evaluating every
    time would have left it.  ``out`` (rows, m, n) receives the result if given.
    """
    times, jumps = shaper.steps_in_progress
    m = times_s.size
    if out is None:
        out = np.empty((rows, m, shaper.base.size))
    out[0] = shaper.base
    out[1:] = 0.0
    if not times:
        return out
    config = shaper.config
    t_list = times_s.tolist()
    for tj, jump in zip(times, jumps, strict=True):
        values = []
        for t in t_list:
            value = profile(config, t - tj)
            if value[3]:  # finished: φ ≡ 1, φ' = φ'' = 0 from here on
                break
            values.append(value)
        i = len(values)
        if i:
            out[:, :i] += np.array(values)[:, :rows].T[:, :, None] * jump
        out[0, i:] += jump
    shaper.evaluate(float(times_s[-1]))
    return out


def dynamic_block(dynamic, velocity_m_s: np.ndarray, acceleration_m_s2: np.ndarray) -> np.ndarray:
    """``dynamic.force`` (eq. (59)–(61)) for every row of (m, n) requested velocities and accelerations."""
    matrix = dynamic.coupling_matrix
    if matrix is None:  # element-wise forms broadcast over the rows
        return dynamic.force(velocity_m_s, acceleration_m_s2)
    return np.array([dynamic.force(v, a) for v, a in zip(velocity_m_s, acceleration_m_s2, strict=True)])


def noise_rows(sources, m: int, out: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """The next ``m`` rows of every :class:`~activemirror.control.quantize.NoiseSource`, as the generic loop draws them.

    The generic loop calls ``sample()`` of each source in order once per sample; a source refills its block of
    rows from the generator when it runs out.  Between refills the rows are copied in slices; a sample where any
    source refills goes through ``sample()`` itself, in order, so the generator is read in exactly the same
    sequence.  ``out`` (arrays (m, n)) receives the rows if given.
    """
    if out is None:
        out = [np.empty((m, s.n)) for s in sources]
    drawing = []
    for o, s in zip(out, sources, strict=True):
        if s.sigma == 0.0:
            o[:m] = 0.0
        else:
            drawing.append((o, s))
    k = 0
    while drawing and k < m:
        span = min(m - k, *(s.kernel_state().remaining for _, s in drawing))
        if span == 0:  # some source refills at this sample
            for o, s in drawing:
                o[k] = s.sample()
            k += 1
            continue
        for o, s in drawing:
            o[k:k + span] = s.take(span)
        k += span
    return out


# ------------------------------------------------------------------------------------------- the kernel
#: LLVM fast-math flags of the inner products only: reassociation lets dot products vectorize, contraction
#: fuses multiply-adds; NaN and inf keep their IEEE meaning (the divergence check relies on it).
_DOT_FLAGS = {"reassoc", "contract"}
_AXPY_FLAGS = {"contract"}


def _axpy4_source(out, rows, j, c0, c1, c2, c3):
    """``out += c0 rows[j] + c1 rows[j+1] + c2 rows[j+2] + c3 rows[j+3]`` (out read and written once for four rows)."""
    r0, r1, r2, r3 = rows[j], rows[j + 1], rows[j + 2], rows[j + 3]
    for i in range(out.size):
        out[i] += r0[i] * c0 + r1[i] * c1 + r2[i] * c2 + r3[i] * c3


def _gemv_t_source(out, mat_t, x):
    """``out = mat_tᵀ x`` as axpys over the rows of ``mat_t`` (n, len(out))."""
    for r in range(out.size):
        out[r] = 0.0
    for i in range(x.size):
        xi = x[i]
        row = mat_t[i]
        for r in range(out.size):
            out[r] += row[r] * xi


def _dot_source(a, b):
    """``a · b``."""
    acc = 0.0
    for i in range(a.size):
        acc += a[i] * b[i]
    return acc


def _dot4_source(phi, j, q):
    """``(Φ_j·q, …, Φ_{j+3}·q)`` for rows ``j..j+3`` of ``phi`` (q loaded once for four rows)."""
    r0, r1, r2, r3 = phi[j], phi[j + 1], phi[j + 2], phi[j + 3]
    a0 = a1 = a2 = a3 = 0.0
    for i in range(q.size):
        qi = q[i]
        a0 += r0[i] * qi
        a1 += r1[i] * qi
        a2 += r2[i] * qi
        a3 += r3[i] * qi
    return a0, a1, a2, a3


def _kernel_source(req, f2, f3, wp, wa, s_in, ft, sens_on, sens_m, sens_z, qpos, der_m, der_z, fused, kp, kda, kd2a,
                   alpha, beta, ext_on, ext_w, ext_hist, ext_i, qact, act_limit, sat_on, sat_n, lag, act_z,
                   friction, s_prev, avg_f, avg_p, avg_i, avg_count, coef, split, c_act, b_t, d_t, c_rest_t, c_att,
                   q, v, bp, by, need, divergence, o_disp, o_pm, o_f1, o_held, o_new, o_sat, o_y, o_rate):
    """One chunk of samples (module docstring).

    ``c_act`` (n4, n_m): actuator output rows of C; ``b_t`` (n4, n_m): actuator input columns of B, transposed (the
    same array when the model is collocated: one pass over it per sample); ``d_t`` (n4, n4): residual
    flexibility transposed; all zero-padded to a multiple of 4 actuators.  ``bp``, ``by`` (n_m,): ``B u_{k-1}``
    and ``B y_k`` of the actuator chain's state at the chunk start (scratch).  ``need`` (m,) bool: samples whose
    attitude and LOS outputs are wanted (the others are NaN; the chunk's last is always computed).

    Returns ``(samples done, diverged, extrapolator ring index, averager index, averager count)``; when
    diverged, the last sample done is the one whose end state left the range.  One function so that numba
    compiles the whole sample loop together (the per-actuator chain stays in registers).
    """
    m, n = req.shape
    n4, nm = c_act.shape
    window = avg_f.shape[0]
    n_rest = c_rest_t.shape[1]
    a11, a12, a21, a22 = coef[0], coef[1], coef[2], coef[3]
    h1q, h1v, h2q, h2v = coef[4], coef[5], coef[6], coef[7]
    held = np.zeros(n4)
    new = np.zeros(n4)
    dn = np.empty(n4)
    dd = np.zeros(n4)
    y = np.empty(n_rest)
    s4 = np.zeros(4)
    u4 = np.zeros(4)
    fr4 = np.zeros(4)
    bu = np.zeros(nm)
    bfr = np.zeros(nm)
    for k in range(m + 1):
        last = k == m  # only the measurement at the end of the chunk
        if ext_on and not last:
            ext_i = (ext_i + 1) % 3
        bad = False
        for j in range(n4):
            dn[j] = 0.0
        for jb in range(0, n4, 4):
            # displacement at t_k: S = C q + D u (eq. (26)); the chunk's first one is the runner's measurement
            if k == 0:
                for l_ in range(4):
                    s4[l_] = s_in[jb + l_] if jb + l_ < n else 0.0
            else:
                s4[0], s4[1], s4[2], s4[3] = _dot4(c_act, jb, q)
                for l_ in range(4):
                    j = jb + l_
                    if j < n:
                        sj = s4[l_] + dd[j]
                        s4[l_] = sj
                        o_disp[k - 1, j] = sj
                        if not abs(sj) <= divergence:
                            bad = True
            if last:
                continue
            for l_ in range(4):
                j = jb + l_
                if j >= n:
                    break
                sj = s4[l_]
                # sensor filter eq. (17) ([y; x'] = [[c, d], [a, b]] [x; u])
                if sens_on:
                    x = sens_z[0, j]
                    pf = sens_m[0, 0] * x + sens_m[0, 1] * sj
                    sens_z[0, j] = sens_m[1, 0] * x + sens_m[1, 1] * sj
                    sens_z[1, j] = sj
                else:
                    pf = sj
                pm = pf + wp[k, j]
                if qpos[0] != 0.0:  # A/D converter
                    pm = min(max(np.rint(pm * qpos[1]), qpos[2]), qpos[3]) * qpos[4]
                # derivative cascade eq. (53)-(54): states x1, x2, input p_mes
                x1 = der_z[0, j]
                x2 = der_z[1, j]
                d0 = der_m[0, 0] * x1 + der_m[0, 1] * x2 + der_m[0, 2] * pm
                d1 = der_m[1, 0] * x1 + der_m[1, 1] * x2 + der_m[1, 2] * pm
                r = der_m.shape[0] - 2
                if fused:  # linear PD² with equal gains: the filter's third output is the feedback eq. (52)
                    d2 = der_m[2, 0] * x1 + der_m[2, 1] * x2 + der_m[2, 2] * pm
                    f1 = kp[j] * req[k, j] + d2
                else:  # eq. (49)
                    e = req[k, j] - pm
                    ea = e if alpha == 1.0 else math.copysign(abs(e) ** alpha, e)
                    va = d0 if beta == 1.0 else math.copysign(abs(d0) ** beta, d0)
                    f1 = kp[j] * ea - kda[j] * va - kd2a[j] * d1
                der_z[0, j] = der_m[r, 0] * x1 + der_m[r, 1] * x2 + der_m[r, 2] * pm
                der_z[1, j] = der_m[r + 1, 0] * x1 + der_m[r + 1, 1] * x2 + der_m[r + 1, 2] * pm
                der_z[2, j] = pm
                fc = f1 + f2[k, j] + f3[k, j]
                # delay compensation eq. (63): ring of the last three computed forces
                if ext_on:
                    ext_hist[ext_i, j] = fc
                    fa = (ext_w[ext_i, 0] * ext_hist[0, j] + ext_w[ext_i, 1] * ext_hist[1, j]
                          + ext_w[ext_i, 2] * ext_hist[2, j])
                else:
                    fa = fc
                # actuator chain: noise, saturation flag, D/A, saturation, two-piece first-order dynamics
                xa = fa + wa[k, j]
                o_sat[k, j] = abs(xa) > act_limit
                u = xa
                if qact[0] != 0.0:
                    u = min(max(np.rint(u * qact[1]), qact[2]), qact[3]) * qact[4]
                if sat_on:
                    u = min(max(u, -sat_n), sat_n)
                z0 = act_z[0, j]
                z1 = act_z[1, j]
                hj = lag[0, 0] * z0 + lag[0, 1] * z1 + lag[0, 2] * u
                nj = lag[1, 0] * z0 + lag[1, 1] * z1 + lag[1, 2] * u
                act_z[1, j] = lag[2, 0] * z0 + lag[2, 1] * z1 + lag[2, 2] * u
                act_z[0, j] = u
                act_z[2, j] = u
                if friction > 0.0:
                    fr = -friction * np.sign(sj - s_prev[j])
                    fr4[l_] = fr
                    hj = hj + fr
                    nj = nj + fr
                s_prev[j] = sj
                held[j] = hj
                new[j] = nj
                avg_f[avg_i, j] = u
                avg_p[avg_i, j] = pm
                o_pm[k, j] = pm
                o_f1[k, j] = f1
                o_held[k, j] = hj
                o_new[k, j] = nj
            # B u of this sample's commands (the held and new pieces follow from the actuator recursion below),
            # B of the friction forces, and D of the new pieces for the next displacement (eq. (26))
            # the block's commands; padding actuators (j >= n) have none (act_z has n columns)
            for l_ in range(4):
                u4[l_] = act_z[2, jb + l_] if jb + l_ < n else 0.0
            u0, u1, u2, u3 = u4[0], u4[1], u4[2], u4[3]
            _axpy4(bu, b_t, jb, u0, u1, u2, u3)
            if friction > 0.0:
                _axpy4(bfr, b_t, jb, fr4[0], fr4[1], fr4[2], fr4[3])
            _axpy4(dn, d_t, jb, new[jb], new[jb + 1], new[jb + 2], new[jb + 3])
        if bad or last:
            return k, bad, ext_i, avg_i, avg_count
        for j in range(n4):
            dd[j] = dn[j]
        avg_i = (avg_i + 1) % window
        avg_count = min(avg_count + 1, window)
        # modal forces of both pieces of the sample (Fig. 4a): the actuator chain is linear in (u_{k-1}, y_k, u_k),
        # so B·held = L00 B u_{k-1} + L01 B y_k + L02 B u_k (+ B friction), the same for B·new and B y_{k+1}
        # then the exact ZOH transition of every mode, split at the delay
        l00, l01, l02, l10, l11, l12 = lag[0, 0], lag[0, 1], lag[0, 2], lag[1, 0], lag[1, 1], lag[1, 2]
        l20, l21, l22 = lag[2, 0], lag[2, 1], lag[2, 2]
        for i in range(nm):
            p_i, y_i, u_i, r_i = bp[i], by[i], bu[i], bfr[i]
            fn_i = ft[i] + (l10 * p_i + l11 * y_i + l12 * u_i + r_i)
            by[i] = l20 * p_i + l21 * y_i + l22 * u_i
            bp[i] = u_i
            bu[i] = 0.0  # ready for the next sample's sums
            bfr[i] = 0.0
            qi = q[i]
            vi = v[i]
            if split:
                fh_i = ft[i] + (l00 * p_i + l01 * y_i + l02 * u_i + r_i)
                q[i] = a11[i] * qi + a12[i] * vi + h1q[i] * fh_i + h2q[i] * fn_i
                v[i] = a22[i] * vi + (a21[i] * qi + h1v[i] * fh_i + h2v[i] * fn_i)
            else:
                q[i] = a11[i] * qi + a12[i] * vi + h2q[i] * fn_i
                v[i] = a22[i] * vi + (a21[i] * qi + h2v[i] * fn_i)
        # attitude and LOS outputs at t_{k+1}, attitude rates: where the recorder keeps them and at the chunk end
        if need[k] or k == m - 1:
            _gemv_t(y, c_rest_t, q)
            for r in range(n_rest):
                o_y[k, r] = y[r]
            for r in range(3):
                o_rate[k, r] = _dot(c_att[r], v)
        else:
            for r in range(n_rest):
                o_y[k, r] = np.nan
            for r in range(3):
                o_rate[k, r] = np.nan
    return m, False, ext_i, avg_i, avg_count


if numba is not None:  # compiled at the first call, then cached on disk (once per source change)
    _dot4 = numba.njit(cache=True, fastmath=_DOT_FLAGS)(_dot4_source)
    _dot = numba.njit(cache=True, fastmath=_DOT_FLAGS)(_dot_source)
    _axpy4 = numba.njit(cache=True, fastmath=_AXPY_FLAGS)(_axpy4_source)
    _gemv_t = numba.njit(cache=True, fastmath=_AXPY_FLAGS)(_gemv_t_source)
    _kernel = numba.njit(cache=True)(_kernel_source)


def _chunk_kernel():
    """The compiled kernel (numba ``njit``)."""
    return _kernel


# ------------------------------------------------------------------------------------------- the driver
class FusedLoop:
    """Runs command steps of :func:`~.runner.run_closed_loop` in chunks (module docstring).

    Parameters
    ----------
    plant : ModalEngine
    mirror : MirrorController
    attitude_ratio : int
        Control samples per attitude sample (0: attitude loop off).
    generic_sample : callable
        ``generic_sample(k)`` runs control sample ``k`` through the generic objects (controller, attitude,
        plant, recorder, stability check) and keeps the runner's measurement and torque; ``state()`` of it
        returns ``(measurement, torque)``, ``observe(displacements, times)`` counts a block's displacements
        against the sensor range.
    divergence_m : float
        Displacement magnitude [m] beyond which a sample counts as diverged.
    """

    def __init__(self, plant: ModalEngine, mirror: MirrorController, attitude_ratio: int, generic_sample,
                 divergence_m: float):
        reason = fused_unsupported_reason(plant, mirror)
        if reason is not None:
            raise ValueError(reason)
        self.plant, self.mirror = plant, mirror
        self.ratio = int(attitude_ratio)
        self.generic = generic_sample
        self.divergence = float(divergence_m)
        self.dt, self.tau = mirror.dt, mirror.delay_s
        self.kernel = _chunk_kernel()
        self._ops = self._padded_operators(plant, mirror.n_actuators)
        self._split = self.tau > 0.0
        if self._split:
            coef = plant.split_coefficients(self.tau, self.dt)
        else:
            a11, a12, a21, a22, g1, g2 = plant.coefficients(self.dt)
            zero = np.zeros_like(g1)
            coef = np.vstack([a11, a12, a21, a22, zero, zero, g1, g2])
        self._coef = np.ascontiguousarray(coef)
        self._sff = mirror.config.static_feedforward
        # the elements' constants, copied once (writeable, contiguous: the kernel's compiled signature)
        self._qpos = mirror.position_quantizer.kernel_state().as_array()
        self._qact = mirror.actuator.quantizer.kernel_state().as_array()
        self._ext_w = np.array(mirror.extrapolator.kernel_state().weights)
        self._lag = np.array(mirror.actuator.kernel_state().lag)
        self._der_m = np.array(mirror.derivative.kernel_state().matrix)
        self._sens_m = (np.array(mirror.sensor.kernel_state().matrix) if mirror.sensor is not None
                        else np.zeros((2, 2)))
        gains = mirror.kernel_state()
        self._gains = tuple(np.array(g) for g in (gains.kp, gains.kda, gains.kd2a))
        self._n_los = plant.n_los
        self._work, self._capacity = None, 0
        self._no_sensor_z = np.zeros((2, mirror.n_actuators))

    @staticmethod
    def _padded_operators(plant: ModalEngine, n: int) -> dict:
        """The engine's operators with the actuator rows zero-padded to a multiple of four (kernel blocks)."""
        ops = plant.operators()
        n4 = -(-n // 4) * 4
        c_t = ops["c_t"]
        c_act = np.zeros((n4, c_t.shape[0]))
        c_act[:n] = c_t[:, :n].T
        b_act_t = ops["b_act_t"]
        if np.array_equal(b_act_t, c_act[:n]):  # collocated (B = Cᵀ on the actuators): one pass per sample
            b_t = c_act
        else:
            b_t = np.zeros_like(c_act)
            b_t[:n] = b_act_t
        d_t = np.zeros((n4, n4))
        d_t[:n, :n] = ops["d_act_t"]
        return {"c_act": c_act, "b_t": b_t, "d_t": d_t, "c_rest_t": np.ascontiguousarray(c_t[:, n:]),
                "c_att": np.ascontiguousarray(ops["c_att"]), "b_torque": ops["b_torque"],
                "collocated": b_t is c_act}

    def boundaries(self, k0: int, per_step: int) -> list[int]:
        """Sample indices within the command step starting at sample ``k0`` that a chunk must start at."""
        marks = {0}
        sps, substeps = self.mirror.samples_per_substep, self._sff.substeps
        if self._sff.mode != "off":
            marks.update(i for i in range(sps, per_step, sps) if i // sps < substeps)
        if self.ratio:
            first = (-k0) % self.ratio
            marks.update(range(first, per_step, self.ratio))
        return sorted(marks)

    def run_step(self, k0: int, per_step: int, recorder) -> None:
        """Run the ``per_step`` samples of the command step starting at control sample ``k0``."""
        marks = self.boundaries(k0, per_step) + [per_step]
        for a, b in zip(marks[:-1], marks[1:], strict=True):
            self.generic(k0 + a)
            if b - a > 1:
                self._run_chunk(k0 + a + 1, b - a - 1, recorder)
            interrupt.poll()  # a SIGINT/SIGTERM held by the runner stops the step between chunks

    def _buffers(self, m: int, reuse: bool) -> dict:
        """Work arrays for a chunk of ``m`` samples; reused between chunks when the recorder copies what it keeps."""
        n, n_rest = self.mirror.n_actuators, self._ops["c_rest_t"].shape[1]
        shapes = {"req": (3, m, n), "f2": (1, m, n), "wp": (m, n), "wa": (m, n), "disp": (m, n), "pm": (m, n),
                  "f1": (m, n), "held": (m, n), "new": (m, n), "sat": (m, n), "y_rest": (m, n_rest), "rate": (m, 3)}
        if not reuse or self._work is None or self._work["wp"].shape[0] < m:
            size = m if not reuse else max(m, self._capacity)
            work = {k: np.empty((*v[:-2], size, v[-1]) if len(v) == 3 else (size, v[-1]),
                                dtype=bool if k == "sat" else float) for k, v in shapes.items()}
            if not reuse:
                return work
            self._work, self._capacity = work, size
        w = self._work
        return {k: (w[k][:, :m] if len(v) == 3 else w[k][:m]) for k, v in shapes.items()}

    def _run_chunk(self, k_start: int, m: int, recorder) -> None:
        """Samples ``k_start .. k_start + m - 1`` in the kernel, then the recorder and the stability check."""
        mirror, plant, act = self.mirror, self.plant, self.mirror.actuator
        meas, torque = self.generic.state()
        w = self._buffers(m, reuse=hasattr(recorder, "sample_block"))
        # attitude and LOS outputs only where a recorder that says which rows it keeps keeps them
        need = recorder.rows_kept(m) if hasattr(recorder, "rows_kept") else np.ones(m, bool)
        times = (k_start + np.arange(m)) * self.dt
        req = shaped_block(mirror.command_shaper, times, out=w["req"])
        f2 = shaped_block(mirror.force_shaper, times, rows=1, out=w["f2"])[0]
        f3 = dynamic_block(mirror.dynamic, req[1], req[2])
        wp, wa = noise_rows([mirror.position_noise, act.noise], m, out=[w["wp"], w["wa"]])
        torque = np.array(torque, dtype=float)
        ops = self._ops
        ft = ops["b_torque"] @ torque
        s = np.array(meas.actuator_displacement, dtype=float)
        n = mirror.n_actuators
        # live views of the elements' state: the kernel advances them in place; the counters come back below
        ctl, ext, chain, avg = (mirror.kernel_state(), mirror.extrapolator.kernel_state(), act.kernel_state(),
                                mirror.averager.kernel_state())
        sens_z = mirror.sensor.kernel_state().state if mirror.sensor is not None else self._no_sensor_z
        der_z = mirror.derivative.kernel_state().state
        s_prev, act_z = chain.previous_displacement_m, chain.memory
        kp, kda, kd2a = self._gains
        done, diverged, ext_i, avg_i, avg_count = self.kernel(
            req[0], f2, f3, wp, wa, s, ft, mirror.sensor is not None, self._sens_m, sens_z, self._qpos, self._der_m,
            der_z, ctl.fused_feedback, kp, kda, kd2a, ctl.alpha, ctl.beta, not ext.identity, self._ext_w,
            ext.history, ext.index, self._qact, chain.flag_limit_n, chain.saturate, chain.saturation_n, self._lag,
            act_z, chain.friction_n, s_prev, avg.forces, avg.positions, avg.index, avg.count, self._coef,
            self._split, ops["c_act"], ops["b_t"], ops["d_t"], ops["c_rest_t"], ops["c_att"], plant.q, plant.v,
            act_z[0] @ ops["b_t"][:n], act_z[1] @ ops["b_t"][:n], need, self.divergence,
            w["disp"], w["pm"], w["f1"], w["held"], w["new"], w["sat"], w["y_rest"], w["rate"])
        if not ext.identity:
            mirror.extrapolator.set_kernel_state(replace(ext, index=ext_i))
        mirror.averager.set_kernel_state(replace(avg, index=avg_i, count=avg_count))
        mirror.set_kernel_state(replace(ctl, samples_since_command=ctl.samples_since_command + done))
        act.set_kernel_state(replace(chain, previous_displacement_m=s_prev))
        plant.set_held_input(w["new"][done - 1], torque)
        y_rest = w["y_rest"]
        block = SampleBlock(
            time_s=times[:done] + self.dt, force_held_n=w["held"][:done], force_n=w["new"][:done],
            delay_s=self.tau, delay_fraction=mirror.config.delay.fraction, pd2_n=w["f1"][:done],
            static_n=f2[:done], dynamic_n=f3[:done], saturated=w["sat"][:done], measured_m=w["pm"][:done],
            requested_m=req[0, :done], torque_nm=np.broadcast_to(torque, (done, 3)),
            actuator_displacement=w["disp"][:done], attitude=y_rest[:done, :3], attitude_rate=w["rate"][:done],
            los_points=y_rest[:done, 3:].reshape(done, self._n_los, 6))
        if hasattr(recorder, "sample_block"):
            recorder.sample_block(block)
        else:
            for row in block.rows():
                recorder.sample(*row)
        self.generic.observe(block.actuator_displacement, block.time_s)  # the sensor-range count (runner)
        last = block.actuator_displacement[-1].copy()
        self.generic.set_state(last, block.attitude[-1].copy(), block.attitude_rate[-1].copy(),
                               block.los_points[-1].copy())
        if diverged:
            self.generic.check(last, float(block.time_s[-1]))
            raise RuntimeError("the fused kernel stopped early without a divergence")  # a bug, not a user error
