"""The FADEC's limits follow the rules control.limits states (each a stated margin over the
new engine's steady envelope), checked on a made-up envelope whose extremes are known, so
that every default of the rule is read against its statement, not against the code."""

from types import SimpleNamespace

import numpy as np
import pytest

from turboelectric.control.limits import gtf_limits
from turboelectric.systems.envelope import POWER_SETTINGS_NFC_PCT


def _envelope(rng):
    n_pow = POWER_SETTINGS_NFC_PCT.size
    n = 4 * n_pow  # four flight conditions, sea-level static first, power from maximum down
    out = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in
           {"N_L": (400.0, 900.0), "N_H": (1500.0, 2300.0), "Ps3": (2e5, 3e6), "EGT": (700.0, 1100.0),
            "Wf": (0.05, 1.2)}.items()}
    out["N_H"][0], out["N_H"][n_pow - 1] = 2250.0, 1650.0  # SLS maximum and idle
    out["EGT"][0] = 1000.0
    return SimpleNamespace(outputs=SimpleNamespace(**out))


def test_limits_are_the_stated_margins_over_the_envelope():
    env = _envelope(np.random.default_rng(7))
    o = env.outputs
    lim = gtf_limits(env)
    span = 2250.0 - 1650.0  # SLS idle to maximum N_H
    ru = o.Wf / o.Ps3
    expected = {
        "N_L_max": 1.03 * o.N_L.max(), "N_H_max": 1.03 * o.N_H.max(),  # +3 %
        "Ps3_max": 1.05 * o.Ps3.max(), "Ps3_min": 0.6 * o.Ps3.min(),  # +5 %, 60 % of the minimum
        "EGT_max": 1.03 * 1000.0,  # 3 % over SLS maximum power
        "RU_max": 1.6 * ru.max(), "RU_min": 0.5 * ru.min(),  # the band [0.5, 1.6]
        "Ndot_max": span / 2.0, "Ndot_min": -span / 3.0,  # idle to maximum in 2 s, back in 3 s
        "Wf_min": 0.2 * o.Wf.min(), "Wf_max": 1.5 * o.Wf.max(),  # metering valve range
    }
    for name, value in expected.items():
        assert float(getattr(lim, name)) == pytest.approx(value, rel=1e-12), name
    # the paper's 5 % raise after the end-of-life takeoff scales the EGT limit alone
    raised = gtf_limits(env, egt_raise=0.05)
    assert float(raised.EGT_max) == pytest.approx(1.03 * 1.05 * 1000.0, rel=1e-12)
    assert float(raised.N_H_max) == float(lim.N_H_max)
