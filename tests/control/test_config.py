"""Strict configuration: errors name the field, its unit and the allowed range; presets match the study."""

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
