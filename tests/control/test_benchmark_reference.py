"""The benchmark's plain per-actuator loop computes exactly what the vectorized controller computes."""

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_controller.py"


def test_loop_reference_equals_vectorized_controller():
    spec = importlib.util.spec_from_file_location("bench_controller", BENCH)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    # 120 samples of the full linear chain on 186 actuators with a command at t = 0: equal to rounding
    assert bench.check(steps=120) < 1e-12
