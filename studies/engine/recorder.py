"""Closed-loop results: decimated time histories, per-command-step metrics, and their HDF5 file.

Per command step (study §11): the largest actuator error |S − p_cmd| over the final settled window of the
step, the fraction of the step after which every actuator stays within the tolerance (±200 nm), and the
largest force magnitude (against the 0.2 N saturation).

The file is written as the run goes into ``<name>.partial.h5``, laid out for the planned steps when the run
starts (fixed-size datasets, so its structure never changes afterwards); each finished command step is written
and flushed before a ``progress`` counter that makes it visible, so a run killed at any point leaves a file
whose finished steps :func:`read_results` reads. A complete run is then written compactly onto ``<name>.h5``;
an incomplete one stays beside it as ``<name>.partial.h5`` (attribute ``complete`` false), never replacing a
complete result (``docs/design/interrupted-runs.md``).
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np

from activemirror.atomic import atomic_write
from activemirror.control.mirror import MirrorCommand
from activemirror.errors import ConfigError, ModelFileError
from activemirror.plant import Measurement

__all__ = ["Recorder", "SampleBlock", "HISTORY_FIELDS", "STEP_FIELDS", "read_results"]

logger = logging.getLogger(__name__)

#: Decimated histories: name → (per-sample shape suffix, unit); "a" stands for the actuators, "l" for the
#: line-of-sight grids of the plant.
HISTORY_FIELDS = {
    "time_s": ((), "s"),
    "requested_m": (("a",), "m"),
    "measured_m": (("a",), "m"),
    "displacement_m": (("a",), "m"),
    "force_n": (("a",), "N"),
    "pd2_n": (("a",), "N"),
    "static_n": (("a",), "N"),
    "dynamic_n": (("a",), "N"),
    "saturated": (("a",), "-"),
    "attitude_rad": ((3,), "rad"),
    "torque_nm": ((3,), "N m"),
    "los_points": (("l", 6), "m, rad"),
}
#: Per command step metrics: name → unit.
STEP_FIELDS = {
    "step_start_s": "s",
    "max_error_settled_m": "m",
    "settle_fraction": "-",
    "max_force_n": "N",
    "any_saturated": "-",
    "los_points_end": "m, rad",
    "target_m": "m",
}


class SampleBlock(NamedTuple):
    """Consecutive control samples at once (the fused loop's output): every array has the samples first.

    The arrays are valid during the ``sample_block`` call only (the producer may reuse them): a recorder copies
    what it keeps.  A recorder with ``rows_kept(m)`` may receive NaN ``attitude``, ``attitude_rate`` and
    ``los_points`` in the rows it does not keep (except the last one).

    Row ``i`` holds what :meth:`Recorder.sample` receives for one sample: the time at its end ``time_s[i]``, the
    command (fields of :class:`~activemirror.control.mirror.MirrorCommand`), the torque held ``torque_nm[i]``
    and the measurement at its end (fields of :class:`~.plant.Measurement`).
    """

    time_s: np.ndarray  # (m,) [s]
    force_held_n: np.ndarray  # (m, n_a) [N]
    force_n: np.ndarray  # (m, n_a) [N]
    delay_s: float
    delay_fraction: float
    pd2_n: np.ndarray  # (m, n_a) [N]
    static_n: np.ndarray  # (m, n_a) [N]
    dynamic_n: np.ndarray  # (m, n_a) [N]
    saturated: np.ndarray  # (m, n_a) bool
    measured_m: np.ndarray  # (m, n_a) [m]
    requested_m: np.ndarray  # (m, n_a) [m]
    torque_nm: np.ndarray  # (m, 3) [N m]
    actuator_displacement: np.ndarray  # (m, n_a) [m]
    attitude: np.ndarray  # (m, 3) [rad]
    attitude_rate: np.ndarray  # (m, 3) [rad/s]
    los_points: np.ndarray  # (m, n_los, 6) [m, rad]

    def __len__(self) -> int:  # noqa: D105  (number of samples, not of fields)
        return int(self.time_s.shape[0])

    def rows(self):
        """``(t, cmd, torque, meas)`` per sample, as the per-sample recorder protocol receives them."""
        for i in range(self.time_s.shape[0]):
            cmd = MirrorCommand(self.force_held_n[i], self.force_n[i], self.delay_s, self.delay_fraction,
                                self.pd2_n[i], self.static_n[i], self.dynamic_n[i], self.saturated[i],
                                self.measured_m[i], self.requested_m[i])
            meas = Measurement(self.actuator_displacement[i], self.attitude[i], self.attitude_rate[i],
                               self.los_points[i])
            yield float(self.time_s[i]), cmd, self.torque_nm[i], meas


def _nan_ignoring_max(current: float, values: np.ndarray) -> float:
    """``max(current, v)`` folded over ``values`` as Python's ``max`` does it (a NaN never wins)."""
    values = values[~np.isnan(values)]
    return max(current, float(values.max())) if values.size else current


class Recorder:
    """Collects one closed-loop run; optionally streams it to an HDF5 file.

    Parameters
    ----------
    n_actuators : int
    dt : float
        Control sample period [s].
    step_s : float
        Command step length [s].
    decimate : int
        Keep every ``decimate``-th sample of the histories (metrics use every sample).
    path : Path, optional
        Results file ``<name>.h5``, written as ``<name>.partial.h5`` while the run goes (module docstring);
        None keeps everything in memory only.
    attrs : dict, optional
        Run description stored as file attributes (configuration, model identity, versions, seeds).
    tolerance_m : float
        Precision requirement [m] (study §11: 200 nm).
    settled_fraction : float
        Final fraction of each step over which ``max_error_settled_m`` is taken.
    n_los : int
        Number of line-of-sight grids (the plant's ``n_los``, as :func:`~.runner.run_closed_loop` passes it; the
        default is the reference model's three secondary-mirror grids and image sensor).
    """

    def __init__(self, n_actuators: int, dt: float, step_s: float, *, decimate: int = 1, path: Path | None = None,
                 attrs: dict | None = None, tolerance_m: float = 200e-9, settled_fraction: float = 0.2,
                 n_los: int = 4):
        self.n_actuators, self.dt, self.step_s = n_actuators, dt, step_s
        self.decimate = max(int(decimate), 1)
        self.tolerance_m, self.settled_fraction = tolerance_m, settled_fraction
        self.n_los = n_los
        self.per_step = round(step_s / dt)
        self.path = Path(path) if path is not None else None
        self.attrs = dict(attrs or {})
        self.histories = {name: [] for name in HISTORY_FIELDS}
        self.steps = {name: [] for name in STEP_FIELDS}
        self._h5 = None
        self.n_steps: int | None = None
        self._written_steps = 0
        self._written_rows = 0
        self._k_total = 0

    # -------------------------------------------------------------------------------------------- stream
    def begin_step(self, index: int, t0: float, target_m: np.ndarray) -> None:
        """Start command step ``index`` at ``t0`` [s] towards ``target_m``."""
        if self.path is not None and self._h5 is None and self._written_steps == 0:
            self._open()
        self._target = np.asarray(target_m, dtype=float)
        self._t0 = t0
        self._i = 0
        self._last_out = -1
        self._max_settled = 0.0
        self._max_force = 0.0
        self._any_sat = False
        self._settle_start = self.per_step - max(1, round(self.settled_fraction * self.per_step))
        self._rows = {name: [] for name in HISTORY_FIELDS}
        self._los_end = None

    def sample(self, t: float, cmd, torque: np.ndarray, meas) -> None:
        """One control sample: the command applied and the measurement at its end (time ``t``)."""
        error = float(np.max(np.abs(meas.actuator_displacement - self._target)))
        if error > self.tolerance_m:
            self._last_out = self._i
        if self._i >= self._settle_start:
            self._max_settled = max(self._max_settled, error)
        self._max_force = max(self._max_force, float(np.max(np.abs(cmd.force_n))))
        self._any_sat = self._any_sat or bool(cmd.saturated.any())
        if self._k_total % self.decimate == 0:
            rows = self._rows
            rows["time_s"].append(t)
            rows["requested_m"].append(cmd.requested_m)
            rows["measured_m"].append(cmd.measured_m)
            rows["displacement_m"].append(meas.actuator_displacement)
            rows["force_n"].append(cmd.force_n)
            rows["pd2_n"].append(cmd.pd2_n)
            rows["static_n"].append(cmd.static_n)
            rows["dynamic_n"].append(cmd.dynamic_n)
            rows["saturated"].append(cmd.saturated)
            rows["attitude_rad"].append(meas.attitude)
            rows["torque_nm"].append(np.array(torque, dtype=float))
            rows["los_points"].append(meas.los_points)
        self._los_end = meas.los_points
        self._i += 1
        self._k_total += 1

    def rows_kept(self, m: int) -> np.ndarray:
        """Which of the next ``m`` samples the decimated histories keep (bool (m,)); metrics use every sample."""
        return (self._k_total + np.arange(m)) % self.decimate == 0

    def sample_block(self, block: SampleBlock) -> None:
        """Consecutive samples at once: the same metrics and rows as :meth:`sample` called for each row."""
        m = len(block)
        if m == 0:
            return
        error = np.max(np.abs(block.actuator_displacement - self._target), axis=1)
        index = self._i + np.arange(m)
        out = np.flatnonzero(error > self.tolerance_m)
        if out.size:
            self._last_out = int(index[out[-1]])
        self._max_settled = _nan_ignoring_max(self._max_settled, error[index >= self._settle_start])
        self._max_force = _nan_ignoring_max(self._max_force, np.max(np.abs(block.force_n), axis=1))
        self._any_sat = self._any_sat or bool(block.saturated.any())
        keep = np.flatnonzero((self._k_total + np.arange(m)) % self.decimate == 0)
        if keep.size:
            rows = self._rows
            rows["time_s"].extend(block.time_s[keep].tolist())
            for name, values in (("requested_m", block.requested_m), ("measured_m", block.measured_m),
                                 ("displacement_m", block.actuator_displacement), ("force_n", block.force_n),
                                 ("pd2_n", block.pd2_n), ("static_n", block.static_n),
                                 ("dynamic_n", block.dynamic_n), ("saturated", block.saturated),
                                 ("attitude_rad", block.attitude), ("torque_nm", block.torque_nm),
                                 ("los_points", block.los_points)):
                rows[name].extend(values[keep])
        self._los_end = np.array(block.los_points[-1])  # the block's arrays may be reused by its producer
        self._i += m
        self._k_total += m

    def end_step(self) -> None:
        """Close the command step: metrics, and append it to the file."""
        metrics = {
            "step_start_s": self._t0,
            "max_error_settled_m": self._max_settled,
            "settle_fraction": (self._last_out + 1) / self.per_step,
            "max_force_n": self._max_force,
            "any_saturated": self._any_sat,
            "los_points_end": self._los_end,
            "target_m": self._target,
        }
        for name, value in metrics.items():
            self.steps[name].append(value)
        for name, rows in self._rows.items():
            self.histories[name].extend(rows)
        if self._h5 is not None:
            self._append_file(metrics)

    def plan(self, n_steps: int) -> None:
        """Announce the number of command steps of the run (the runner calls it before the first step): the
        results file is laid out for them when the first step begins.

        Raises
        ------
        ConfigError
            If the decimated histories of the run would not fit in memory or, with a ``path``, on its disk.
        """
        self.n_steps = int(n_steps)
        rows = -(-self.n_steps * self.per_step // self.decimate)
        per_row = 8 * (1 + 8 * self.n_actuators + 6 + 6 * self.n_los) + self.n_actuators
        need = rows * per_row
        room = {"of memory": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")}
        if self.path is not None:
            existing = next(p for p in (self.path.parent, *self.path.parent.parents) if p.exists())
            room["free on its disk"] = shutil.disk_usage(existing).free
        where, available = min(room.items(), key=lambda kv: kv[1])
        if need > available:
            raise ConfigError(f"{self.path or 'the run'}: {self.n_steps} command steps of {self.per_step} samples, kept "
                              f"every {self.decimate}, make {need / 1e9:.3g} GB of histories, more than the "
                              f"{available / 1e9:.3g} GB {where}; keep fewer samples (study key "
                              "output.decimate) or run fewer steps")

    def close(self, complete: bool = True) -> None:
        """Finish the file: a complete run replaces ``path``, an incomplete one is kept beside it as
        ``<name>.partial.h5`` (``complete`` false), so an earlier complete result is never replaced by less."""
        if self._h5 is None:
            return
        self._h5.close()
        self._h5 = None
        attrs = {**self.attrs, "complete": bool(complete), "completed_steps": self._written_steps}
        if complete:
            _compact(self._partial, self.path, attrs)
            self._partial.unlink(missing_ok=True)
            logger.info("results written to %s (%d command steps)", self.path, self._written_steps)
        elif self._written_steps == 0:
            self._partial.unlink(missing_ok=True)
            logger.warning("no command step finished: nothing written (%s unchanged)", self.path)
        else:
            _compact(self._partial, self._partial, attrs)
            kept = "; the earlier complete result in it is unchanged" if self.path.is_file() else ""
            logger.warning("incomplete run: %d of %s command steps kept in %s (not %s%s)", self._written_steps,
                           self.n_steps or "?", self._partial, self.path.name, kept)

    # ------------------------------------------------------------------------------------------- results
    def history(self, name: str) -> np.ndarray:
        """A decimated history as an array (samples first)."""
        return np.asarray(self.histories[name])

    def step_metric(self, name: str) -> np.ndarray:
        """A per-command-step metric as an array."""
        return np.asarray(self.steps[name])

    # --------------------------------------------------------------------------------------------- file
    def _shape(self, suffix) -> tuple:
        return tuple(self.n_actuators if s == "a" else (self.n_los if s == "l" else s) for s in suffix)

    def _open(self) -> None:
        """Lay out ``<name>.partial.h5`` for the planned steps: fixed-size datasets allocated at once, so that the
        file's structure never changes while the steps are written (a killed run leaves a readable file)."""
        if self.n_steps is None:
            raise ConfigError(f"{self.path}: the recorder needs the number of command steps before the first one "
                              "(plan(n_steps); run_closed_loop calls it)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._partial = self.path.with_name(self.path.stem + ".partial.h5")
        rows = -(-self.n_steps * self.per_step // self.decimate)  # samples k with k % decimate == 0
        tmp = self._partial.with_name(f"{self._partial.name}.{os.getpid()}.tmp")
        try:
            with h5py.File(tmp, "w") as h5:
                h5.attrs.update({"format": "activemirror.run", "schema_version": 1, "complete": False,
                                 "completed_steps": 0, "planned_steps": self.n_steps, "dt_s": self.dt,
                                 "command_step_s": self.step_s, "decimate": self.decimate,
                                 "tolerance_m": self.tolerance_m, "settled_fraction": self.settled_fraction})
                for key, value in self.attrs.items():
                    h5.attrs[key] = value
                _fixed(h5, "progress", (2,), np.int64, "steps, rows").write_direct(np.zeros(2, np.int64))
                for name, (suffix, unit) in HISTORY_FIELDS.items():
                    _fixed(h5, f"history/{name}", (rows, *self._shape(suffix)),
                           bool if name == "saturated" else float, unit)
                for name, unit in STEP_FIELDS.items():
                    shape = {"los_points_end": (self.n_los, 6), "target_m": (self.n_actuators,)}.get(name, ())
                    _fixed(h5, f"steps/{name}", (self.n_steps, *shape), bool if name == "any_saturated" else float,
                           unit)
            os.replace(tmp, self._partial)
        finally:
            tmp.unlink(missing_ok=True)
        self._h5 = h5py.File(self._partial, "r+")

    def _append_file(self, metrics: dict) -> None:
        h5 = self._h5
        n_rows = len(self._rows["time_s"])
        if self._written_steps >= self.n_steps:
            raise ConfigError(f"{self.path}: more command steps than the {self.n_steps} planned")
        if n_rows:
            for name, rows in self._rows.items():
                h5["history"][name][self._written_rows:self._written_rows + n_rows] = np.asarray(rows)
        for name, value in metrics.items():
            h5["steps"][name][self._written_steps] = value
        h5.flush()  # the step's data on disk before the counter that makes it visible
        self._written_rows += n_rows
        self._written_steps += 1
        h5["progress"][...] = (self._written_steps, self._written_rows)
        h5.flush()


def _fixed(h5, name: str, shape: tuple, dtype, unit: str):
    """A dataset of fixed size, allocated when created and never filled: later writes touch its data only."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dcpl.set_fill_time(h5py.h5d.FILL_TIME_NEVER)
    ds = h5.create_dataset(name, shape=shape, dtype=dtype, dcpl=dcpl, track_times=False)
    ds.attrs["unit"] = unit
    return ds


def _read_groups(h5) -> tuple[dict, dict, dict]:
    """(attrs, history, steps) of an open run file; a file still being written (or killed while written) gives
    its finished steps only (its ``progress`` counter)."""
    attrs = dict(h5.attrs)
    if "progress" in h5:
        n_steps, n_rows = (int(v) for v in h5["progress"][()])
        attrs.update(complete=False, completed_steps=n_steps)
        history = {k: v[:n_rows] for k, v in h5["history"].items()}
        steps = {k: v[:n_steps] for k, v in h5["steps"].items()}
    else:
        history = {k: v[()] for k, v in h5["history"].items()}
        steps = {k: v[()] for k, v in h5["steps"].items()}
    return attrs, history, steps


def _compact(source: Path, target: Path, attrs: dict) -> None:
    """Write the finished steps of the run file ``source``, its attributes updated by ``attrs``, to ``target``
    atomically (compressed, exact lengths, no progress counter)."""
    with h5py.File(source, "r") as h5:
        attrs = {**dict(h5.attrs), **attrs}
        _, history, steps = _read_groups(h5)
        units = {f"{g}/{k}": h5[g][k].attrs.get("unit", "-") for g in ("history", "steps") for k in h5[g]}

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as out:
            out.attrs.update(attrs)
            for group, data in (("history", history), ("steps", steps)):
                for k, v in data.items():
                    big = v.size > 4096 and v.ndim and v.shape[0] > 1
                    ds = out.create_dataset(f"{group}/{k}", data=v, compression="gzip" if big else None,
                                            compression_opts=1 if big else None)
                    ds.attrs["unit"] = units[f"{group}/{k}"]

    atomic_write(target, write)


def read_results(path: str | Path) -> dict:
    """Read a results file: ``{"attrs": {...}, "history": {name: array}, "steps": {name: array}}``.

    A ``<name>.partial.h5`` that a run is still writing, or that a killed run left, gives its finished steps
    (``attrs["complete"]`` false, ``attrs["completed_steps"]`` their number).

    Raises
    ------
    ModelFileError
        If the file is missing or is not a results file.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: results file not found")
    try:
        with h5py.File(path, "r", locking=False) as h5:  # also a file a run is still writing
            attrs, history, steps = _read_groups(h5)
    except (OSError, KeyError) as err:
        raise ModelFileError(f"{path}: not a readable results file ({err})") from err
    return {"attrs": attrs, "history": history, "steps": steps}
