"""The fit on a battery of 22 simulated flights unlike the sample logs (tests/battery/): with
default settings both searches reach the dense multistart reference.

Tolerance 0.2 %: the reference is the best of 60+ converged local searches per model, each
polished; a default fit that stops in another basin misses it by far more (the phugoid case
missed by 200 % before the starts covered slow lightly damped modes), while two fits of the
same basin agree to 1e-6.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvid.pipeline import fit

from .battery.cases import CASES, make_log
from .battery.make_reference import fingerprint
from .conftest import ROOT

REFERENCE = json.loads((ROOT / "tests" / "battery" / "reference.json").read_text())


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_default_fit_reaches_the_dense_reference(case):
    log = make_log(case)
    ref = REFERENCE[case.name]
    # the reference belongs to this very log (regenerate it when the battery changes)
    np.testing.assert_allclose(fingerprint(log), ref["fingerprint"], rtol=1e-8)
    run = fit(log)
    assert run.second.J <= 1.002 * ref["J2"], (run.second.J, ref["J2"])
    assert run.third.J <= 1.002 * ref["J3"], (run.third.J, ref["J3"])
