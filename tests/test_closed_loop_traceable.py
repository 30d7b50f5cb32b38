"""The traceable closed loop, `run_closed_loop`: the whole profile as one scan that jits with
the system and the controller closed over as constants and vmaps over cases. Its
derivatives are tested where they are used, each against central differences: reverse mode
by the controller's gains in tests/test_tuning.py, forward mode by the engines' health in
tests/test_montecarlo.py (a third program here, forward mode by the gains, was one more long
compilation that showed nothing those two do not).

One short takeoff serves every test: 3 s at sea level static, the lever moved from idle
(51°) to 80° at 0.3 s, so the acceleration limiter, the set-point loops and the tail fan's
speed loop all act. One compiled program flies it for every test (the gains enter as a
traced argument). The controller it closes over holds numpy arrays, as one built from eager
solves or read from a file does: a lookup that indexed one with a traced index could not
be traced at all."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.control.closed_loop import RECORDED, TAILFAN_RECORDED, run_closed_loop, trim
from turboelectric.control.gain_design import scheduled_fadec, scheduled_tailfan_gains
from turboelectric.solvers.batches import stack
from turboelectric.studies.takeoff import takeoff_profile

FN, TF_FN = RECORDED.index("Fn"), TAILFAN_RECORDED.index("Fn")
ONE = jnp.ones(2)
# step-by-step decisions: two compilations of one loop take the same ones
DISCRETE = ("active", "tailfan_active", "iterations", "jacobians", "converged")
SIGNALS = ("gtf", "tailfan", "t_states", "commands", "Wf", "tau_tailfan", "Nc_cmd")
# Two compilations of the same loop differ by XLA's fusion choices only (operation order in
# round-off); a step that iterated differently would differ by up to the flow balance's
# tolerance, 1e-9, in the solved state, and far more after a second of spooling.
RTOL_COMPILED = 1e-10
# after a step that one compilation iterated once more than the other: both solutions lie
# within the flow balance's tolerance of the root, and the loop carries the difference on
RTOL_EFFORT_FLIP = 1e-8


def with_gains(ctrl, k):
    """ctrl with both GTFs' acceleration schedule scaled by k[0] and the tail fan's
    designed Kp table by k[1] (k traceable)."""
    tf = ctrl.tailfan_gains
    return dataclasses.replace(
        ctrl, accel=dataclasses.replace(ctrl.accel, scale=ctrl.accel.scale * k[0]),
        tailfan_gains=dataclasses.replace(tf, gains=dataclasses.replace(tf.gains, Kp=tf.gains.Kp * k[1])))


def total_thrust(records):
    """Net thrust of the whole system [N] per step: both GTFs and the tail fan."""
    return records["gtf"][:, 0, FN] + records["gtf"][:, 1, FN] + records["tailfan"][:, TF_FN]


@pytest.fixture(scope="module")
def numpy_ctrl(ctrl):
    return jax.tree_util.tree_map(np.asarray, ctrl)


@pytest.fixture(scope="module")
def loop(system, numpy_ctrl):
    prof = takeoff_profile(duration_s=3.0, step_time_s=0.3)
    trims = {c: trim(system, numpy_ctrl, prof, system.health.pair(c))[:2] for c in ("new", "eol")}
    # the system and the controller closed over: constants of the program, as a
    # benchmark or a study that differentiates one gain holds them
    run = jax.jit(lambda k, s0, base: run_closed_loop(system, with_gains(numpy_ctrl, k), s0, base, prof))
    return prof, trims, run


@pytest.mark.slow
def test_gain_lookups_on_numpy_tables_trace_and_hold_the_node_values(numpy_ctrl):
    # at a node of its grid an interpolated table gives that node's entry, whatever the
    # weights of its neighbours
    tf, ft = numpy_ctrl.tailfan_gains, numpy_ctrl.fadec_table
    a, m, p = 4, 3, 5
    alt, mach = tf.plant.plant.alt_m[a], tf.plant.plant.mach[a, m]
    Kp, Ki, dNc_dN = jax.jit(lambda *q: scheduled_tailfan_gains(tf, *q))(alt, mach, tf.plant.nc_pct[a, m, p])
    np.testing.assert_allclose([Kp, Ki, dNc_dN], [tf.gains.Kp[a, m, p], tf.gains.Ki[a, m, p],
                                                  tf.plant.dNc_dN[a, m, p]], rtol=1e-12)
    v = jax.jit(lambda *q: scheduled_fadec(ft, *q))(ft.alt_m[a], ft.mach[a, m], ft.power_pct[p])
    np.testing.assert_allclose(v, ft.values[a, m, p], rtol=1e-12)


def _assert_same_run(a, b, *, effort_flips=0):
    """effort_flips: steps at which the solver's effort (iterations, Jacobians) may differ by
    one between two compilations: a residual within round-off of the tolerance or of the
    refresh ratio is judged either way by operations in another order."""
    assert not bool(a.failed) and not bool(b.failed)
    for k in DISCRETE:
        x, y = np.asarray(a.records[k]), np.asarray(b.records[k])
        if k in ("iterations", "jacobians") and effort_flips:
            assert np.sum(x != y) <= effort_flips and np.max(np.abs(x - y)) <= 1, k
            continue
        np.testing.assert_array_equal(x, y, err_msg=k)
    for k in SIGNALS:
        np.testing.assert_allclose(np.asarray(a.records[k]), np.asarray(b.records[k]),
                                   rtol=RTOL_EFFORT_FLIP if effort_flips else RTOL_COMPILED, atol=0.0, err_msg=k)
    np.testing.assert_array_equal(np.asarray(a.t), np.asarray(b.t))


@pytest.mark.slow
def test_jitted_loop_with_the_controller_closed_over_equals_the_eager_loop(system, numpy_ctrl, loop):
    prof, trims, run = loop
    s0, base = trims["new"]
    jitted = run(ONE, s0, base)
    eager = run_closed_loop(system, numpy_ctrl, s0, base, prof)
    _assert_same_run(jitted, eager)
    # and the run is a takeoff: the lever step spools the engines up, the thrust rises
    fn = np.asarray(total_thrust(jitted.records))
    assert fn[-1] > 1.5 * fn[0]


@pytest.mark.slow
def test_cases_vmapped_each_fly_as_alone(loop):
    _, trims, run = loop
    both = jax.jit(jax.vmap(run, in_axes=(None, 0, 0)))(ONE, *stack([trims["new"], trims["eol"]]))
    lanes = [jax.tree_util.tree_map(lambda v, i=i: v[i], both) for i in range(2)]
    for lane, case in zip(lanes, ("new", "eol"), strict=True):
        _assert_same_run(lane, run(ONE, *trims[case]), effort_flips=2)
    # the two lanes carried different engines: the worn one makes less thrust
    fn_new, fn_eol = (float(total_thrust(lane.records)[-1]) for lane in lanes)
    assert fn_eol < fn_new
