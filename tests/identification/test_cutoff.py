"""The modal engine's cut-off of the identification setup (``--cutoff-hz``): fewer modes, the same statics.

Reference values: K̄ is the inverse of the MYSTRAN SOL 101 influence functions (eq. (109)), which residualization
(eq. (26)/(99)) reproduces at any cut-off; the truncated flexibility of eq. (100) is the modal sum itself, so it
must change with the cut-off.
"""

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.studies.identify.workflow import IdentifyOptions, _flexibilities, load_setup

pytestmark = pytest.mark.mystran


def test_lower_cutoff_keeps_the_residualized_statics(coarse_stiffened_dir):
    full = load_setup(coarse_stiffened_dir)
    cut = load_setup(coarse_stiffened_dir, cutoff_hz=20.0)
    assert cut.modal.omega.size < full.modal.omega.size
    assert np.all(cut.modal.omega[~cut.modal.rigid] <= 2 * np.pi * 20.0 * (1 + 1e-12))
    flex = cut.fe.actuator_flexibility()
    # eq. (99): the residualized plant is K̄⁻¹ whatever the cut-off
    np.testing.assert_allclose(cut.k_true_n_per_m, np.linalg.inv(0.5 * (flex + flex.T)), rtol=1e-9, atol=0)
    np.testing.assert_allclose(cut.k_true_n_per_m, full.k_true_n_per_m, rtol=1e-12, atol=0)
    # eq. (100): the truncated sum depends on the modes kept (coarse: 42.5 Hz highest FE mode vs the 20 Hz cut)
    trunc_full = _flexibilities(full.fe, full.modal)[1]
    trunc_cut = _flexibilities(cut.fe, cut.modal)[1]
    assert np.abs(trunc_full - trunc_cut).max() > 1e-3 * np.abs(trunc_full).max()

@pytest.mark.parametrize("bad", [0.0, -5.0, 2e5])
def test_out_of_range_cutoff_is_refused(bad):
    with pytest.raises(ConfigError, match="cutoff_hz"):
        IdentifyOptions(cutoff_hz=bad)
