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

from auvid.control import Controller
from auvid.identify import CostFunction
from auvid.models import ThirdOrderModel
from auvid.pipeline import fit
from auvid.synth import synthesize

from ..battery.cases import CASES, make_log
from ..battery.make_reference import fingerprint
from ..conftest import ROOT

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


def _lightly_damped_flight():
    """A lightly damped pair (2 rad/s, zeta 0.04) and a slow real pole under PD, 180 s of
    steps at 50 Hz: the model the log was flown with costs J3 = 1.001."""
    pd = Controller(kp=-1.0, kd=-0.5)
    g = ThirdOrderModel.from_tf([-1.0, -0.5], [1.0, 0.3, 4.0, 0.5])
    log = synthesize(g, pd, seed=9)
    truth = CostFunction(log, pd, 1.0, None, True)(3, np.array([g.b1, g.b0, g.a2, g.a1, g.a0]))
    return log, pd, truth


@pytest.mark.xfail(strict=True, reason="known: the default search misses this basin")
def test_the_default_search_finds_a_lightly_damped_pair():
    """A known miss (about 6 % of random closed-loop flights, as in earlier versions): the
    second-order search runs off to a pole near -1e5 rad/s and every third-order start built
    on it is lost too (J3 1.91 against 1.001 at the truth; Nelder-Mead finds it). Strict:
    when the search finds it, this test fails and should become a plain one."""
    log, pd, truth = _lightly_damped_flight()
    assert fit(log, controller=pd).third.J <= 1.01 * truth


def test_a_missed_basin_is_flagged_untrustworthy():
    """Where the search misses (above), the fit says so: untrustworthy flags, no model to
    fly."""
    log, pd, truth = _lightly_damped_flight()
    run = fit(log, controller=pd)
    assert run.third.J > 1.5 * truth  # still the miss: see the test above
    codes = {f.code for f in run.flags if f.untrustworthy}
    assert codes, [f.code for f in run.flags]
