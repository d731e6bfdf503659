"""The build record (build.json) and FEModel metadata state how the eigen-solution ran and where it ends.

Coarse preset (one slice, one worker): the numbers are checked against the MYSTRAN run they describe.
"""

import json
import math

import pytest

from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reference.build import build_reference_model
from activemirror.fem_import.reference.info import model_info

pytestmark = pytest.mark.mystran


@pytest.fixture(scope="module")
def coarse(tmp_path_factory, mystran_exe):
    out = tmp_path_factory.mktemp("coarse_record")
    build_reference_model("coarse", out_dir=out, figures=False)
    return out


def test_build_record_states_workers_rounds_and_slice_times(coarse):
    record = json.loads((coarse / "build.json").read_text())
    assert record["inputs"]["workers"] == record["eigen_workers"] == 1
    assert record["eigen_slices"] == record["eigen_rounds"] == len(record["slices"]) == 1
    (sl,) = record["slices"]
    assert sl["round"] == 0 and sl["sigma_rad2_s2"] == -1.0
    # MYSTRAN's own CPU time of a single-threaded run cannot exceed its wall time (plus the 3-digit rounding)
    assert 0.0 < sl["cpu_s"] <= sl["wall_s"] * 1.01 + 0.05
    assert record["modal_cpu_s"] == pytest.approx(sl["cpu_s"])
    assert record["modal_round_cpu_s"] == pytest.approx(sl["cpu_s"])  # one round of one slice
    assert record["quiet_machine_estimate_s"] == pytest.approx(
        record["modal_round_cpu_s"] + record["static_cpu_s"] + record["python_cpu_s"])


def test_cutoff_actually_reached_is_stated(coarse):
    """The coarse preset's 150 roots end far below 1000 Hz: the record, the metadata and `model info` all say
    the modes are complete only up to the highest one kept."""
    record = json.loads((coarse / "build.json").read_text())
    assert record["cutoff_reached"] is False
    assert record["complete_to_hz"] == record["highest_kept_hz"] == record["highest_computed_hz"]
    assert record["complete_to_hz"] < record["cutoff_hz"]
    fe = load_femodel(coarse / "femodel.h5")
    assert float(fe.metadata["complete_to_hz"]) == pytest.approx(record["complete_to_hz"])
    assert fe.metadata["eigen_workers"] == "1" and fe.metadata["eigen_rounds"] == "1"
    assert math.isclose(float(fe.metadata["slice_cpu_s"]), record["slices"][0]["cpu_s"], rel_tol=1e-2)
    info = model_info(coarse)
    assert info["highest_kept_hz"] == pytest.approx(record["highest_kept_hz"])
    assert info["cutoff_reached"] is False
