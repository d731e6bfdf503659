"""Sweeps on Dask distributed: design expansion and validation, distributed equals serial, resume, lost workers."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.studies.sweep import load_sweep, run_sweep, sweep_from_dict

STUDY = {"name": "s", "history": {"kind": "step", "steps": 2}, "output": {"decimate": 20}}


def _sweep(design, **extra):
    return sweep_from_dict({"name": "t", "study": STUDY, "design": design, **extra}, source="t.yaml")


def test_grid_is_every_combination_and_random_is_seeded():
    grid = _sweep({"kind": "grid", "parameters": {"controller.delay_fraction": [0.25, 0.5, 0.75],
                                                  "reduction.damping": [0.002, 0.005]}})
    assert len(grid.points) == 6 and len({p.id for p in grid.points}) == 6
    assert {dict(p.params)["reduction.damping"] for p in grid.points} == {0.002, 0.005}
    assert all(p.config.controller.delay_fraction == dict(p.params)["controller.delay_fraction"] for p in grid.points)
    design = {"kind": "random", "samples": 5, "seed": 3,
              "parameters": {"controller.delay_fraction": {"uniform": [0.1, 0.8]},
                             "reduction.damping": {"loguniform": [0.001, 0.02]},
                             "controller.seed": {"integers": [0, 9]}, "controller.control_hz": {"choice": [4000, 2800]}}}
    a, b = _sweep(design), _sweep(design)
    assert [p.params for p in a.points] == [p.params for p in b.points]
    assert [p.params for p in _sweep({**design, "seed": 4}).points] != [p.params for p in a.points]
    for p in a.points:
        v = dict(p.params)
        assert 0.1 <= v["controller.delay_fraction"] <= 0.8 and 0.001 <= v["reduction.damping"] <= 0.02
        assert p.config.controller.control_hz in (4000, 2800) and isinstance(p.config.controller.seed, int)


@pytest.mark.parametrize(("design", "extra", "message"), [
    ({"parameters": {"controller.delay_fractio": [0.5]}}, {},
     r"unknown parameter path 'controller.delay_fractio': 'delay_fractio' is not one of \[.*'delay_fraction'"),
    ({"parameters": {"histroy.steps": [1]}}, {}, r"'histroy' is not one of \['controller', 'history'"),
    ({"parameters": {"controller.delay_fraction": [1.5]}}, {}, r"controller.delay_fraction = 1.5: must be <= 0.99"),
    ({"parameters": {"controller.delay_fraction": 0.5}}, {}, r"a grid needs a non-empty list"),
    ({"kind": "random", "samples": 2, "seed": 0, "parameters": {"reduction.damping": {"normal": [0, 1]}}}, {},
     r"a random design needs one of"),
    ({"kind": "lhs", "parameters": {"reduction.damping": [0.01]}}, {}, r"design.kind = 'lhs'"),
    ({"parameters": {"reduction.damping": [0.01]}}, {"metrics": ["precision"]}, r"'precision' is not a metric"),
    ({"parameters": {"reduction.damping": [0.01]}}, {"workers": 2}, r"unknown key workers"),
])
def test_bad_sweeps_are_rejected_with_the_path(design, extra, message):
    with pytest.raises(ConfigError, match=message):
        _sweep(design, **extra)


def test_sweep_file_names_a_shipped_study_and_needs_a_variant_when_it_has_several(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nstudy: reference:sim04_rigid_motions\ndesign: {parameters: {history.steps: [1]}}\n")
    with pytest.raises(ConfigError, match=r"has variants \['stiffened_2hz', 'baseline_2hz', 'stiffened_0p25hz'\]"):
        load_sweep(path)
    path.write_text("name: s\nstudy: reference:sim04_rigid_motions\nvariant: baseline_2hz\n"
                    "design: {parameters: {history.steps: [1, 2]}}\n")
    sweep = load_sweep(path)
    assert [p.config.history.steps for p in sweep.points] == [1, 2]
    assert sweep.points[0].config.model.hinge == "baseline" and sweep.points[0].config.history.amplitude_m == 5e-4


# ------------------------------------------------------------------------------------- on the coarse model


@pytest.fixture(scope="module")
def coarse_path(tmp_path_factory):
    from activemirror.fem_import.reference import build_reference_model

    return build_reference_model("coarse", out_dir=tmp_path_factory.mktemp("coarse"), figures=False)


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _coarse_sweep(path, values, steps=2):
    return sweep_from_dict({"name": "d", "study": {**STUDY, "model": {"path": str(path)}},
                            "overrides": {"history.steps": steps},
                            "design": {"parameters": {"controller.delay_fraction": values}},
                            "metrics": ["max_error_end_nm", "settle_fraction_max", "max_force_n", "los_all_nm"]},
                           source="d.yaml")


def _metrics(summary):
    return {r["id"]: np.array([r[m] for m in ("max_error_end_nm", "settle_fraction_max", "max_force_n",
                                              "los_all_nm")]) for r in summary.rows}


@pytest.mark.mystran
def test_two_workers_equal_serial_and_resume_reruns_only_the_deleted_point(coarse_path, client, tmp_path):
    sweep = _coarse_sweep(coarse_path, [0.25, 0.5])
    dist = run_sweep(sweep, tmp_path / "dist", client=client, progress=False)
    serial = run_sweep(sweep, tmp_path / "serial", serial=True, progress=False)
    assert (dist.done, dist.failed, serial.done) == (2, 0, 2), (dist.rows, serial.rows)
    pids = {r["id"]: int((tmp_path / "dist" / "points" / f"{r['id']}.attempts").read_text().split()[0])
            for r in dist.rows}
    assert os.getpid() not in pids.values()  # the distributed points ran in worker processes
    d, s = _metrics(dist), _metrics(serial)
    for pid in d:
        np.testing.assert_allclose(d[pid], s[pid], rtol=1e-12)
        assert d[pid][0] <= 200.0  # study §11: the step settles within ±200 nm at the end of each step
    assert (tmp_path / "dist" / "summary.md").is_file()
    assert (tmp_path / "dist" / "figures" / "max_error_end_nm_vs_controller_delay_fraction.png").is_file()
    # resume: delete one point's result, re-run: only that point runs again, with the same numbers
    first, second = (p.id for p in sweep.points)
    mtime = (tmp_path / "dist" / "points" / f"{second}.json").stat().st_mtime_ns
    (tmp_path / "dist" / "points" / f"{first}.json").unlink()
    again = run_sweep(sweep, tmp_path / "dist", client=client, progress=False)
    assert (again.done, again.skipped, again.retried) == (1, 1, 0)
    assert (tmp_path / "dist" / "points" / f"{second}.json").stat().st_mtime_ns == mtime
    for pid in (first, second):  # one start each: the rerun point once more, the finished one not again
        assert len((tmp_path / "dist" / "points" / f"{pid}.attempts").read_text().splitlines()) == 1
    assert int((tmp_path / "dist" / "points" / f"{second}.attempts").read_text().split()[0]) == pids[second]
    for pid, values in _metrics(again).items():
        np.testing.assert_allclose(values, d[pid], rtol=1e-12)


def _kill_first_running_point(points_dir, stop, killed):
    """Kill (SIGKILL) the worker of the first point that has started but not finished, once a point finished."""
    while not stop.is_set():
        finished = {p.name[:-5] for p in points_dir.glob("*.json")}
        if finished:
            for attempts in points_dir.glob("*.attempts"):
                pid_ = attempts.name[:-9]
                lines = attempts.read_text().splitlines()
                if pid_ not in finished and len(lines) == 1:
                    os.kill(int(lines[0].split()[0]), signal.SIGKILL)
                    killed.append(pid_)
                    return
        time.sleep(0.02)


@pytest.mark.mystran
def test_a_killed_worker_loses_only_its_running_point(coarse_path, client, tmp_path):
    sweep = _coarse_sweep(coarse_path, [0.2, 0.4, 0.6], steps=4)
    points = tmp_path / "points"
    points.mkdir()
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_first_running_point, args=(points, stop, killed), daemon=True)
    killer.start()
    try:
        summary = run_sweep(sweep, tmp_path, client=client, progress=False)
    finally:
        stop.set()
        killer.join(5)
    assert len(killed) == 1, "no point was running when the first one finished"
    rows = {r["id"]: r for r in summary.rows}
    assert all(r["status"] == "ok" for r in rows.values()), rows
    assert rows[killed[0]]["attempts"] == 2 and summary.retried == 1
    assert sum(r["attempts"] for r in rows.values()) == 4  # the finished points were not run again
    serial = run_sweep(sweep, tmp_path / "serial", serial=True, progress=False)
    for pid, values in _metrics(serial).items():
        np.testing.assert_allclose(_metrics(summary)[pid], values, rtol=1e-12)
