"""Envelope study on the PWLM (paper Fig. 10, 11): the step responses it computes follow the
designed linear loop (checked against python-control's closed loop), and the study writes
its report with the paper's keys."""

import json

import control
import jax
import numpy as np
import pytest

from turboelectric.control.gain_design import GTF_LOOP
from turboelectric.studies.envelope_response import (point_pla, pwlm_step_response, rise_time, run_envelope_study,
                                                      stepped_pla)


def test_rise_time_of_a_first_order_response_is_ln9_tau():
    t = np.linspace(0.0, 10.0, 20001)
    tau = 0.7
    y = 3.0 + 2.0 * (1.0 - np.exp(-t / tau))
    assert rise_time(t, y, 3.0, 5.0) == pytest.approx(np.log(9.0) * tau, rel=1e-4)
    # downwards too, and never reaching 90 % is inf
    assert rise_time(t, 8.0 - (y - 3.0), 8.0, 6.0) == pytest.approx(np.log(9.0) * tau, rel=1e-4)
    assert rise_time(t, 3.0 + 0.5 * (y - 3.0), 3.0, 5.0) == np.inf


def test_step_targets_are_ten_percent_capped_at_80():
    np.testing.assert_allclose(np.asarray(stepped_pla(np.array([51.0, 70.0, 75.0, 80.0]))),
                               [56.1, 77.0, 80.0, 80.0 / 1.1])


@pytest.mark.slow
def test_small_step_on_the_pwlm_follows_the_designed_linear_loop(ctrl):
    # A node at high power and a step small enough for no limiter to act. Held on the
    # node's own linear model, the FADEC's discrete loop must rise as the designed loop
    # does in python-control (PI, delay, actuator, sensor); scheduled on Nfc, the PWLM
    # moves along its interpolated equilibria, which changes the response a little.
    pw = ctrl.pwlm
    a, m, p = 3, 2, 7
    alt, mach, nfc0 = float(pw.alt_m[a]), float(pw.mach[a, m]), float(pw.power_pct[p])
    pla0 = float(point_pla(ctrl, alt, mach, nfc0))
    limits = jax.tree_util.tree_map(lambda v: v[0], ctrl.gtf_limits)
    t = 0.015 * np.arange(1, 601)
    rise, unit = {}, {}
    for hold in (True, False):
        nfc, _, _, active, cmd = pwlm_step_response(ctrl, limits, alt, mach, nfc0, pla0 + 0.3, 600, hold_model=hold)
        assert np.all(np.asarray(active) == 0)
        rise[hold] = rise_time(t, np.asarray(nfc), nfc0, float(cmd))
        unit[hold] = (np.asarray(nfc) - nfc0) / (float(cmd) - nfc0)
    lm = jax.tree_util.tree_map(lambda v: np.asarray(v)[a, m, p], pw.models)
    G = control.ss(lm.A, lm.B[:, :1], lm.C[:1], lm.D[:1, :1])
    Kp, Ki = float(ctrl.gtf_gains.Kp[a, m, p]), float(ctrl.gtf_gains.Ki[a, m, p])
    s = GTF_LOOP
    forward = (control.tf([Kp, Ki], [1.0, 0.0]) * control.tf(*control.pade(s.delay_samples * s.dt, s.pade_order))
               * control.tf([1.0], [s.tau_actuator, 1.0]) * G)
    T = control.feedback(forward, control.tf([1.0], [s.tau_sensor, 1.0]))
    ref = control.step_info(T)["RiseTime"]
    # The rise time is ill-conditioned here: a slow pole sets the approach to 90 %, and the
    # first tenths of a second differ by design (the sampled loop's kick through its
    # discrete delay leads the Padé-approximated one by up to 6 % of the step, which moves
    # the 10 % crossing). So: the rise within 5 %, and the response from one rise time on,
    # sample by sample, within 1 % of the step.
    _, y_ref = control.step_response(T, t)
    later = t >= ref
    assert np.max(np.abs(unit[True][later] - y_ref[later])) < 0.01
    assert rise[True] == pytest.approx(ref, rel=0.05)
    assert rise[False] == pytest.approx(ref, rel=0.15)


@pytest.mark.slow
def test_envelope_study_reports_all_726_points(system, ctrl, tmp_path):
    out = tmp_path / "envelope"
    summary = run_envelope_study(out, system=system, ctrl=ctrl, nonlinear=False)
    assert json.loads((out / "summary.json").read_text())["points"] == 726
    assert summary.count_rise_over_5s <= summary.count_rise_over_3s <= 726
    rows = (out / "envelope_steps.csv").read_text().splitlines()
    assert len(rows) == 727
    for f in ("envelope_rise_time_hist.png", "envelope_rise_time_3d.png", "envelope_SM_HPC_hist.png"):
        assert (out / f).stat().st_size > 0
    # the paper's shape: most responses within 3 s, and the tail fan faster than the GTFs
    assert summary.rise_time_s.median < 3.0
    assert summary.tailfan_rise_time_s.median < summary.rise_time_s.median
