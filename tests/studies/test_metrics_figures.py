"""Run metrics on hand-made results with known values, and the 3D mirror-shape figure (study Fig. 12/18/24/33)."""

import numpy as np
import pytest

from activemirror.studies.engine import figures
from activemirror.studies.engine.metrics import METRICS, ActuatorGeometry, run_metrics

XYZ = np.array([[0.1, 0.0, 0.0], [0.0, 0.3, 0.0], [1.0, 0.0, 0.1], [2.0, 0.1, 0.2], [1.2, 1.0, 0.1], [0.5, 0.5, 0.0]])
GROUP = np.array([0, 0, 1, 1, 1, 0])


def _results():
    t = np.arange(1, 9) * 0.125  # two command steps of 0.5 s, four stored samples each
    disp = np.zeros((8, 6))
    req = np.full((8, 6), 1e-6)
    disp[:, 0] = 1e-6
    force = np.zeros((8, 6))
    force[3, 0], force[5, 3] = 0.05, -0.3  # central actuator 0, outer petal actuator 3
    att = np.zeros((8, 3))
    att[-1] = [0.9e-3, 0.0, 0.0]
    return {"attrs": {"command_step_s": 0.5, "wall_per_simulated_s": 2.0},
            "history": {"time_s": t, "displacement_m": disp, "requested_m": req, "force_n": force,
                        "attitude_rad": att, "torque_nm": np.full((8, 3), 0.01), "los_points": np.zeros((0, 4, 6))},
            "steps": {"max_error_settled_m": np.array([150e-9, 50e-9]), "settle_fraction": np.array([0.3, 0.9]),
                      "max_force_n": np.array([0.05, 0.3]), "any_saturated": np.array([False, True])}}


def test_run_metrics_on_known_results():
    m = run_metrics(_results(), ActuatorGeometry(XYZ, GROUP), None, attitude_command_rad=[1e-3, 0.0, 0.0])
    assert set(m) == set(METRICS)
    assert m["max_error_end_nm"] == pytest.approx(150.0) and m["median_error_end_nm"] == pytest.approx(100.0)
    assert m["max_error_unsaturated_nm"] == pytest.approx(150.0)  # the second step saturated
    assert m["settle_fraction_max"] == 0.9 and m["max_force_n"] == 0.3 and m["saturated"] is True
    assert m["force_central_n"] == 0.05 and m["force_outer_petal_n"] == 0.3
    # 5 of 6 actuators 1 µm short of the request at every sample: RMS = 1 µm · sqrt(5/6)
    assert m["tracking_rms_nm"] == pytest.approx(1000 * np.sqrt(5 / 6))
    assert m["attitude_final_fraction"] == pytest.approx(0.1) and m["attitude_max_rad"] == pytest.approx(0.9e-3)
    assert np.isnan(m["los_all_nm"]) and m["wall_per_simulated_s"] == 2.0


def test_central_and_outer_actuators():
    inner, outer = ActuatorGeometry(XYZ, GROUP).central_and_outer()
    assert (inner, outer) == (0, 3)  # nearest the axis on the central mirror; farthest from the axis


def test_mirror_shape_figure_has_one_surface_per_mirror_at_the_commanded_positions(tmp_path):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    shape = np.array([1e-6, -1e-6, 2e-6, 0.0, -2e-6, 0.5e-6])
    fig = figures.mirror_shape_figure(XYZ, shape, GROUP, title="t")
    ax = fig.axes[0]
    surfaces = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    assert len(surfaces) == 2  # central mirror and one petal, three actuators each
    points = ax.collections[-1]._offsets3d  # the actuator markers: x, y [m] and position [µm]
    np.testing.assert_allclose(np.asarray(points[2]), shape * 1e6)
    np.testing.assert_allclose(np.asarray(points[0]), XYZ[:, 0])
    assert figures.save(fig, tmp_path / "shape.png").stat().st_size > 1000
