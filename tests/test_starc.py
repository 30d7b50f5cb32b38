"""The assembled STARC-ABL system: steady state through the network, energy across the
strings, a string fault, and the transient of the whole system."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.electrical.network import MOTOR_RATED_W
from turboelectric.solvers.starc_steady import plant_unknowns, solve_starc_steady
from turboelectric.solvers.transient import check_transient, simulate
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.envelope import POWER_SETTINGS_NFC_PCT
from turboelectric.systems.operating import baseline_inputs, baseline_starc_inputs
from turboelectric.systems.parameters import END_OF_LIFE
from turboelectric.systems.starc_abl import build_starc_design, starc_plant
from turboelectric.systems.tailfan_design import design_tailfan

CRUISE = (10668.0, 0.78, 90.0)  # 35,000 ft, M 0.78, 90 % Nfc
DT = 0.015
N = int(10.0 / DT)


@pytest.fixture(scope="module")
def design():
    return build_starc_design(design_gtf(), design_tailfan())


def _solve(design, *, power=2.0e6, connected=(1.0, 1.0), health2=None, where=CRUISE):
    alt, mach, nfc = where
    kw = {} if health2 is None else {"health2": health2}
    inp = baseline_starc_inputs(alt, mach, nfc, connected=connected, P_LP_ext_guess=power / 2 / 0.88, **kw)
    return solve_starc_steady(design, inp, gtf_nfc_pct=[nfc, nfc], tf_power_W=power)


@pytest.fixture(scope="module")
def cruise(design):
    return _solve(design)


def test_generator_torque_follows_the_tail_fan_demand(cruise):
    o = cruise.outputs
    # the motors deliver what was asked, each string half of it
    np.testing.assert_allclose(float(o.tailfan.P_motors), 2.0e6, rtol=1e-9)
    np.testing.assert_allclose(float(o.string1.P_motor_shaft), 1.0e6, rtol=1e-9)
    # each GTF's LP extraction is its generator's shaft power
    np.testing.assert_allclose(float(o.gtf1.P_LP_ext), float(o.string1.P_generator_shaft), rtol=1e-12)
    chain = float(o.string1.P_motor_shaft / o.string1.P_generator_shaft)
    np.testing.assert_allclose(chain, 0.96 * 0.98 * 0.98 * 0.96 * (1 - float(o.string1.P_cable_loss / o.string1.P_cable_in)), rtol=1e-9)


def test_a_battery_on_string_1_unloads_gtf1_alone(design, cruise):
    """At the solved cruise point, 200 kW from a battery into string 1's bus: GTF1's LP
    extraction (its generator's shaft power) falls by the battery's power through the
    rectifier and generator efficiencies, GTF2's and the tail fan's are untouched."""
    from turboelectric.systems.starc_abl import evaluate_starc  # noqa: PLC0415

    s = cruise.states
    x = plant_unknowns(cruise.newton.x)
    _, _, plain = evaluate_starc(design, cruise.inputs, x, s)
    battery = dataclasses.replace(cruise.inputs, P_battery_W=jnp.array([2.0e5, 0.0]))
    _, _, with_b = evaluate_starc(design, battery, x, s)
    drop = float(plain.string1.P_generator_shaft - with_b.string1.P_generator_shaft)
    assert drop == pytest.approx(2.0e5 / (design.string.rectifier.eff * design.string.generator.eff), rel=1e-12)
    assert float(with_b.gtf1.P_LP_ext) == pytest.approx(float(with_b.string1.P_generator_shaft), rel=1e-12)
    assert float(with_b.string2.P_generator_shaft) == float(plain.string2.P_generator_shaft)
    assert float(with_b.tailfan.P_motors) == float(plain.tailfan.P_motors)


@pytest.mark.parametrize("power", [0.3e6, 1.0e6, 1.8e6, 2.6e6])
def test_network_energy_closes_across_the_demand_range(design, power):
    o = _solve(design, power=power).outputs
    for st in (o.string1, o.string2):
        gen = float(st.P_generator_shaft)
        assert abs(gen - float(st.P_motor_shaft) - float(st.P_loss_total)) < 1e-9 * gen
        assert abs(float(st.V_recv) / 1000.0 - 1.0) < 0.05 and abs(float(st.V_send) / 1000.0 - 1.0) < 0.05


def test_eol_engine_burns_more_for_the_same_fan_speed(design, cruise):
    eol = _solve(design, health2=END_OF_LIFE).outputs
    assert float(eol.gtf2.Wf) > float(eol.gtf1.Wf)
    np.testing.assert_allclose(float(eol.gtf1.Wf), float(cruise.outputs.gtf1.Wf), rtol=1e-8)


def test_one_string_open_the_other_carries_at_least_half(design, cruise):
    required = float(cruise.outputs.tailfan.P_motors)
    # the healthy motor alone, up to its rating
    available = min(required, MOTOR_RATED_W)
    fault = _solve(design, power=available, connected=(1.0, 0.0))
    o = fault.outputs
    leaves = jax.tree_util.tree_leaves(o)
    assert all(np.all(np.isfinite(np.asarray(v))) for v in leaves)
    assert float(o.tailfan.P_motors) >= 0.5 * required
    assert float(o.string2.P_generator_shaft) == 0.0 and float(o.string2.I_cable) == 0.0
    assert float(o.gtf2.P_LP_ext) == 0.0 and float(o.gtf1.P_LP_ext) > float(cruise.outputs.gtf1.P_LP_ext)


def test_one_gtf_at_idle_the_other_string_carries_at_least_half(design, cruise):
    # GTF2 pulled back to idle (the lowest power setting of the envelope, with its idle VBV);
    # the tail-fan controller moves the demand to string 1, up to motor 1's rating, and
    # leaves generator 2 unloaded
    required = float(cruise.outputs.tailfan.P_motors)
    available = min(required, MOTOR_RATED_W)
    alt, mach, nfc = CRUISE
    idle = float(np.min(POWER_SETTINGS_NFC_PCT))
    inp = baseline_starc_inputs(alt, mach, nfc, P_LP_ext_guess=available / 0.88)
    idle_gtf = baseline_inputs(alt, mach, idle)
    inp = dataclasses.replace(inp, gtf2=dataclasses.replace(
        idle_gtf, P_LP_ext=jnp.asarray(0.0), LP_ext_max_fraction=jnp.asarray(1.0)))
    res = solve_starc_steady(design, inp, gtf_nfc_pct=[nfc, idle], tf_power_W=available, motor_share=[1.0, 0.0])
    o = res.outputs
    assert all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree_util.tree_leaves(o))
    assert float(o.string1.P_motor_shaft) >= 0.5 * required
    np.testing.assert_allclose(float(o.tailfan.P_motors), available, rtol=1e-9)
    assert float(o.gtf2.P_LP_ext) == 0.0
    np.testing.assert_allclose(float(o.gtf2.Nfc_pct), idle, rtol=1e-8)
    # the loaded engine burns more than at the shared cruise point; the idle one far less
    assert float(o.gtf1.Wf) > float(cruise.outputs.gtf1.Wf) > 1.5 * float(o.gtf2.Wf)


def test_motor_share_outside_0_to_1_is_refused(design, cruise):
    with pytest.raises(ValueError, match="motor_share"):
        solve_starc_steady(design, cruise.inputs, gtf_nfc_pct=[90.0, 90.0], tf_power_W=2.0e6, motor_share=[1.2, 0.0])


_sim = jax.jit(lambda d, s0, x0, U: simulate(starc_plant, d, s0, x0, U, DT))


def _series(u, n):
    return jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (n,) + jnp.shape(v)), u)


def test_system_steady_state_stays_put_and_fuel_step_settles(design, cruise):
    u = cruise.inputs
    s0 = cruise.states
    x0 = plant_unknowns(cruise.newton.x)
    res = _sim(design, s0, x0, _series(u, N))
    check_transient(res)
    assert np.max(np.abs(np.asarray(res.states) / np.asarray(s0) - 1.0)) < 1e-6
    # 2 % more fuel on GTF1 only, motor torques held: the system settles on the steady
    # state of those inputs
    stepped = dataclasses.replace(u, gtf1=dataclasses.replace(u.gtf1, Wf=u.gtf1.Wf * 1.02))
    res = _sim(design, s0, x0, _series(stepped, N))
    check_transient(res)
    target = solve_starc_steady(design, stepped, z0=cruise.newton.x[:23])
    np.testing.assert_allclose(np.asarray(res.states[-1]), np.asarray(target.states), rtol=1e-5)
    assert abs(float(target.states[0] / s0[0]) - 1.0) > 1e-3
    # nothing in the recorded outputs is NaN
    assert all(np.all(np.isfinite(np.asarray(v))) for v in jax.tree_util.tree_leaves(res.outputs))


@pytest.mark.parametrize(
    "request_, refused",
    [
        (dict(tailfan_power_W=0.0), None),
        (dict(tailfan_power_W=2.6e6), None),  # SPEC: 2.6 MW from the two motors in all
        (dict(tailfan_power_W=2.61e6), r"^tail-fan power 2\.61e\+06 W is outside 0\.\.2\.6e\+06 W"),
        (dict(tailfan_power_W=-1.0), r"^tail-fan power -1 W is outside"),
        (dict(tailfan_nc_pct=30.0), None),
        (dict(tailfan_nc_pct=110.0), None),
        (dict(tailfan_nc_pct=29.9), r"^tail-fan corrected speed 29\.9 % is outside 30\.\.110 %$"),
        (dict(tailfan_nc_pct=110.1), r"^tail-fan corrected speed 110\.1 % is outside"),
        (dict(tailfan_power_W=1.0e6, tailfan_nc_pct=90.0), r"^give at most one"),
        (dict(string_open=1), None),
        (dict(string_open=2), None),
        (dict(string_open=3), r"^string 3 does not exist"),
    ],
)
def test_system_request_limits_are_the_ratings(request_, refused):
    # the edges of each range are accepted, a step beyond refused with the input and its limit
    from turboelectric.systems.starc_abl import check_starc_request

    args = dict(nfc_pct=None, tailfan_power_W=None, tailfan_nc_pct=None, string_open=None) | request_
    if refused is None:
        check_starc_request(**args)
    else:
        with pytest.raises(ValueError, match=refused):
            check_starc_request(**args)


def test_the_flow_balance_jacobian_is_block_diagonal_by_machine(design, cruise):
    """No flow residual depends on another machine's unknowns (systems.starc_abl's
    FLOW_BLOCKS): at points scattered around a cruise steady state and an idle one
    (unknowns, spool speeds, fuel flows, one string open), every entry of the full
    forward-mode Jacobian off the blocks is exactly zero, and the Jacobian by blocks
    (one pass per column of the largest block, what the closed loop refreshes) equals it."""
    from turboelectric.solvers.chord import block_jacobian
    from turboelectric.systems.starc_abl import FLOW_BLOCKS, N_UNKNOWNS

    sizes = np.asarray(FLOW_BLOCKS)
    assert sizes.sum() == N_UNKNOWNS
    block = np.repeat(np.arange(sizes.size), sizes)
    off = block[:, None] != block[None, :]
    rng = np.random.default_rng(7)
    idle = _solve(design, power=0.3e6, where=(0.0, 0.0, 62.0))
    checked = 0
    for point in (cruise, idle):
        x0, s0 = np.asarray(plant_unknowns(point.newton.x)), np.asarray(point.states)
        for k in range(6):
            u = point.inputs
            if k % 3 == 2:
                u = dataclasses.replace(u, connected=jnp.asarray([1.0, 0.0]))
            Wf2 = u.gtf2.Wf * (1.0 + 0.05 * rng.standard_normal())
            u = dataclasses.replace(u, gtf2=dataclasses.replace(u.gtf2, Wf=Wf2))
            x = jnp.asarray(x0 * (1.0 + 0.02 * rng.standard_normal(x0.shape)))
            s = jnp.asarray(s0 * (1.0 + 0.02 * rng.standard_normal(s0.shape)))
            f = lambda x, s=s, u=u: starc_plant(design, x, s, u)[0]  # noqa: E731
            full = np.asarray(jax.jacfwd(f)(x))
            assert np.isfinite(full).all()
            assert (full[off] == 0.0).all()
            assert (full[~off] != 0.0).sum() > 2 * N_UNKNOWNS  # the blocks are not empty themselves
            np.testing.assert_allclose(np.asarray(block_jacobian(f, x, FLOW_BLOCKS)), full, rtol=1e-12, atol=0.0)
            checked += 1
    assert checked == 12
