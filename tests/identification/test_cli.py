"""The ``identify`` subcommand on the toy satellite (9 actuators, every mode kept, K̄⁻¹ known exactly).

References: the toy's own flexibility (``ToySatellite.flexibility``, computed with the bus clamped) for
eq. (109); the files the command writes, read back.
"""

import argparse

import h5py
import numpy as np
import pytest

from activemirror.errors import ConfigError, ModelFileError
from activemirror.fem_import.model import save_femodel
from activemirror.fem_import.reduction.examples import toy_satellite
from activemirror.studies.identify.cli import register
from activemirror.studies.identify.workflow import IdentifyOptions, run_identify
from activemirror.studies.setup.stiffness_file import load_identified


@pytest.fixture(scope="module")
def toy_dir(tmp_path_factory):
    toy = toy_satellite(5)
    folder = tmp_path_factory.mktemp("toy")
    save_femodel(toy.fe, folder / "femodel.h5")
    return folder, np.linalg.inv(toy.flexibility)


def _parse(argv):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_static_noise_free_through_the_command_line(toy_dir, tmp_path, capsys):
    """Noise level 0, 40 random commands: the stored K̄_I is the toy's K̄ to 1e-9 (exact data, eq. (109)).

    Then 3 closed-loop steps of ±10 µm with it in the feedforward (Fig. 39 check): every step within the
    study's ±200 nm (§11); measured 26–42 nm, the level-1 noise of the operating controller.
    """
    folder, k = toy_dir
    args = _parse(["identify", str(folder), "--commands", "40", "--noise", "0", "--out", str(tmp_path),
                   "--no-progress", "--precision-steps", "3", "--precision-amplitude-m", "1e-5"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "diagonal" in out and "stiffness.h5" in out
    stored = load_identified(tmp_path / "stiffness.h5")
    assert np.linalg.norm(stored.stiffness_n_per_m - k) / np.linalg.norm(k) < 1e-9
    assert stored.attrs["method"] == "ldl" and stored.attrs["n_commands"] == 40
    assert stored.spoint_ids.shape == (9,)
    assert "largest settled error" in out
    with h5py.File(tmp_path / "stiffness.h5") as h5:
        precision = h5["precision_max_error_m"][()]
    assert precision.shape == (3,) and np.all(precision < 200e-9)
    for name in ("diagonal_elements", "diagonal_error", "off_diagonal_error", "precision"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 1000
    assert "diagonal" in (tmp_path / "errors.txt").read_text()


def test_static_optimized_with_noise_and_truncation(toy_dir, tmp_path):
    """Level 1, optimized commands, eq. (100) (all 200 elastic modes kept, so eq. (108) ≈ eq. (109))."""
    folder, k = toy_dir
    opts = IdentifyOptions(commands=200, noise=1, optimized=True, residualized=False, progress=False)
    result = run_identify(folder, tmp_path, opts)
    assert result.errors.max_abs_diagonal_pct < 0.1  # level-1 errors on 200 commands are ~1e-3 %
    assert "reference eq. (108)" in result.table and result.precision_m is None


def test_simulated_route_agrees_with_the_reference(toy_dir, tmp_path):
    """Closed loop on the modal engine, noise level 0, 10 steps of 1 s: diagonals within 1 % of K̄.

    Without noise the error left is the residual motion of the lightly damped modes at the averaged end of
    each step: the toy's first elastic modes (13.9–21 Hz) carry 0.5 % structural damping, a decay time
    1/(ζω) ≈ 2.3 s where the actuators barely damp them.  Measured: 0.34 % (this seed), 0.87 % with 0.5 s
    steps; 1 % is the stated bound.
    """
    folder, k = toy_dir
    opts = IdentifyOptions(method="simulated", commands=10, step_s=1.0, noise=0, progress=False)
    assert run_identify(folder, tmp_path, opts).errors.max_abs_diagonal_pct < 1.0


def test_options_and_files_are_checked(toy_dir, tmp_path):
    with pytest.raises(ConfigError, match="static method only"):
        IdentifyOptions(method="simulated", residualized=False)
    with pytest.raises(ConfigError, match="noise level"):
        IdentifyOptions(noise=5)
    with pytest.raises(ModelFileError, match="femodel.h5"):
        run_identify(tmp_path, tmp_path / "out", IdentifyOptions(progress=False))
    with pytest.raises(ModelFileError, match="does not exist"):
        load_identified(tmp_path / "missing.h5")
    with pytest.raises(ModelFileError, match="is not an activemirror.identification v1 file"):
        load_identified(toy_dir[0] / "femodel.h5")


def test_sigma_from_run_and_the_saturation_of_the_precision_check(toy_dir, tmp_path):
    """σ_p, σ_F from a §9 reference run; one ±100 µm step with the Table 3 saturation and with it lifted.

    The toy's own K̄ says the static feedforward of that step needs up to |K̄ p_req| ≈ 0.5 N, above the 0.2 N
    the actuators deliver (Table 3): clipped, the mirror stays tens of µm short; with the range widened at the
    same 16-bit resolution it settles to within a micrometre (0.2 µm measured).
    """
    from activemirror.studies.engine.histories import random_shapes

    folder, k = toy_dir
    demand = np.abs(random_shapes(np.random.default_rng(2008), 9, 1e-4, 1).positions_m @ k).max()
    assert demand > 0.2  # the history of _precision (seed + 1) needs more than the saturation
    errors = {}
    for lift in (False, True):
        opts = IdentifyOptions(commands=40, noise=1, sigma_from_run=True, precision_steps=1, lift_saturation=lift,
                               progress=False)
        errors[lift] = run_identify(folder, tmp_path / str(lift), opts).precision_m.max()
    assert errors[False] > 1e-5 and errors[True] < 1e-6, errors
    attrs = load_identified(tmp_path / "True" / "stiffness.h5").attrs
    assert '"sigma_from_run": true' in attrs["options"]


def test_too_few_commands_fail_before_the_closed_loop(toy_dir, tmp_path, monkeypatch):
    """n < n_act + 1 (toy: 9 actuators, 10 unknowns per row) is refused before any simulation is started."""
    import activemirror.studies.identify.closed_loop as closed_loop
    from activemirror.errors import IdentificationError

    def never(*args, **kwargs):
        raise AssertionError("the closed loop must not run")

    monkeypatch.setattr(closed_loop, "simulated_data", never)
    opts = IdentifyOptions(method="simulated", commands=9, progress=False)
    with pytest.raises(IdentificationError, match=r"9 commands for n_act = 9 .* at least 10"):
        run_identify(toy_dir[0], tmp_path, opts)
    assert not (tmp_path / "stiffness.h5").exists()


@pytest.mark.parametrize("argv, message", [
    (["--commands", "0"], "commands >= 1"),
    (["--step-s", "0"], "step_s > 0"),
    (["--step-s", "0.3333"], "not a whole number of 4000 Hz control samples"),
    (["--settle-fraction", "1.0"], "settle_fraction"),
    (["--cutoff-hz", "-1"], "cutoff_hz"),
    (["--amplitude-m=-1e-5"], "amplitude_m > 0"),
])
def test_bad_option_values_are_one_clear_error(toy_dir, tmp_path, argv, message):
    args = _parse(["identify", str(toy_dir[0]), "--method", "simulated", "--out", str(tmp_path), "--no-progress",
                   *argv])
    with pytest.raises(ConfigError, match=message):
        args.func(args)


def test_bad_choices_are_refused_by_the_parser(toy_dir, tmp_path):
    for argv in (["--noise", "4"], ["--method", "dynamic"], ["--commands", "many"]):
        with pytest.raises(SystemExit):
            _parse(["identify", str(toy_dir[0]), "--out", str(tmp_path), *argv])


def test_the_cutoff_default_depends_on_the_method(toy_dir, tmp_path):
    """Simulated: SIMULATED_CUTOFF_HZ (module Notes of workflow); static: the §3 1000 Hz; stored in the file."""
    from activemirror.studies.identify.workflow import FULL_CUTOFF_HZ, SIMULATED_CUTOFF_HZ

    assert IdentifyOptions(method="simulated").cutoff_hz == SIMULATED_CUTOFF_HZ < FULL_CUTOFF_HZ
    assert IdentifyOptions(method="static").cutoff_hz == FULL_CUTOFF_HZ
    assert IdentifyOptions(method="simulated", cutoff_hz=400.0).cutoff_hz == 400.0
    run_identify(toy_dir[0], tmp_path, IdentifyOptions(commands=20, noise=0, progress=False))
    attrs = load_identified(tmp_path / "stiffness.h5").attrs
    assert attrs["modal_cutoff_hz"] == FULL_CUTOFF_HZ and attrs["modal_modes"] > 0
    assert '"cutoff_hz": 1000.0' in attrs["options"]


def test_precision_check_keeps_every_mode_when_the_identification_is_cut(toy_dir, tmp_path, monkeypatch):
    """The toy's elastic modes reach 998 Hz: the simulated identification keeps those up to 150 Hz, the Fig. 39
    precision check (an operating run) all of them (§3's 1000 Hz)."""
    import activemirror.studies.identify.closed_loop as closed_loop
    from activemirror.studies.identify.workflow import SIMULATED_CUTOFF_HZ

    seen = {}
    real_run = closed_loop.simulated_run

    def spy_run(fe, modal, *args, **kwargs):
        seen["identification"] = modal
        return real_run(fe, modal, *args, **kwargs)

    def spy_precision(fe, modal, k, history, **kwargs):
        seen["precision"] = modal
        return closed_loop.PrecisionRun(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros((1, 9)), 0.2)

    monkeypatch.setattr(closed_loop, "simulated_run", spy_run)
    monkeypatch.setattr(closed_loop, "closed_loop_precision", spy_precision)
    opts = IdentifyOptions(method="simulated", commands=10, noise=0, precision_steps=1, progress=False)
    run_identify(toy_dir[0], tmp_path, opts)
    cut, full = seen["identification"], seen["precision"]
    assert cut.omega[~cut.rigid].max() <= 2 * np.pi * SIMULATED_CUTOFF_HZ < full.omega[~full.rigid].max()
    assert full.omega[~full.rigid].max() > 2 * np.pi * 900.0
    assert load_identified(tmp_path / "stiffness.h5").attrs["modal_modes"] == cut.omega.size
