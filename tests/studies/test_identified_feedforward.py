"""A study can use an identified stiffness (``controller.stiffness: path``) in its static feedforward."""

import pytest

from activemirror.cli import main
from activemirror.errors import ModelFileError
from activemirror.fem_import.model import load_femodel
from activemirror.studies.setup.config import replace_path, study_from_dict
from activemirror.studies.setup.study import run_study

pytestmark = pytest.mark.mystran


def test_identified_stiffness_feeds_the_study(tmp_path, coarse_model):
    model_path = coarse_model(tmp_path / "model")
    assert main(["identify", str(model_path.parent), "--method", "static", "--commands", "400", "--noise", "0",
                 "--out", str(tmp_path / "ident"), "--no-progress"]) == 0
    stiffness = tmp_path / "ident" / "stiffness.h5"
    config = study_from_dict({"name": "ident_ff", "controller": {"stiffness": str(stiffness), "noise": False,
                                                                 "quantization": False},
                              "history": {"kind": "random", "amplitude_m": 1e-6, "steps": 1},
                              "output": {"decimate": 50}})
    fe = load_femodel(model_path)
    row = run_study(config, tmp_path / "run", fe=fe, progress=False)
    # noise-free identification recovers K̄ (identification tests: 1e-9), so the precision is the true-K̄ one
    assert row["meets ±200 nm"], row
    bad = replace_path(config, "controller.stiffness", str(tmp_path / "missing.h5"))
    with pytest.raises(ModelFileError, match="missing.h5 does not exist"):
        run_study(bad, tmp_path / "run2", fe=fe, progress=False)
