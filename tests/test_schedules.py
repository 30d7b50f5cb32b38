"""Open-loop schedules and power management: PLA limits and commands, table lookup, and the
physics the tables must carry (steady-state consistency, VBV idle opening, LPC stall-margin
floor, energy)."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.control.power_management import (GTF_PLA_OFFSET_DEG, PLA_IDLE_DEG, PLA_MAX_DEG,
                                                     TAILFAN_PLA_OFFSET_DEG, build_power_management,
                                                     check_pla, gtf_nfc_command, tailfan_nc_command)
from turboelectric.control.schedules import (SM_LPC_FLOOR_PCT, SM_LPC_FLOOR_TOL_PCT, T4_CEILING_TOL_K, T4_MAX_K,
                                             TABLES, VBV_IDLE_TAPER_END_NFC_PCT, extraction_for_rated_motor,
                                             motor_power_for_extraction, plot_schedules, schedule_at,
                                             schedule_table, scheduled_VBV, schedules_from_steady,
                                             solve_schedule_points)
from turboelectric.electrical.network import MOTOR_RATED_W, TAIL_FAN_RATED_W, StringParams, solve_string
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.newton import failed_points
from turboelectric.solvers.steady import solve_steady
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.envelope import corner_weights, envelope_points, from_grid, grid_axes, to_grid
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.operating import baseline_VBV
from turboelectric.units import FT
from turboelectric.systems.parameters import END_OF_LIFE, TABLE2_CHAIN_EFFICIENCY, VBV_MAX, GTFDesignInputs
from turboelectric.systems.tailfan import TailFanInputs
from turboelectric.systems.tailfan_design import design_tailfan

slow = pytest.mark.slow  # every test on the built schedules: the first one pays ~1.5 min of build

# grid nodes (alt row, Mach index, Nfc index ascending) the point checks use
NODES = [(0, 0, 0), (0, 0, 10), (0, 5, 0), (5, 2, 4), (8, 5, 7), (10, 0, 2)]


# --- PLA: no model needed -----------------------------------------------------------------

@pytest.mark.parametrize("pla", [50.9, 80.01, -5.0, 120.0, math.nan, math.inf, -math.inf])
def test_pla_outside_51_to_80_or_not_finite_is_rejected_naming_value_and_range(pla):
    with pytest.raises(ValueError, match=r"51\.\.80") as err:
        check_pla(pla)
    assert f"PLA = {pla:g}" in str(err.value)


def test_pla_check_names_the_first_bad_element_and_passes_the_stops():
    check_pla(PLA_IDLE_DEG)
    check_pla(PLA_MAX_DEG)
    check_pla(np.linspace(51.0, 80.0, 7))
    with pytest.raises(ValueError, match=r"PLA\[2\] = 81"):
        check_pla([60.0, 70.0, 81.0, math.nan])


def test_vbv_rule_adds_the_idle_opening_and_tapers_it_off():
    mach = jnp.asarray([0.0, 0.3, 0.5, 0.8])
    base_60 = baseline_VBV(60.0, mach)
    np.testing.assert_allclose(scheduled_VBV(60.0, mach, 0.10), np.minimum(base_60 + 0.10, VBV_MAX), atol=1e-15)
    np.testing.assert_allclose(scheduled_VBV(68.0, mach, 0.10), np.minimum(baseline_VBV(68.0, mach) + 0.05, VBV_MAX),
                               atol=1e-15)
    for nfc in (VBV_IDLE_TAPER_END_NFC_PCT, 90.0, 100.0):
        np.testing.assert_array_equal(scheduled_VBV(nfc, mach, 0.10), baseline_VBV(nfc, mach))
    np.testing.assert_array_equal(scheduled_VBV(60.0, mach, 0.0), base_60)
    assert float(jnp.max(scheduled_VBV(50.0, mach, 0.3))) <= VBV_MAX


def test_string_inverse_gives_the_motor_power_the_generator_feeds():
    string = StringParams.starc_abl()
    P_gen = jnp.asarray([1.0e3, 2.0e5, 8.0e5, 1.4e6])
    P_motor = motor_power_for_extraction(string, P_gen)
    np.testing.assert_allclose(solve_string(string, P_motor, 1.0, 1.0).P_generator_shaft, P_gen, rtol=1e-12)
    np.testing.assert_allclose(solve_string(string, MOTOR_RATED_W, 1.0, 1.0).P_motor_shaft, MOTOR_RATED_W)
    # the design extraction (3,500 hp at Table 2) is a little more than a rated motor takes
    assert extraction_for_rated_motor(string) < GTFDesignInputs().LP_extraction_W


def test_grid_round_trip_and_weights():
    v = jnp.arange(726.0)
    np.testing.assert_array_equal(from_grid(to_grid(v)), v)
    alts, mach, nfc = grid_axes()
    pts = envelope_points()
    g = to_grid(jnp.asarray(pts["nfc_pct"]))
    np.testing.assert_array_equal(g[3, 2], nfc)  # power ascending on the grid
    np.testing.assert_array_equal(to_grid(jnp.asarray(pts["mach"]))[:, :, 0], mach)
    idx, w = corner_weights(jnp.asarray(alts), jnp.asarray(mach), jnp.asarray(nfc), 3000.0, 0.33, 71.0)
    assert idx.shape == (8, 3) and float(jnp.sum(w)) == pytest.approx(1.0) and float(jnp.min(w)) >= 0.0


# --- the built schedules ------------------------------------------------------------------

@pytest.fixture(scope="module")
def gtf():
    return design_gtf()


@pytest.fixture(scope="module")
def tailfan():
    return design_tailfan()


# the new engine's LPC stays below the floor at a few idle points high up even with the valve
# wide open: every build on it says so
FLOOR_UNMET = "LPC stall margin stays below its floor"


@pytest.fixture(scope="module")
def steady(gtf, tailfan):
    with pytest.warns(UserWarning, match=FLOOR_UNMET):
        return solve_schedule_points(gtf, tailfan)


@pytest.fixture(scope="module")
def steady_no_idle_opening(gtf, tailfan, steady):
    with pytest.warns(UserWarning, match=FLOOR_UNMET):
        return solve_schedule_points(gtf, tailfan, vbv_idle_opening=0.0)


@pytest.fixture(scope="module")
def sched(steady):
    return schedules_from_steady(steady)


@pytest.fixture(scope="module")
def pm(sched):
    return build_power_management(sched)


def _node(sched, ia, im, ip):
    return float(sched.alt_m[ia]), float(sched.mach[ia, im]), float(sched.nfc_pct[ip])


def _flat_index(ia, im, ip):
    # envelope order: six Mach numbers per altitude row, power from maximum down
    return (ia * 6 + im) * 11 + (10 - ip)


@slow
def test_command_at_the_stops_is_the_idle_and_max_table(sched, pm):
    alts = jnp.broadcast_to(sched.alt_m[:, None], sched.mach.shape).reshape(-1)
    machs = sched.mach.reshape(-1)
    cmd = jax.jit(jax.vmap(gtf_nfc_command, in_axes=(None, None, 0, 0)))
    np.testing.assert_array_equal(cmd(pm, 51.0, alts, machs), pm.gtf_nfc_idle_pct.reshape(-1))
    np.testing.assert_array_equal(cmd(pm, 80.0, alts, machs), pm.gtf_nfc_max_pct.reshape(-1))
    np.testing.assert_array_equal(pm.gtf_nfc_idle_pct, 60.0)
    np.testing.assert_array_equal(pm.gtf_nfc_max_pct, 100.0)
    tail = jax.jit(jax.vmap(tailfan_nc_command, in_axes=(None, None, None, 0, 0)))
    np.testing.assert_allclose(tail(pm, sched, 51.0, alts, machs), sched.tailfan_nc_pct[:, :, 0].reshape(-1),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(tail(pm, sched, 80.0, alts, machs), sched.tailfan_nc_pct[:, :, -1].reshape(-1),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(pm.tailfan_nc_idle_pct, sched.tailfan_nc_pct[:, :, 0], atol=1e-12)


@slow
@pytest.mark.parametrize("alt_ft, mach", [(0.0, 0.0), (0.0, 0.25), (12_000.0, 0.5), (35_000.0, 0.78),
                                          (41_000.0, 0.9)])
def test_commands_rise_with_pla_and_offsets_clip_at_the_stops(sched, pm, alt_ft, mach):
    pla = jnp.linspace(PLA_IDLE_DEG, PLA_MAX_DEG, 59)
    nfc = jax.vmap(gtf_nfc_command, in_axes=(None, 0, None, None))(pm, pla, alt_ft * FT, mach)
    assert bool(jnp.all(jnp.diff(nfc) > 0.0))
    np.testing.assert_allclose(jnp.diff(nfc, 2), 0.0, atol=1e-10)  # linear in PLA
    nc = jax.vmap(tailfan_nc_command, in_axes=(None, None, 0, None, None))(pm, sched, pla, alt_ft * FT, mach)
    assert bool(jnp.all(jnp.diff(nc) >= -1e-9)), "the tail fan's command must not fall as the lever advances"
    assert float(nc[-1]) > float(nc[0])
    # the optimized split's offsets run past the stops; the schedule holds the stop
    at = lambda p: float(gtf_nfc_command(pm, p, alt_ft * FT, mach))  # noqa: E731
    assert at(PLA_MAX_DEG + GTF_PLA_OFFSET_DEG) == at(PLA_MAX_DEG)
    t = lambda p: float(tailfan_nc_command(pm, sched, p, alt_ft * FT, mach))  # noqa: E731
    assert t(PLA_IDLE_DEG + TAILFAN_PLA_OFFSET_DEG) == t(PLA_IDLE_DEG)
    # low on the lever, before the extraction reaches the rated motors (≈ 72 % Nfc at SLS)
    assert t(56.0 + TAILFAN_PLA_OFFSET_DEG) < t(56.0)


@slow
def test_lookup_at_grid_nodes_reproduces_the_tables_exactly(sched):
    alts, machs, nfcs = np.meshgrid(np.arange(11), np.arange(6), np.arange(11), indexing="ij")
    a = sched.alt_m[alts.reshape(-1)]
    m = sched.mach[alts.reshape(-1), machs.reshape(-1)]
    n = sched.nfc_pct[nfcs.reshape(-1)]
    got = jax.jit(jax.vmap(schedule_at, in_axes=(None, 0, 0, 0)))(sched, a, m, n)
    for name in TABLES:
        np.testing.assert_array_equal(getattr(got, name), getattr(sched, name).reshape(-1), err_msg=name)


@slow
def test_lookup_between_nodes_stays_within_the_neighbours_and_holds_edges(sched):
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(-500.0, 13_000.0, 300), rng.uniform(-0.05, 0.9, 300),
                         rng.uniform(55.0, 105.0, 300)])
    lookup = jax.jit(jax.vmap(schedule_at, in_axes=(None, 0, 0, 0)))
    got = lookup(sched, q[:, 0], q[:, 1], q[:, 2])
    idx, _ = jax.vmap(corner_weights, in_axes=(None, None, None, 0, 0, 0))(
        sched.alt_m, sched.mach, sched.nfc_pct, q[:, 0], q[:, 1], q[:, 2])
    for name in TABLES:
        table = getattr(sched, name)
        corners = table[idx[..., 0], idx[..., 1], idx[..., 2]]
        v = getattr(got, name)
        scale = 1e-12 * float(jnp.max(jnp.abs(table)))
        assert bool(jnp.all(v >= corners.min(axis=1) - scale)) and bool(jnp.all(v <= corners.max(axis=1) + scale)), name
    # halfway between two power settings at a flight condition: the mean of the two
    mid = schedule_at(sched, sched.alt_m[4], sched.mach[4, 3], 0.5 * (sched.nfc_pct[5] + sched.nfc_pct[6]))
    np.testing.assert_allclose(mid.P_LP_ext_W, 0.5 * (sched.P_LP_ext_W[4, 3, 5] + sched.P_LP_ext_W[4, 3, 6]),
                               rtol=1e-14)
    # outside: the edge is held
    edge = schedule_at(sched, -100.0, -0.1, 40.0)
    np.testing.assert_array_equal(edge.VBV, sched.VBV[0, 0, 0])
    top = schedule_at(sched, 15_000.0, 1.2, 110.0)
    np.testing.assert_array_equal(top.tailfan_nc_pct, sched.tailfan_nc_pct[-1, -1, -1])


def _scheduled_inputs(steady, i, s):
    # the flight condition of envelope point i with the scheduled VBV, VAFN and the demand
    # the schedule was built with; the steady state caps it at 33 % of the LPT power
    inputs = jax.tree_util.tree_map(lambda v: v[i], steady.gtf.inputs)
    return dataclasses.replace(inputs, VBV=s.VBV, VAFN=s.VAFN, P_LP_ext=steady.P_LP_ext_demand_W[i],
                               LP_ext_max_fraction=jnp.asarray(GTFDesignInputs().LP_extraction_ratio))


@slow
@pytest.mark.parametrize("ia, im, ip", NODES)
def test_steady_state_on_the_schedule_reproduces_the_scheduled_extraction(gtf, sched, steady, ia, im, ip):
    alt, mach, nfc = _node(sched, ia, im, ip)
    i = _flat_index(ia, im, ip)
    s = schedule_at(sched, alt, mach, nfc)
    p = GTFDesignInputs()
    # a fresh Newton solve from a perturbed start, not the envelope's walk
    x0 = steady.gtf.newton.x[i] * (1.0 + 0.01 * jnp.cos(jnp.arange(10.0)))
    res = solve_steady(gtf, _scheduled_inputs(steady, i, s), nfc, x0=x0)
    np.testing.assert_allclose(res.outputs.Nfc_pct, nfc, rtol=1e-9)
    np.testing.assert_allclose(res.outputs.P_LP_ext, s.P_LP_ext_W, rtol=1e-7)
    # and never more than the top-of-climb fraction of the LPT power
    assert float(res.outputs.P_LP_ext) <= p.LP_extraction_ratio * float(res.outputs.P_LPT) * (1 + 1e-9)


@slow
def test_steady_state_between_power_settings_is_near_the_interpolated_extraction(gtf, sched, steady):
    # SLS, between 64 % and 68 % Nfc, where the 33 % cap sets the extraction
    ia, im = 0, 0
    i_lo, i_hi = _flat_index(ia, im, 1), _flat_index(ia, im, 2)
    nfc = 66.0
    s = schedule_at(sched, float(sched.alt_m[ia]), float(sched.mach[ia, im]), nfc)
    x0 = 0.5 * (steady.gtf.newton.x[i_lo] + steady.gtf.newton.x[i_hi])
    res = solve_steady(gtf, _scheduled_inputs(steady, i_lo, s), nfc, x0=x0)
    # linear interpolation of a smooth, gently curved extraction: well inside 1 %
    np.testing.assert_allclose(res.outputs.P_LP_ext, s.P_LP_ext_W, rtol=1e-2)


@slow
@pytest.mark.parametrize("ia, im, ip", NODES)
def test_tail_fan_at_the_scheduled_speed_absorbs_the_scheduled_power(tailfan, sched, ia, im, ip):
    alt, mach, nfc = _node(sched, ia, im, ip)
    s = schedule_at(sched, alt, mach, nfc)
    res = solve_tailfan(tailfan, TailFanInputs(alt_m=jnp.asarray(alt), mach=jnp.asarray(mach), VAFN=s.tailfan_VAFN),
                        Nc_pct=s.tailfan_nc_pct)
    np.testing.assert_allclose(res.outputs.P_fan, s.tailfan_power_W, rtol=1e-7)


@slow
def test_vbv_idle_opening_raises_lpc_stall_margin_at_idle(steady, steady_no_idle_opening):
    opened, base = steady.gtf, steady_no_idle_opening.gtf
    idle = envelope_points()["nfc_pct"] == 60.0
    dVBV = np.asarray(opened.inputs.VBV - base.inputs.VBV)
    dSM = np.asarray(opened.outputs.SM_LPC - base.outputs.SM_LPC)
    more_bleed = idle & (dVBV > 1e-3)
    assert more_bleed.sum() >= 20, "the idle opening should act across the low-Mach envelope"
    assert np.all(dSM[more_bleed] > 0.5), f"LPC SM fell at idle: {dSM[more_bleed].min():.2f} points"
    # sea-level static idle, the FAA takeoff's start: the paper's case
    sls_idle = _flat_index(0, 0, 0)
    assert dSM[sls_idle] > 10.0
    # the opening comes on top of the stall-margin floor: the larger of the two holds
    assert np.all(dVBV >= -1e-3)
    # where the valve does not move, nor does the LPC (the same steady state)
    same = dVBV == 0.0
    np.testing.assert_allclose(dSM[same], 0.0, atol=1e-6)


@slow
def test_tail_fan_power_stays_within_the_motors_and_follows_the_strings(steady, sched):
    P_ext, P_tail = np.asarray(sched.P_LP_ext_W), np.asarray(sched.tailfan_power_W)
    assert P_tail.max() <= TAIL_FAN_RATED_W
    assert P_tail.max() == pytest.approx(TAIL_FAN_RATED_W, rel=1e-9)  # the design extraction is reached
    # energy: what each string's generator takes is what its motor gives plus the losses
    string = StringParams.starc_abl()
    st = solve_string(string, jnp.asarray(P_tail / 2.0), 1.0, 1.0)
    np.testing.assert_allclose(st.P_generator_shaft, P_ext, rtol=1e-10)
    np.testing.assert_allclose(st.P_motor_shaft + st.P_loss_total, P_ext, rtol=1e-10)
    # Table 2: P_tail = η_chain·2·P_ext, exact at rated current; below it the cable loses less
    # (its loss fraction falls with current), up to its whole 0.4 % share
    ratio = P_tail / (2.0 * P_ext)
    assert ratio.min() >= TABLE2_CHAIN_EFFICIENCY * (1.0 - 1e-9)
    assert ratio.max() <= TABLE2_CHAIN_EFFICIENCY / 0.996
    np.testing.assert_allclose(ratio, TABLE2_CHAIN_EFFICIENCY, rtol=0.004)


@slow
def test_tail_fan_vafn_rule_buys_stall_margin_at_low_mach(tailfan, steady):
    tf = steady.tailfan
    pts = envelope_points()
    low_mach = pts["mach"] < 0.8
    assert np.all(np.asarray(steady.tailfan_VAFN)[low_mach] > 1.0)
    closed = solve_tailfan(tailfan, dataclasses.replace(tf.inputs, VAFN=jnp.ones(726)), P_shaft=steady.tailfan_power_W)
    gain = np.asarray(tf.outputs.SM_fan - closed.outputs.SM_fan)
    assert np.all(gain[low_mach] > 0.0)
    sls = (pts["alt_m"] == 0.0) & (pts["mach"] == 0.0)
    assert float(np.min(tf.outputs.SM_fan[sls])) > 5.0 > float(np.max(closed.outputs.SM_fan[sls]))
    assert float(np.max(tf.outputs.N / tailfan.N_max)) < 1.0


@slow
def test_lpc_stall_margin_floor_holds_wherever_the_valve_can_reach_it(steady):
    SM = np.asarray(steady.gtf.outputs.SM_LPC)
    VBV, rule = np.asarray(steady.VBV), np.asarray(steady.VBV_rule)
    unmet = np.asarray(steady.SM_LPC_unmet)
    assert float(steady.SM_LPC_floor_pct) == SM_LPC_FLOOR_PCT
    assert np.all(SM[~unmet] >= SM_LPC_FLOOR_PCT - 0.1), f"lowest {SM[~unmet].min():.2f} %"
    assert float(steady.SM_LPC_min_pct) == pytest.approx(SM[~unmet].min(), abs=1e-12)
    # the floor only adds bleed to the rule, within the valve's travel
    pts = envelope_points()
    np.testing.assert_array_equal(rule, scheduled_VBV(jnp.asarray(pts["nfc_pct"]), jnp.asarray(pts["mach"])))
    assert np.all(VBV >= rule) and np.all(VBV <= VBV_MAX)
    np.testing.assert_array_equal(steady.gtf.inputs.VBV, VBV)
    # and no more than it needs: a raised point sits on the floor, within the tolerance
    raised = (VBV > rule) & ~unmet
    assert raised.sum() >= 50, "the floor should act across the high-power envelope"
    assert np.all(SM[raised] >= SM_LPC_FLOOR_PCT - 0.1) and np.all(SM[raised] <= SM_LPC_FLOOR_PCT + 0.1)
    np.testing.assert_array_equal(VBV[~raised & ~unmet], rule[~raised & ~unmet])
    # flagged points: the valve wide open and still below the floor (low power, high
    # altitude and Mach, where the LPC runs near stall whatever the bleed)
    assert np.all(VBV[unmet] == VBV_MAX) and np.all(SM[unmet] < SM_LPC_FLOOR_PCT)
    assert np.all(pts["alt_m"][unmet] > 7000.0) and np.all(pts["nfc_pct"][unmet] <= 64.0)
    assert np.all(rule[unmet] == VBV_MAX)  # on the new engine the rule had opened them fully


@slow
def test_floor_opens_the_valve_at_sea_level_static_maximum_power(steady):
    i = _flat_index(0, 0, 10)  # SLS, 100 % Nfc: the FAA takeoff's end point
    assert float(steady.gtf.inputs.mach[i]) == 0.0 and float(steady.gtf.outputs.Nfc_pct[i]) == pytest.approx(100.0)
    assert float(steady.VBV[i]) > float(baseline_VBV(100.0, 0.0)) + 0.01
    assert float(steady.VBV[i]) > float(steady.VBV_rule[i])
    assert float(steady.gtf.outputs.SM_LPC[i]) >= SM_LPC_FLOOR_PCT
    assert float(steady.gtf.outputs.SM_LPC[i]) <= SM_LPC_FLOOR_PCT + SM_LPC_FLOOR_TOL_PCT
    assert not bool(steady.SM_LPC_unmet[i])
    # the bleed costs the core flow a little HPC margin, not its 10 %
    assert float(steady.gtf.outputs.SM_HPC[i]) > 10.0


@slow
def test_lpc_stall_margin_rises_with_bleed_at_fixed_fan_speed(gtf, steady):
    # the physics the floor's root finding rests on, over the valve's travel from the rule
    rule = np.asarray(steady.VBV_rule)
    fractions = np.linspace(0.0, 1.0, 9)
    SM, ok = [], []
    for s in fractions:
        env = solve_envelope(gtf, VBV=rule + s * (VBV_MAX - rule), P_LP_ext=steady.P_LP_ext_demand_W, check=False)
        good = np.ones(726, bool)
        good[failed_points(env.newton.status, env.newton.residual_norm, 1e-8)] = False
        SM.append(np.asarray(env.outputs.SM_LPC))
        ok.append(good)
    SM, ok = np.array(SM), np.array(ok)
    # a wide-open valve at high power can stop the Newton solve; compare converged pairs
    pair = ok[1:] & ok[:-1] & (rule < VBV_MAX)[None, :]
    assert pair.sum() >= 3000
    assert np.all(np.diff(SM, axis=0)[pair] > 0.0)


@slow
def test_t4_ceiling_lowers_extraction_until_t4_sits_on_it(gtf, tailfan, steady):
    assert not bool(jnp.any(steady.T4_limited)) and float(jnp.max(steady.gtf.outputs.T4)) < T4_MAX_K
    ceiling = 1780.0  # below the hottest takeoff points of the new engine
    with pytest.warns(UserWarning, match=FLOOR_UNMET):
        capped = solve_schedule_points(gtf, tailfan, T4_max_K=ceiling)
    T4 = np.asarray(capped.gtf.outputs.T4)
    limited = np.asarray(capped.T4_limited)
    assert limited.sum() >= 5 and not np.any(np.asarray(capped.T4_unmet))
    assert T4.max() < ceiling + T4_CEILING_TOL_K
    np.testing.assert_allclose(T4[limited], ceiling, atol=T4_CEILING_TOL_K)
    P, P0 = np.asarray(capped.gtf.outputs.P_LP_ext), np.asarray(steady.gtf.outputs.P_LP_ext)
    assert np.all(P[limited] < P0[limited])
    np.testing.assert_allclose(P[~limited], P0[~limited], rtol=1e-6)
    # less generator load takes LPC margin away; the floor's VBV was opened further for it
    SM, VBV, VBV0 = (np.asarray(v) for v in (capped.gtf.outputs.SM_LPC, capped.VBV, steady.VBV))
    unmet = np.asarray(capped.SM_LPC_unmet)
    assert np.all(SM[~unmet] >= SM_LPC_FLOOR_PCT - 0.1)
    assert np.all(VBV[limited] > VBV0[limited])


@slow
def test_end_of_life_build_flags_points_no_extraction_can_cool(gtf, tailfan):
    with pytest.warns(UserWarning) as record:
        eol = solve_schedule_points(gtf, tailfan, END_OF_LIFE)
    messages = [str(w.message) for w in record]
    assert sum("T4 stays above its ceiling" in m for m in messages) == 1
    assert sum("LPC stall margin stays below its floor" in m for m in messages) == 1
    unmet = np.asarray(eol.T4_unmet)
    assert unmet.any() and np.all(np.asarray(eol.gtf.outputs.T4)[unmet] > T4_MAX_K)
    assert float(jnp.max(eol.tailfan_power_W)) <= TAIL_FAN_RATED_W
    # the worn LPC needs more bleed than the new one; at the hot points that bleed pushes T4
    # to the ceiling, and the floor still holds on the extraction the ceiling leaves
    SM, limited = np.asarray(eol.gtf.outputs.SM_LPC), np.asarray(eol.T4_limited)
    SM_unmet = np.asarray(eol.SM_LPC_unmet)
    assert SM_unmet.any() and np.all(np.asarray(eol.VBV)[SM_unmet] == VBV_MAX)
    assert np.all(SM[~SM_unmet] >= SM_LPC_FLOOR_PCT - 0.1)
    assert limited.any() and np.all(np.asarray(eol.gtf.outputs.T4)[limited] < T4_MAX_K + T4_CEILING_TOL_K)
    i = _flat_index(0, 0, 10)  # SLS maximum power
    assert float(eol.VBV[i]) > 0.03 and float(SM[i]) >= SM_LPC_FLOOR_PCT - 0.1


@slow
def test_envelope_override_needs_one_value_per_point(gtf):
    with pytest.raises(ValueError, match=r"shape \(726,\)"):
        solve_envelope(gtf, VBV=np.zeros(10))
    with pytest.raises(ValueError, match="VBV bleed fraction"):
        solve_envelope(gtf, VBV=np.full(726, 0.9))


def test_table_rows_and_figure(sched, tmp_path):
    rows = schedule_table(sched)
    assert len(rows) == 726
    r = rows[0]  # grid order: SLS, Mach 0, idle first
    assert r["alt_ft"] == 0.0 and r["mach"] == 0.0 and r["Nfc_pct"] == 60.0
    assert r["P_LP_ext_W"] == float(sched.P_LP_ext_W[0, 0, 0])
    assert rows[10]["Nfc_pct"] == 100.0 and rows[11]["mach"] == float(sched.mach[0, 1])
    path = plot_schedules(sched, tmp_path / "fig7.png")
    assert path.stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig7.png"]  # no temporary file left
    # the figure draws the tables: x the corrected fan speed in rpm, y the powers in hp
    # (550 ft·lbf/s), each altitude row at its lowest and highest Mach number
    from turboelectric.control.schedules import schedules_figure

    hp = 550.0 * 0.3048 * 0.45359237 * 9.80665
    ax_a, ax_b = schedules_figure(sched).axes
    rpm = np.asarray(sched.nfc_pct) * float(sched.nfc_design_rpm) / 100.0
    alts_ft = np.asarray(sched.alt_m) / 0.3048
    machs = np.asarray(sched.mach)
    for ax, table in ((ax_a, sched.P_LP_ext_W), (ax_b, sched.tailfan_power_W)):
        lines = ax.get_lines()
        assert len(lines) == 12
        for line in lines:
            ia = int(np.argmin(np.abs(alts_ft - float(line.get_label().split(" ft")[0].replace(",", "")))))
            im = 0 if line.get_linestyle() == "-" else machs.shape[1] - 1
            assert line.get_label().endswith(f"M {machs[ia, im]:.2f}")
            np.testing.assert_allclose(line.get_xdata(), rpm, rtol=1e-12)
            np.testing.assert_allclose(line.get_ydata(), np.asarray(table)[ia, im] / hp, rtol=1e-12)


def test_altitude_idle_is_the_lowest_setting_operable_all_the_way_up(sched):
    # synthetic steady sets on the envelope grid: the floor is the lowest power setting
    # from which every higher one meets the LPC, fan and HPC floors and the EGT limit, in
    # every set
    from types import SimpleNamespace

    from turboelectric.control.power_management import build_power_management, gtf_nfc_command, gtf_nfc_demand
    from turboelectric.control.power_management import SM_HPC_IDLE_FLOOR_PCT, operable_idle

    alts, mach, nfc = grid_axes()
    shape = mach.shape + (nfc.size,)
    unmet_a, unmet_b = np.zeros(shape, bool), np.zeros(shape, bool)
    egt = np.full(shape, 700.0)
    unmet_a[0, 0, :2] = True  # two lowest settings stall: idle at the third
    unmet_b[1, 2, 4] = True  # a hole in the other health state: idle above it
    egt[2, 3, :3] = 900.0  # too hot at the three lowest
    unmet_a[3, 1, :] = True  # nowhere operable: the maximum
    fan_unmet, tailfan_unmet = np.zeros(shape, bool), np.zeros(shape, bool)
    fan_unmet[4, 0, 1] = True  # the GTF fan's nozzle cannot hold its floor at the second setting
    tailfan_unmet[4, 2, 0] = True  # nor the tail fan's at the lowest
    sm_hpc = np.full(shape, 25.0)
    sm_hpc[5, 4, :6] = SM_HPC_IDLE_FLOOR_PCT - 0.01  # the HPC too close to stall below the seventh
    none = np.zeros(shape, bool)
    sets = [SimpleNamespace(SM_LPC_unmet=from_grid(jnp.asarray(u)), SM_fan_unmet=from_grid(jnp.asarray(f)),
                            tailfan_SM_unmet=from_grid(jnp.asarray(t)), gtf=SimpleNamespace(
                                outputs=SimpleNamespace(EGT=from_grid(jnp.asarray(egt)),
                                                        SM_HPC=from_grid(jnp.asarray(sm_hpc)))))
            for u, f, t in ((unmet_a, fan_unmet, none), (unmet_b, none, tailfan_unmet))]
    floor = operable_idle(SimpleNamespace(nfc_pct=jnp.asarray(nfc)), sets, 869.0)
    expected = np.full(mach.shape, nfc[0])
    expected[0, 0], expected[1, 2], expected[2, 3], expected[3, 1] = nfc[2], nfc[5], nfc[3], nfc[-1]
    expected[4, 0], expected[4, 2], expected[5, 4] = nfc[2], nfc[1], nfc[6]
    np.testing.assert_array_equal(floor, expected)
    # the closed loop's command: the lever's, held at the floor from below
    pm = build_power_management(sched, gtf_nfc_floor_pct=np.where(np.arange(mach.shape[0])[:, None] == 0, 70.0,
                                                                 float(nfc[0])) * np.ones(mach.shape))
    for pla in (51.0, 55.0, 65.0, 80.0):
        lever = float(gtf_nfc_command(pm, pla, 0.0, 0.0))
        assert float(gtf_nfc_demand(pm, pla, 0.0, 0.0)) == pytest.approx(max(lever, 70.0), abs=1e-12)
        assert float(gtf_nfc_demand(pm, pla, float(alts[-1]), float(mach[-1, 0]))) == pytest.approx(
            float(gtf_nfc_command(pm, pla, float(alts[-1]), float(mach[-1, 0]))), abs=1e-12)


def test_raise_to_floor_finds_each_points_root_and_flags_the_unreachable():
    # an analytic margin, linear in the actuator with a different slope per point, and a
    # solver that fails at the second point above 0.4, where the first step (on the guessed
    # slope, smaller than its own) lands: the iteration must back off from there
    from turboelectric.control.schedules import raise_to_floor

    root = np.array([0.05, 0.3, 0.7, 1.5, 0.0])
    slope = np.array([10.0, 40.0, 3.0, 20.0, 5.0])

    def evaluate(x):
        return slope * (x - root), (x > 0.4) & (np.arange(x.size) == 1)

    rule = np.array([0.0, 0.1, 0.2, 0.4, 0.2])
    x, unmet, f_at_max = raise_to_floor(evaluate, rule, 1.0, 0.01, 25.0)
    np.testing.assert_array_equal(unmet, [False, False, False, True, False])
    np.testing.assert_allclose(x[:3], root[:3], atol=0.005 / slope[:3].min())
    assert x[4] == rule[4]  # already above its floor: left on the rule
    assert x[3] == 1.0  # unreachable: left at the top of the travel


@slow
def test_fan_floors_hold_wherever_the_nozzles_can_reach_them(steady):
    from turboelectric.control.schedules import SM_FAN_FLOOR_PCT, scheduled_tailfan_VAFN
    from turboelectric.systems.operating import baseline_VAFN
    from turboelectric.systems.parameters import VAFN_RANGE
    from turboelectric.systems.tailfan_parameters import VAFN_RANGE as TAILFAN_VAFN_RANGE

    pts = envelope_points()
    # the GTF's rule leaves its fan below the floor at low power and speed, where the floor
    # opens the nozzle; the tail fan's rule opens its nozzle fully at rest and meets it there
    for sm, vafn, rule, top, unmet, must_open in (
            (steady.gtf.outputs.SM_fan, steady.VAFN, baseline_VAFN(jnp.asarray(pts["mach"])), VAFN_RANGE[1],
             steady.SM_fan_unmet, True),
            (steady.tailfan.outputs.SM_fan, steady.tailfan_VAFN, scheduled_tailfan_VAFN(jnp.asarray(pts["mach"])),
             TAILFAN_VAFN_RANGE[1], steady.tailfan_SM_unmet, False)):
        sm, vafn, rule, unmet = (np.asarray(v) for v in (sm, vafn, rule, unmet))
        assert not unmet.any()
        assert sm.min() >= SM_FAN_FLOOR_PCT - 0.1, f"lowest {sm.min():.2f} %"
        assert np.all(vafn >= rule - 1e-12) and np.all(vafn <= top)
        opened = vafn > rule + 1e-9
        # only where the rule left the fan below its floor: low power at low speed
        assert opened.any() == must_open and np.all(pts["mach"][opened] <= 0.5)
