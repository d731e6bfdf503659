"""The reference model folder a validation script runs on: a built one given on its command line, or the preset's
built (or reused) under that folder.

``benchmarks/validate_<topic>.py`` scripts import it as a sibling module (``python benchmarks/<script>.py`` puts
this folder first on ``sys.path``).
"""

from __future__ import annotations

from pathlib import Path

from activemirror.fem_import.model import FEMODEL_FILE
from activemirror.fem_import.reference import build_reference_model

__all__ = ["reference_folder"]


def reference_folder(model_dir: Path, preset: str, petal_hinge_hz: float | None = None) -> Path:
    """``model_dir`` itself when it holds a ``femodel.h5`` (read only), else the ``preset`` reference model built
    or reused under it: ``model_dir/model-<preset>-baseline``, or ``model_dir/model-<preset>-<F>hz`` with the
    petal hinges of the single-DOF target ``petal_hinge_hz`` = F [Hz] (``model build --petal-hinge-hz F``)."""
    model_dir = Path(model_dir)
    if (model_dir / FEMODEL_FILE).is_file():
        return model_dir
    tag = "baseline" if petal_hinge_hz is None else f"{float(petal_hinge_hz):g}hz"
    return build_reference_model(preset, petal_hinge_hz=petal_hinge_hz, out_dir=model_dir / f"model-{preset}-{tag}",
                                 figures=False).parent
