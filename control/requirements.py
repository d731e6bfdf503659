"""The mirror control requirement of the reference study, defined once for every package (SI units).

§11: "the controller requested precision at the end of each command step is ±200E-9 m" (§7: "the required
accuracy of 200 nm").  The studies (``activemirror.studies.setup.study.TOLERANCE_M``) and the identification noise
study (``activemirror.studies.identify.noise_study.TOLERANCE_M``) both read it from here.
"""

from __future__ import annotations

__all__ = ["PRECISION_M"]

#: Required precision at the end of each command step [m] (§11, §7).
PRECISION_M = 200e-9
