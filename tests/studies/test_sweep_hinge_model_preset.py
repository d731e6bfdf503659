"""``activemirror hinge-whatif --model-dir DIR`` takes the mesh preset from DIR's ``build.json`` (the file
``activemirror model build`` writes, ``inputs.preset``), so a what-if on the standard model records preset
``standard`` and ``--compare-modal`` rebuilds standard models, not the coarse default of ``--preset``."""

import json

import pytest

from activemirror.errors import ConfigError
from activemirror.studies.whatif.hinge_sweep import base_study, model_preset


def _folder(tmp_path, data):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "build.json").write_text(json.dumps(data))
    return tmp_path


def test_preset_comes_from_build_json(tmp_path):
    folder = _folder(tmp_path / "std", {"inputs": {"preset": "standard", "hinge_target_hz": 6.0}})
    assert model_preset(folder) == "standard"
    assert base_study(preset=model_preset(folder)).model.preset == "standard"


def test_missing_or_unknown_preset_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match=r"build\.json gives no inputs\.preset"):
        model_preset(tmp_path / "empty")
    with pytest.raises(ConfigError, match=r"build\.json gives no inputs\.preset"):
        model_preset(_folder(tmp_path / "old", {"deck_hash": "x"}))
    with pytest.raises(ConfigError, match=r"inputs\.preset = 'huge', expected one of \['coarse', 'fine', 'standard'\]"):
        model_preset(_folder(tmp_path / "bad", {"inputs": {"preset": "huge"}}))
