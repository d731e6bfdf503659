"""Interrupted runs, by fault injection with ``os.kill`` on a child process.

A recorder killed (SIGKILL) at seeded random moments leaves a file whose finished steps read back exactly as
written (the writer's data are a known function of the sample index); SIGINT and SIGTERM stop a study run at
its next sample with status 130 and 143, keep the finished steps beside the earlier complete result and leave
that result, its JSON and its figures as they were; the finished steps of an interrupted or killed rerun
equal those of the complete run of the same study (same seeds: the independent reference).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from activemirror import interrupt
from activemirror.studies.engine.recorder import read_results

WRITER = '''
import sys
import numpy as np
from activemirror.studies.engine.recorder import Recorder, SampleBlock

path, n_steps = sys.argv[1], int(sys.argv[2])
n_a, per, dt, dec = 20, 200, 1e-3, 3
rec = Recorder(n_a, dt, per * dt, decimate=dec, path=path, n_los=4)
rec.plan(n_steps)
print("ready", flush=True)
for j in range(n_steps):
    rec.begin_step(j, j * per * dt, np.full(n_a, float(j)))
    k = j * per + np.arange(per)
    a = k[:, None] * 1e-9 + np.arange(n_a)[None, :] * 1e-12
    rec.sample_block(SampleBlock(
        (k + 1) * dt, a, a, 0.0, 0.0, a, a, a, np.zeros_like(a, bool), a, a, np.zeros((per, 3)), a,
        np.zeros((per, 3)), np.zeros((per, 3)), np.zeros((per, 4, 6))))
    rec.end_step()
rec.close()
print("done", flush=True)
'''


def _check_written(path: Path, n_steps_max: int) -> int:
    """Finished steps of a recorder file written by WRITER, each value checked against the formula."""
    data = read_results(path)
    steps = int(data["attrs"]["completed_steps"])
    assert 0 <= steps <= n_steps_max
    rows = -(-steps * 200 // 3)
    k = 3 * np.arange(rows)
    np.testing.assert_array_equal(data["history"]["time_s"], (k + 1) * 1e-3)
    np.testing.assert_array_equal(data["history"]["displacement_m"],
                                  k[:, None] * 1e-9 + np.arange(20)[None, :] * 1e-12)
    np.testing.assert_array_equal(data["steps"]["target_m"], np.repeat(np.arange(steps, dtype=float)[:, None], 20, 1))
    assert data["steps"]["max_force_n"].shape == (steps,)
    return steps


def _kill_writer(path: Path, wait_steps: int, delay_s: float, live: bool = False) -> int | None:
    """Start WRITER on ``path`` (3000 steps), SIGKILL it ``delay_s`` after it has finished ``wait_steps`` steps
    (0: after it is ready; ``live``: read the file while it is written, first); the finished steps of the file it
    leaves, checked, or None if it left none."""
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path), "3000"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    partial = path.with_name(path.stem + ".partial.h5")
    while wait_steps and _progress(partial) < wait_steps:
        assert proc.poll() is None
        time.sleep(0.01)
    if live:
        assert _check_written(partial, 3000) >= wait_steps
    time.sleep(delay_s)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not path.exists()  # never a complete-looking file from an unfinished run
    if not partial.exists():  # killed before the first step began
        return None
    with h5py.File(partial, "r") as h5:  # plain h5py opens it as well
        assert h5.attrs["complete"] == False  # noqa: E712  (numpy bool)
    return _check_written(partial, 3000)


def test_a_recorder_killed_mid_run_leaves_a_readable_file(tmp_path):
    assert _kill_writer(tmp_path / "run.h5", wait_steps=3, delay_s=0.05, live=True) >= 3


@pytest.mark.slow
def test_a_recorder_killed_at_random_moments_leaves_a_readable_file(tmp_path):
    rng = np.random.default_rng(2007)
    seen = [_kill_writer(tmp_path / f"run{i}.h5", 0, delay) for i, delay in
            enumerate([0.0, *rng.uniform(0.0, 1.0, size=5)])]
    assert sum(n is not None and n > 0 for n in seen) >= 3


def test_a_complete_recorder_file_replaces_the_partial(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["writer", str(tmp_path / "full.h5"), "12"])
    exec(compile(WRITER, "writer", "exec"), {"__name__": "writer"})  # the same writer, in this process
    assert not (tmp_path / "full.partial.h5").exists()
    assert _check_written(tmp_path / "full.h5", 12) == 12 and read_results(tmp_path / "full.h5")["attrs"]["complete"]


def test_signals_wait_for_the_next_poll_and_a_second_one_is_not_held():
    with pytest.raises(interrupt.Interrupted) as err:
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
            assert interrupt.pending() == signal.SIGTERM  # held, not raised inside the block
            interrupt.poll()
            pytest.fail("poll did not raise")
    assert err.value.signum == signal.SIGTERM and interrupt.exit_status(err.value) == 143
    with pytest.raises(interrupt.Interrupted) as err:
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)
            os.kill(os.getpid(), signal.SIGINT)  # a second signal raises at once
            time.sleep(0.01)
            pytest.fail("the second signal was held")
    assert interrupt.exit_status(err.value) == 130 and interrupt.pending() is None
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the handlers are restored


# ------------------------------------------------------------------------------------- study runs (coarse)
STEPS = 120


def _study(folder: Path, femodel: Path) -> Path:
    path = folder / "long.yaml"
    path.write_text(f"name: long\nmodel: {{path: {femodel}}}\ncontroller: {{attitude: false}}\n"
                    f"history: {{kind: random, amplitude_m: 1.0e-6, steps: {STEPS}, step_s: 0.05}}\n"
                    "output: {decimate: 20}\n")
    return path


@pytest.fixture(scope="module")
def complete_run(tmp_path_factory, coarse_femodel):
    """A folder holding the complete result of the study: (study file, output folder, reference data, the
    bytes of its files)."""
    folder = tmp_path_factory.mktemp("interrupts")
    study, out = _study(folder, coarse_femodel), folder / "out"
    proc = subprocess.run([sys.executable, "-m", "activemirror.cli", "run", str(study), "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    return study, out, read_results(out / "results" / "long.h5"), files


def _progress(path: Path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(h5["progress"][0])
    except (OSError, KeyError):
        return -1


def _rerun_and_signal(child, study, out, sig: int, after_steps: int):
    proc = child("run", study, "--out", out, "--no-progress")
    partial = out / "results" / "long.partial.h5"
    deadline = time.monotonic() + 300
    while _progress(partial) < after_steps:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err, partial


def _same_steps(partial_data, reference) -> int:
    n = int(partial_data["attrs"]["completed_steps"])
    for name, values in partial_data["steps"].items():
        np.testing.assert_array_equal(values, reference["steps"][name][:n])
    rows = partial_data["history"]["time_s"].size
    for name, values in partial_data["history"].items():
        np.testing.assert_array_equal(values, reference["history"][name][:rows])
    return n


@pytest.mark.slow
@pytest.mark.mystran
@pytest.mark.parametrize(("sig", "after", "status"), [(signal.SIGINT, 2, 130), (signal.SIGTERM, 5, 143),
                                                      (signal.SIGINT, 9, 130), (signal.SIGINT, 14, 130)])
def test_a_signal_keeps_the_finished_steps_beside_the_complete_result(complete_run, child, sig, after, status):
    study, out, reference, files = complete_run
    code, err, partial = _rerun_and_signal(child, study, out, sig, after)
    assert code == status, err
    assert "Traceback" not in err and "Exception ignored" not in err
    assert f"interrupted (stopped by {signal.Signals(sig).name})" in err and "steps kept in" in err
    for path, content in files.items():  # the earlier result, its JSON and figures: untouched
        assert path.read_bytes() == content, path
    assert not (out / "long.writing").exists()
    data = read_results(partial)
    assert data["attrs"]["complete"] == False  # noqa: E712  (numpy bool)
    assert after <= _same_steps(data, reference) < STEPS
    partial.unlink()


@pytest.mark.slow
@pytest.mark.mystran
def test_sigkill_mid_run_leaves_a_readable_partial_and_the_old_result(complete_run, child):
    study, out, reference, files = complete_run
    for after in (1, 7):
        code, _, partial = _rerun_and_signal(child, study, out, signal.SIGKILL, after)
        assert code == -signal.SIGKILL
        assert after <= _same_steps(read_results(partial), reference) < STEPS
        for path, content in files.items():
            assert path.read_bytes() == content, path
        partial.unlink()
    # the writing marker of a killed run is there (nothing was replaced, so the old files still agree) and goes
    # with the next complete run
    assert (out / "long.writing").exists()
    proc = subprocess.run([sys.executable, "-m", "activemirror.cli", "run", str(study), "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and not (out / "long.writing").exists()
    assert _same_steps(read_results(out / "results" / "long.h5"), reference) == STEPS


def test_a_signal_whose_error_was_swallowed_still_ends_the_command_as_interrupted(monkeypatch, cli):
    """As when the KeyboardInterrupt lands in a finaliser ("Exception ignored …") and the run goes on: the
    command must not end with status 0."""
    import activemirror.fem_import.cli as fem_cli

    def swallowing(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
        except KeyboardInterrupt:
            pass
        return 0

    monkeypatch.setattr(fem_cli, "_modes_command", swallowing)
    status, _, err = cli("modes", "x.op2")
    assert status == 143 and "interrupted (stopped by SIGTERM)" in err
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
