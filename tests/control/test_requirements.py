"""The ±200 nm requirement is the study's and every package reads the same constant."""

from activemirror.control.requirements import PRECISION_M
from activemirror.studies.design import control_limit, gain_tuning
from activemirror.studies.identify import noise_study
from activemirror.studies.setup import study


def test_precision_requirement_is_the_studys_and_shared():
    """§11: "the controller requested precision at the end of each command step is ±200E-9 m"."""
    assert PRECISION_M == 200e-9
    for module in (study, noise_study, control_limit, gain_tuning):
        assert module.TOLERANCE_M is PRECISION_M, module.__name__
