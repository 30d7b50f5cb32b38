"""AC power flow against pandapower (the oracle) on the IEEE 9-, 14-, 30-, 118- and 300-bus
cases.

pandapower is test-only: its internal MATPOWER-style case (ppci, after runpp) is turned into
this package's inputs here, with MATPOWER's column layout.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turboelectric  # noqa: F401  (float64)
from turboelectric.electrical.powerflow import (BusType, PowerFlowProblem, PowerFlowStatus,
                                                build_ybus, check_converged, make_branches,
                                                power_flow_jacobian, power_flow_residual,
                                                solve_power_flow)

pp = pytest.importorskip("pandapower")
pn = pytest.importorskip("pandapower.networks")

# pandapower's own notice about its bundled cases' old tap data; not ours to act on.
pytestmark = pytest.mark.filterwarnings("ignore:tap_dependency_table:DeprecationWarning")

# MATPOWER column indices (bus, branch, gen matrices).
BUS_TYPE, PD, QD, GS, BS, VA = 1, 2, 3, 4, 5, 8
F_BUS, T_BUS, BR_R, BR_X, BR_B, TAP, SHIFT, BR_STATUS = 0, 1, 2, 3, 4, 8, 9, 10
BR_G = 23  # pandapower's branch shunt conductance, total, half at each end
BR_ASYM = [21, 22, 24, 25]  # pandapower's asymmetric series impedance and shunt (to − from)
GEN_BUS, PG, QG, VG, GEN_STATUS = 0, 1, 2, 5, 7

solve = jax.jit(solve_power_flow)


def _run(net, **kw):
    pp.runpp(net, numba=False, init="flat", tolerance_mva=1e-10, calculate_voltage_angles=True, **kw)
    return net


def case14_shifted():
    """case14 with two phase shifters and one tap moved to the low-voltage side, so that
    complex taps and pandapower's side conversion are exercised."""
    net = pn.case14()
    net.trafo.loc[0, "shift_degree"] = 10.0
    net.trafo.loc[2, "shift_degree"] = -5.0
    net.trafo.loc[1, "tap_side"] = "lv"
    return net


def case14_lossy():
    """case14 with shunt conductance on every branch: line leakage (g_us_per_km, a tenth of
    the charging susceptance, far above real lines so that it moves the solution) and
    transformer iron loss (pfe_kw, with the magnetizing current it needs)."""
    net = pn.case14()
    net.line["g_us_per_km"] = 0.1 * 2 * np.pi * net.f_hz * net.line.c_nf_per_km * 1e-3
    net.trafo["pfe_kw"] = 500.0
    net.trafo["i0_percent"] = 0.02
    return net


CASES = {"case9": pn.case9, "case14": pn.case14, "case30": pn.case30,
         "case14_shifted": case14_shifted, "case14_lossy": case14_lossy}
# Both have branch conductance (pandapower's transformer model turns their transformers'
# charging and resistance into some); seconds per case, so the pandapower comparison only.
LARGE_CASES = {"case118": pn.case118, "case300": pn.case300}


@dataclasses.dataclass
class Case:
    net: object
    problem: PowerFlowProblem
    ybus_ref: np.ndarray
    pg: np.ndarray  # in-service generation at non-slack buses [pu]
    pd: np.ndarray  # loads [pu]
    qd: np.ndarray


def convert(net) -> Case:
    """pandapower's internal case (after runpp) → PowerFlowProblem; set points, not results."""
    ppci = net._ppc["internal"]
    base = float(ppci["baseMVA"])
    bus, branch, gen = ppci["bus"].real, ppci["branch"], ppci["gen"].real
    n = bus.shape[0]
    # The internal case keeps the ppc numbering here (no isolated buses dropped), so the
    # pandapower → ppc bus lookup also indexes our arrays; the tests rely on that.
    assert n == net._ppc["bus"].shape[0] and np.array_equal(bus[:, 0], np.arange(n))
    # Asymmetric branches (a different pi on each side) are not in our model; these cases
    # have none.
    assert np.all(np.imag(branch) == 0) and np.all(branch[:, BR_ASYM] == 0)
    br = branch.real
    branches = make_branches(br[:, F_BUS].astype(int), br[:, T_BUS].astype(int), br[:, BR_R],
                             br[:, BR_X], br[:, BR_B], br[:, TAP], np.deg2rad(br[:, SHIFT]),
                             br[:, BR_STATUS], g=br[:, BR_G])
    ybus = build_ybus(n, branches, (bus[:, GS] + 1j * bus[:, BS]) / base)
    btype = bus[:, BUS_TYPE].astype(int)
    on = gen[:, GEN_STATUS] > 0
    gbus = gen[on, GEN_BUS].astype(int)
    pg, qg, vs = np.zeros(n), np.zeros(n), np.ones(n)
    # The slack's PG after runpp is a result; it is not an input anyway.
    np.add.at(pg, gbus, np.where(btype[gbus] == BusType.SLACK, 0.0, gen[on, PG]) / base)
    np.add.at(qg, gbus, np.where(btype[gbus] == BusType.PQ, gen[on, QG], 0.0) / base)
    vs[gbus] = gen[on, VG]
    pd, qd = bus[:, PD] / base, bus[:, QD] / base
    problem = PowerFlowProblem(
        ybus=ybus, bus_type=jnp.asarray(btype), p_spec=jnp.asarray(pg - pd),
        q_spec=jnp.asarray(qg - qd), v_spec=jnp.asarray(vs),
        delta_spec=jnp.asarray(np.where(btype == BusType.SLACK, np.deg2rad(bus[:, VA]), 0.0)))
    return Case(net, problem, ppci["Ybus"].toarray(), pg, pd, qd)


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    return convert(_run(CASES[request.param]()))


@pytest.fixture(scope="module", params=list(LARGE_CASES))
def large_case(request):
    return convert(_run(LARGE_CASES[request.param]()))


@pytest.fixture(scope="module")
def case14():
    return convert(_run(pn.case14()))


def scaled(c: Case, s, s_gen=None):
    """The problem with loads × s and non-slack generation × s_gen (default s)."""
    s_gen = s if s_gen is None else s_gen
    return dataclasses.replace(c.problem, p_spec=s_gen * c.pg - s * c.pd,
                               q_spec=c.problem.q_spec + (1.0 - s) * c.qd)


def voltage_errors(net, res):
    lookup = net._pd2ppc_lookups["bus"][net.res_bus.index.values]
    dv = np.abs(np.asarray(res.v)[lookup] - net.res_bus.vm_pu.values)
    da = np.abs(np.rad2deg(np.asarray(res.delta))[lookup] - net.res_bus.va_degree.values)
    return dv.max(), da.max()


def assert_ybus_matches(case):
    y = np.asarray(case.problem.ybus)
    assert y.shape == case.ybus_ref.shape
    np.testing.assert_allclose(y, case.ybus_ref, rtol=0, atol=1e-10 * np.abs(case.ybus_ref).max())


def assert_voltages_match(case):
    """To 1e-8 pu and 1e-6 degrees: both solves end far below their mismatch tolerances
    (Newton's last step is quadratic), so any gap larger is a difference of model."""
    res = solve(case.problem)
    assert int(res.status) == PowerFlowStatus.CONVERGED
    assert float(res.mismatch_norm) < 1e-10
    dv, da = voltage_errors(case.net, res)
    assert dv < 1e-8, dv
    assert da < 1e-6, da
    # Injections the solve returns agree with pandapower's slack and PV results. Ours are
    # what flows into the network through Y, bus shunts included in Y; pandapower's bus
    # result is the consumption of all bus elements, shunts among them.
    lookup = case.net._pd2ppc_lookups["bus"][case.net.res_bus.index.values]
    bus = case.net._ppc["internal"]["bus"].real
    v2 = np.asarray(res.v) ** 2
    p_mw = -np.asarray(res.p) * float(case.net._ppc["baseMVA"]) + bus[:, GS] * v2
    q_mvar = -np.asarray(res.q) * float(case.net._ppc["baseMVA"]) - bus[:, BS] * v2
    np.testing.assert_allclose(p_mw[lookup], case.net.res_bus.p_mw.values, rtol=0, atol=1e-6)
    np.testing.assert_allclose(q_mvar[lookup], case.net.res_bus.q_mvar.values, rtol=0, atol=1e-6)


def test_ybus_matches_pandapower(case):
    assert_ybus_matches(case)


def test_voltages_match_pandapower(case):
    assert_voltages_match(case)


def test_large_cases_match_pandapower(large_case):
    """case118 and case300: Y (branch conductance included) and every bus's voltage."""
    assert_ybus_matches(large_case)
    assert_voltages_match(large_case)


def test_jacobian_matches_autodiff():
    """The closed-form Newton Jacobian against forward-mode autodiff of the residual, on a
    case with every bus type, phase shifters and branch conductance (no symmetry in Y to
    hide a transposed term), away from the flat start so that no angle difference is zero."""
    net = case14_shifted()
    lossy = case14_lossy()
    net.line["g_us_per_km"] = lossy.line.g_us_per_km
    net.trafo[["pfe_kw", "i0_percent"]] = lossy.trafo[["pfe_kw", "i0_percent"]]
    case = convert(_run(net))
    n = case.problem.bus_type.shape[0]
    rng = np.random.default_rng(0)
    v = jnp.asarray(1.0 + 0.05 * rng.standard_normal(n))
    delta = jnp.asarray(0.2 * rng.standard_normal(n))
    x = jnp.concatenate([delta, v])
    ad = jax.jacfwd(lambda x: power_flow_residual(case.problem, x[n:], x[:n]))(x)
    closed = power_flow_jacobian(case.problem, v, delta)
    np.testing.assert_allclose(closed, ad, rtol=0, atol=1e-12 * np.abs(ad).max())


def test_batch_of_load_scalings_converges(case14):
    scales = jnp.linspace(0.5, 1.5, 9)
    res = jax.jit(jax.vmap(lambda s: solve_power_flow(scaled(case14, s))))(scales)
    assert np.all(np.asarray(res.status) == PowerFlowStatus.CONVERGED)
    assert np.all(np.asarray(res.mismatch_norm) < 1e-10)
    # One lane against pandapower with the same scaling of loads and generator dispatch.
    net = pn.case14()
    net.load[["p_mw", "q_mvar"]] *= 1.5
    net.gen["p_mw"] *= 1.5
    _run(net)
    lane = jax.tree_util.tree_map(lambda a: a[-1], res)
    dv, da = voltage_errors(net, lane)
    assert dv < 1e-6 and da < 1e-4, (dv, da)


def test_batch_over_bus_types(case14):
    """Bus types are data: one compiled solve, lanes with a PV bus turned PQ. Given the Q
    the PV bus produced, the PQ version must land on the same solution."""
    base = solve(case14.problem)
    pv = np.flatnonzero(np.asarray(case14.problem.bus_type) == BusType.PV)
    lanes = [case14.problem]
    for i in pv:
        lanes.append(dataclasses.replace(
            case14.problem, bus_type=case14.problem.bus_type.at[i].set(BusType.PQ),
            q_spec=case14.problem.q_spec.at[i].set(base.q[i])))
    batch = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *lanes)
    res = jax.jit(jax.vmap(solve_power_flow))(batch)
    assert np.all(np.asarray(res.status) == PowerFlowStatus.CONVERGED)
    np.testing.assert_allclose(np.asarray(res.v), np.broadcast_to(base.v, res.v.shape), atol=1e-9)
    np.testing.assert_allclose(np.asarray(res.delta), np.broadcast_to(base.delta, res.v.shape),
                               atol=1e-9)


def test_heavy_but_feasible_and_infeasible_agree_with_pandapower(case14):
    """pandapower converges at loads × 4 on case14 and fails at × 5; so must we."""
    ok = solve(scaled(case14, 4.0, 1.0))
    assert int(ok.status) == PowerFlowStatus.CONVERGED
    net = pn.case14()
    net.load[["p_mw", "q_mvar"]] *= 4.0
    dv, da = voltage_errors(_run(net), ok)
    assert dv < 1e-6 and da < 1e-4, (dv, da)
    assert int(solve(scaled(case14, 5.0, 1.0)).status) != PowerFlowStatus.CONVERGED
    net = pn.case14()
    net.load[["p_mw", "q_mvar"]] *= 5.0
    with pytest.raises(pp.powerflow.LoadflowNotConverged):
        pp.runpp(net, numba=False, init="flat", max_iteration=100)


def test_infeasible_loading_reports_failure(case):
    """Loads × 20 have no solution: a failure status, a large mismatch, and no NaN."""
    res = solve(scaled(case, 20.0, 1.0))
    assert int(res.status) in (PowerFlowStatus.STALLED, PowerFlowStatus.MAX_ITERATIONS)
    assert float(res.mismatch_norm) > 1e-3
    for leaf in jax.tree_util.tree_leaves(res):
        assert np.all(np.isfinite(np.asarray(leaf)))
    with pytest.raises(RuntimeError, match="power flow failed"):
        check_converged(res)


def test_nonfinite_input_is_flagged(case14):
    bad = dataclasses.replace(case14.problem, p_spec=case14.problem.p_spec.at[3].set(jnp.nan))
    assert int(solve(bad).status) == PowerFlowStatus.NONFINITE


def test_two_port_follows_the_matpower_pi_model():
    """One branch, each entry of its two-port by hand: tap on the from side, complex ratio,
    half the shunt admittance g + jb at each end."""
    r, x, b, g, tap, shift = 0.01, 0.1, 0.04, 0.003, 0.95, np.deg2rad(7.0)
    y = np.asarray(build_ybus(2, make_branches([0], [1], [r], [x], [b], [tap], [shift], g=[g])))
    ys, t, ysh = 1 / (r + 1j * x), tap * np.exp(1j * shift), 0.5 * (g + 1j * b)
    expected = np.array([[(ys + ysh) / tap**2, -ys / np.conj(t)], [-ys / t, ys + ysh]])
    np.testing.assert_allclose(y, expected, rtol=1e-14)
    # tap 0 is MATPOWER's mark for a line: ratio 1.
    y0 = np.asarray(build_ybus(2, make_branches([0], [1], [r], [x], [b], [0.0])))
    np.testing.assert_allclose(y0, [[ys + 0.5j * b, -ys], [-ys, ys + 0.5j * b]], rtol=1e-14)
