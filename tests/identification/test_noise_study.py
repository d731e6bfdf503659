"""Fig. 39 on the coarse reference model: identification noise against closed-loop precision (study §11).

The model has the stiffened petal hinges: §11 requires the petal modes at 20 Hz or more for a satisfactory
controller, and with the baseline 6 Hz hinges the ±100 µm steps leave about 0.1–1.3 µm of unsettled transient
even with the exact K̄ and no noise, which would hide the identification
effect.  Independent references used below:

* K̄ = the inverse of the FE actuator flexibility (MYSTRAN SOL 101 with the SPOINT actuators, eq. (109));
* §11's ±200 nm requirement and its statement that precision worsens as identification noise grows;
* the sensor noise of each level plus the 16-bit ``lsb²/12`` (Table 3, ±0.5 mm over 16 bits);
* eq. (68) (:func:`one_step_position_error`, a second implementation of the static error) for the floor the
  identification error leaves, which the closed loop must reproduce within its own noise and dynamics, i.e.
  within the level-0 run's error (same history, same noise seed, K̄_I = K̄).
"""

import json

import h5py
import numpy as np
import pytest

from activemirror.cli import main
from activemirror.errors import ConfigError
from activemirror.identification import one_step_position_error
from activemirror.studies.identify.noise_study import (
    NoiseStudyOptions,
    format_noise_table,
    run_noise_study,
    write_noise_study,
)
from activemirror.studies.identify.workflow import IdentifyOptions, load_setup

pytestmark = pytest.mark.mystran

LSB_P = 2 * 5e-4 / 2**16  # Table 3: ±0.5 mm over 16 bits [m]


@pytest.fixture(scope="module")
def model_dir(coarse_stiffened_dir):
    return coarse_stiffened_dir


@pytest.fixture(scope="module")
def study(model_dir):
    """Levels 0–3; 3000 random commands of ±10 µm (the identify defaults); 3 steps of ±100 µm."""
    setup = load_setup(model_dir)
    opts = NoiseStudyOptions(identify=IdentifyOptions(progress=False), reference_steps=2, precision_steps=3,
                             progress=False)
    return setup, run_noise_study(setup, opts)


def test_level_0_identifies_the_true_stiffness_and_meets_200_nm(study):
    setup, result = study
    flex = setup.fe.actuator_flexibility()
    k_fe = np.linalg.inv(0.5 * (flex + flex.T))
    zero = result.level(0)
    assert zero.noise.sigma_p_m == 0.0 and zero.noise.sigma_f_n == 0.0  # no noise source at level 0 (§11)
    assert np.linalg.norm(zero.stiffness_n_per_m - k_fe) / np.linalg.norm(k_fe) < 1e-9
    assert np.all(zero.precision.max_error_m < 200e-9), zero.precision.max_error_m
    # the history is the §11 one: ±100 µm random shapes, forces beyond 0.2 N, so the saturation was lifted
    assert np.abs(result.positions_m).max() == pytest.approx(1e-4, rel=0.01)
    assert zero.precision.max_force_n.max() > 0.2 and result.force_range_n > 2 * zero.precision.max_force_n.max()


def test_reference_runs_measure_the_sensor_noise(study):
    """§9 reference runs: σ_p is the level's sensor σ with the 16-bit lsb²/12, plus a little real jitter."""
    _, result = study
    for level, sigma in ((1, 30e-9), (2, 90e-9), (3, 150e-9)):
        expected = np.hypot(sigma, LSB_P / np.sqrt(12))
        assert expected <= result.level(level).noise.sigma_p_m < 1.05 * expected


def test_precision_degrades_with_identification_noise(study):
    """§11: "the relevant role of quantization errors and noises in determining controller performances"."""
    _, result = study
    precision = [r.max_error_m for r in result.levels]
    diagonal = [r.errors.rms_diagonal_pct for r in result.levels]
    assert precision == sorted(precision) and len(set(precision)) == 4, precision
    assert diagonal == sorted(diagonal), diagonal
    assert result.level(3).max_error_m > 200e-9  # σ_p = 150 nm leaves the requirement unmet here


def test_closed_loop_reproduces_the_eq68_floor(study):
    """The settled error is the identification floor of eq. (68) plus the noise and transient of level 0."""
    setup, result = study
    kp = setup.plant.kp_n_per_m
    dynamics = result.level(0).precision.max_error_m
    for r in result.levels[1:]:
        first = one_step_position_error(setup.k_true_n_per_m, r.stiffness_n_per_m, kp, result.positions_m[0],
                                        np.zeros(kp.size))
        np.testing.assert_allclose(r.predicted_error_m[0], first, rtol=1e-9, atol=1e-15)
        floor = np.abs(r.predicted_error_m).max(axis=1)
        assert np.all(np.abs(r.precision.max_error_m - floor) <= 1.5 * dynamics), (r.level, floor,
                                                                                   r.precision.max_error_m)


def test_files_and_table(study, tmp_path):
    _, result = study
    paths = write_noise_study(result, tmp_path)
    summary = json.loads(paths["json"].read_text())
    assert [row["level"] for row in summary["levels"]] == [0, 1, 2, 3]
    assert summary["levels"][0]["meets_200nm"] and summary["levels"][3]["eq68_floor_m"] > 0
    with h5py.File(paths["h5"]) as h5:
        np.testing.assert_array_equal(h5["level_2/stiffness_n_per_m"][()], result.level(2).stiffness_n_per_m)
        assert h5["level_1/max_settled_error_m"].shape == (3,)
    assert paths["figure"].stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp"))
    assert "eq.(68) floor" in format_noise_table(result)


def test_command_line(model_dir, tmp_path, capsys):
    assert main(["identify", str(model_dir), "--noise-study", "--levels", "0,2", "--precision-steps", "1",
                 "--reference-steps", "1", "--commands", "400", "--out", str(tmp_path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "Fig. 39 noise study" in out and "noise_study.json" in out
    levels = json.loads((tmp_path / "noise_study.json").read_text())["levels"]
    assert [row["level"] for row in levels] == [0, 2] and levels[0]["meets_200nm"]
    assert (tmp_path / "figures" / "fig39_noise_study.png").is_file()


def test_bad_options(capsys):
    with pytest.raises(ConfigError, match="levels"):
        NoiseStudyOptions(levels=(0, 0))
    with pytest.raises(ConfigError, match="noise level"):
        NoiseStudyOptions(levels=(0, 4))
    with pytest.raises(ConfigError, match="static-response"):
        NoiseStudyOptions(identify=IdentifyOptions(method="simulated"))
    with pytest.raises(ConfigError, match="sensor range"):
        NoiseStudyOptions(precision_amplitude_m=1e-3)
    assert main(["identify", "x", "--noise-study", "--levels", "0,x", "--out", "y"]) != 0
    assert "--levels = '0,x': give comma-separated" in capsys.readouterr().err


def test_saturation_free_actuator_keeps_the_resolution():
    """Table 3: 16 bits over ±0.2 N (6.1 µN); the widened converter has the same step and covers 2 × the peak."""
    from activemirror.control.presets import table2
    from activemirror.control.quantize import Quantizer
    from activemirror.studies.identify.closed_loop import saturation_free_actuator

    table = table2(4000).config.actuator
    assert saturation_free_actuator(table, 0.05) is table  # 2 × 0.05 N fits in ±0.2 N: unchanged
    wide = saturation_free_actuator(table, 12.3)
    assert wide.saturation_n is None and wide.range_n >= 2 * 12.3 and wide.range_n / 2 < 2 * 12.3
    assert Quantizer(wide.bits, wide.range_n).lsb == Quantizer(16, 0.2).lsb == pytest.approx(0.4 / 2**16)
