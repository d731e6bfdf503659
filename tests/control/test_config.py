"""Strict configuration: errors name the field, its unit and the allowed range; presets match the study."""

import dataclasses
import doctest
import importlib
import pkgutil

import numpy as np
import pytest

import activemirror.control as control
from activemirror.control import reference_groups, table2
from activemirror.control.config import (
    ActuatorConfig,
    DelayConfig,
    DynamicFeedforwardConfig,
    PD2Gains,
    SensorConfig,
    ShapingConfig,
    StaticFeedforwardConfig,
)
from activemirror.errors import ConfigError


@pytest.mark.parametrize("factory, field, unit", [
    (lambda: SensorConfig(filter_hz=-1.0), "SensorConfig.filter_hz", "[Hz]"),
    (lambda: SensorConfig(bits=0), "SensorConfig.bits", "[bit]"),
    (lambda: ActuatorConfig(saturation_n=0.0), "ActuatorConfig.saturation_n", "[N]"),
    (lambda: PD2Gains(kp_n_per_m=-1.0), "PD2Gains.kp_n_per_m", "[N/m]"),
    (lambda: PD2Gains(kda_n_s_per_m=float("nan")), "PD2Gains.kda_n_s_per_m", "[N*s/m]"),
    (lambda: ShapingConfig(kind="cubic"), "ShapingConfig.kind", "[-]"),
    (lambda: StaticFeedforwardConfig(substeps=0), "StaticFeedforwardConfig.substeps", "[-]"),
    (lambda: DynamicFeedforwardConfig(kdb_n_s_per_m=()), "DynamicFeedforwardConfig.kdb_n_s_per_m", "[N*s/m]"),
    (lambda: DelayConfig(fraction=1.0), "DelayConfig.fraction", "[-]"),
])
def test_config_errors_name_field_unit_and_range(factory, field, unit):
    with pytest.raises(ConfigError) as e:
        factory()
    msg = str(e.value)
    assert field in msg and unit in msg and "allowed" in msg


@pytest.mark.parametrize("hz, command_hz, filt, kp, kda, kd2a", [
    (4000, 2.0, 500.0, 1000.0, 12.0, 0.0008),  # Table 2, first column
    (2800, 2.0, 500.0, 700.0, 10.0, 0.0),
    (1600, 1.0, 300.0, 350.0, 5.0, 0.0),
])
def test_table2_presets(hz, command_hz, filt, kp, kda, kd2a):
    p = table2(hz)
    c = p.config
    assert (p.control_hz, p.command_hz) == (hz, command_hz)
    assert (c.sensor.filter_hz, c.actuator.filter_hz, c.pd2.derivative_filter_hz) == (filt, filt, filt)
    assert (c.pd2.kp_n_per_m, c.pd2.kda_n_s_per_m, c.pd2.kd2a_n_s2_per_m) == (kp, kda, kd2a)
    assert c.dynamic_feedforward.kdb_n_s_per_m == (12.0, 5.0)  # central, petals
    assert c.dynamic_feedforward.kd2b_n_s2_per_m == (0.2, 0.12)
    assert c.delay.fraction == 0.5  # §11: half a sample
    assert (c.sensor.noise_std_m, c.actuator.noise_std_n, c.sensor.range_m, c.actuator.saturation_n) == (
        30e-9, 1e-5, 5e-4, 0.2)
    assert c.static_feedforward.command_period_s == 1 / command_hz
    with pytest.raises(ConfigError, match="Table 2"):
        table2(1000)


def test_reference_groups():
    g = reference_groups()
    np.testing.assert_array_equal(np.bincount(g), [36] + [25] * 6)


def test_docstring_examples():
    failures = attempted = 0
    for info in pkgutil.iter_modules(control.__path__):
        mod = importlib.import_module(f"activemirror.control.{info.name}")
        r = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
        failures, attempted = failures + r.failed, attempted + r.attempted
    assert failures == 0
    assert attempted >= 30  # the documented examples did run


def test_mirror_preset_at_any_frequency_follows_the_table2_columns():
    """control.presets.mirror_preset: the Table 2 columns exactly; between them linear in f_c; beyond them the
    nearest column's gains times f_c / f_column (Table 2: K_P / f_c = 0.250, 0.250, 0.219 N/m/Hz), filters kept at
    500 Hz above 4 kHz and scaled below 1600 Hz (the 1600 Hz column's 300/1600 ratio)."""
    from activemirror.control.presets import mirror_preset

    for hz in (4000, 2800, 1600):
        assert mirror_preset(hz) == table2(hz) == mirror_preset(float(hz))
    # continuity at each column: the rule approaches the column's values from both sides
    for hz in (4000, 2800, 1600):
        for f in (hz - 1e-6, hz + 1e-6):
            a, b = mirror_preset(f).config.pd2, table2(hz).config.pd2
            assert a.kp_n_per_m == pytest.approx(b.kp_n_per_m, rel=1e-8)
            assert a.kda_n_s_per_m == pytest.approx(b.kda_n_s_per_m, rel=1e-8)
            assert a.derivative_filter_hz == pytest.approx(b.derivative_filter_hz, rel=1e-8)
    mid = mirror_preset(3400).config  # halfway 2800 -> 4000
    assert (mid.pd2.kp_n_per_m, mid.pd2.kda_n_s_per_m) == (850.0, 11.0)
    assert mid.pd2.kd2a_n_s2_per_m == pytest.approx(0.0004) and mid.sensor.filter_hz == 500.0
    low = mirror_preset(2200).config  # halfway 1600 -> 2800
    assert (low.pd2.kp_n_per_m, low.sensor.filter_hz, low.actuator.filter_hz) == (525.0, 400.0, 400.0)
    ten = mirror_preset(10000)  # §11 simulation 9, Fig. 40: "partly due to higher PD2 gains"
    assert ten.dt_s == 1e-4 and ten.command_hz == 2.0
    assert (ten.config.pd2.kp_n_per_m, ten.config.pd2.kda_n_s_per_m) == (2500.0, 30.0)
    assert ten.config.pd2.kd2a_n_s2_per_m == pytest.approx(0.002) and ten.config.sensor.filter_hz == 500.0
    slow = mirror_preset(800).config  # half the 1600 Hz column
    assert (slow.pd2.kp_n_per_m, slow.pd2.kda_n_s_per_m, slow.pd2.derivative_filter_hz) == (175.0, 2.5, 150.0)
    assert mirror_preset(2000).command_hz == 1.0 and mirror_preset(3000).command_hz == 2.0
    # everything but the PD² gains and the filter corners is the same in every column (Table 2, §7), the shaping
    # lasting half the column's command step (§7: "4 Hz frequencies, i.e. half of command step time")
    base = table2(4000).config
    for f in (800, 2200, 10000):
        p = mirror_preset(f)
        c = p.config
        assert (c.dynamic_feedforward, c.delay) == (base.dynamic_feedforward, base.delay)
        assert c.command_shaping == c.force_shaping == dataclasses.replace(base.command_shaping,
                                                                           frequency_hz=2.0 * p.command_hz)
        assert (c.sensor.noise_std_m, c.actuator.noise_std_n, c.actuator.saturation_n) == (30e-9, 1e-5, 0.2)
    for bad in (50, 1e6, float("nan"), True):
        with pytest.raises(ConfigError, match="control_hz"):
            mirror_preset(bad)
