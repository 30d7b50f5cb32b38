"""STARC-ABL DC strings: energy, voltage, ratings, faults, and agreement with the AC solver."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turboelectric  # noqa: F401  (float64)
from turboelectric.electrical.network import (MOTOR_RATED_W, TAIL_FAN_RATED_W, Cable, StringParams,
                                              StringState, receiving_voltage, share_demand,
                                              solve_string, string_residual, string_solution)
from turboelectric.electrical.powerflow import (BusType, PowerFlowProblem, PowerFlowStatus,
                                                build_ybus, make_branches, solve_power_flow)
from turboelectric.solvers.newton import NewtonStatus, newton_solve

PARAMS = StringParams.starc_abl()
V_NOM = 1000.0  # SPEC: the DC bus at 1,000 V
# A grid of tail-fan demands, shared by the two strings, at several motor and LP-spool speeds.
P_FAN = np.linspace(0.0, TAIL_FAN_RATED_W, 27)
N_MOTOR = np.array([150.0, 250.0, 350.0])  # [rad/s]
N_GEN = np.array([500.0, 800.0, 1100.0])  # [rad/s]
P_GRID, NM_GRID, NG_GRID = (a.ravel() for a in np.meshgrid(P_FAN / 2, N_MOTOR, N_GEN, indexing="ij"))

sweep = jax.jit(jax.vmap(solve_string, in_axes=(None, 0, 0, 0)))
LOSSES = ("P_loss_generator", "P_loss_rectifier", "P_cable_loss", "P_loss_inverter", "P_loss_motor")


@pytest.fixture(scope="module")
def states() -> StringState:
    return sweep(PARAMS, P_GRID, NM_GRID, NG_GRID)


def test_energy_balances_over_the_sweep(states):
    losses = sum(np.asarray(getattr(states, k)) for k in LOSSES)
    np.testing.assert_allclose(np.asarray(states.P_loss_total), losses, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.asarray(states.P_generator_shaft),
                               np.asarray(states.P_motor_shaft) + losses, rtol=1e-9, atol=1e-9)
    # Power = torque × speed on both shafts.
    np.testing.assert_allclose(np.asarray(states.tau_generator) * NG_GRID,
                               np.asarray(states.P_generator_shaft), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.asarray(states.tau_motor) * NM_GRID, P_GRID, rtol=1e-12, atol=1e-9)


def test_cable_obeys_ohm_at_the_solution(states):
    drop = np.asarray(states.V_send - states.V_recv)
    np.testing.assert_allclose(drop, PARAMS.cable.R_ohm * np.asarray(states.I_cable), rtol=1e-9,
                               atol=1e-12)
    assert np.max(np.abs(np.asarray(states.residual))) < 1e-14
    np.testing.assert_allclose(np.asarray(states.V_recv * states.I_cable),
                               np.asarray(states.P_inverter_in), rtol=1e-12, atol=1e-9)


def test_bus_voltage_within_five_percent(states):
    assert PARAMS.bus.V_nominal == V_NOM
    for V in (states.V_send, states.V_recv):
        assert np.all(np.abs(np.asarray(V) / V_NOM - 1.0) < 0.05)
    assert np.all(np.asarray(states.V_send) == V_NOM)


def test_cable_efficiency_at_rated_current():
    P_rated = 1.25e6
    cable = Cable.for_efficiency(0.996, P_rated_W=P_rated, V=1000.0)
    I = P_rated / 1000.0
    assert (1000.0 - cable.R_ohm * I) / 1000.0 == pytest.approx(0.996, rel=1e-15)
    # The STARC-ABL string sizes its cable at rated motor power: that demand draws exactly
    # the rated current and passes 0.996 of the cable's input.
    s = solve_string(PARAMS, MOTOR_RATED_W, 300.0, 800.0)
    I_rated = MOTOR_RATED_W / (0.96 * 0.98 * 0.996) / V_NOM
    assert float(s.I_cable) == pytest.approx(I_rated, rel=1e-13)
    assert float(s.P_inverter_in / s.P_cable_in) == pytest.approx(0.996, rel=1e-13)
    assert float(s.V_recv) == pytest.approx(0.996 * V_NOM, rel=1e-13)


@pytest.mark.parametrize("eff_machine", [0.96, 0.98])
def test_chain_efficiency_at_rating(eff_machine):
    params = StringParams.starc_abl(eff_machine=eff_machine)
    s = solve_string(params, MOTOR_RATED_W, 300.0, 800.0)
    expected = eff_machine * 0.98 * 0.996 * 0.98 * eff_machine
    assert float(s.P_motor_shaft / s.P_generator_shaft) == pytest.approx(expected, rel=1e-13)
    assert float(s.P_generator_shaft) == pytest.approx(MOTOR_RATED_W / expected, rel=1e-13)


def _all_leaves_finite(tree):
    return all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(tree))


def test_open_string_carries_nothing():
    open_ = dataclasses.replace(PARAMS, connected=0.0)
    for s in (solve_string(open_, 1.0e6, 300.0, 800.0),
              string_solution(open_, 990.0, 1.0e6, 300.0, 800.0)):
        assert _all_leaves_finite(s)
        for name in ("P_motor_shaft", "P_motor_elec", "P_inverter_in", "I_cable", "P_cable_in",
                     "P_cable_loss", "P_rectifier_in", "P_generator_elec", "P_generator_shaft",
                     "tau_generator", "tau_motor", "P_loss_total", *LOSSES):
            assert float(getattr(s, name)) == 0.0, name
    # Open, the residual pins V_recv to V_send; the closed form sits there.
    assert float(solve_string(open_, 1.0e6, 300.0, 800.0).V_recv) == V_NOM
    assert float(string_residual(open_, V_NOM, 1.0e6, 300.0)) == 0.0


def test_gradients_finite_at_open_string_and_at_rest():
    def out(c, V_recv, P, N_m, N_g, R):
        params = dataclasses.replace(PARAMS, connected=c, cable=Cable(R))
        a = string_solution(params, V_recv, P, N_m, N_g)
        b = solve_string(params, P, N_m, N_g)
        return (a.P_generator_shaft + a.tau_generator + a.tau_motor + a.residual
                + b.P_generator_shaft + b.tau_generator + b.V_recv + b.I_cable)

    grad = jax.jit(jax.grad(out, argnums=(0, 1, 2, 3, 4, 5)))
    for args in [(0.0, V_NOM, 1.0e6, 300.0, 800.0), (0.0, V_NOM, 0.0, 0.0, 0.0),
                 (1.0, V_NOM, 0.0, 300.0, 800.0), (1.0, V_NOM, 0.0, 0.0, 0.0)]:
        g = grad(*args, PARAMS.cable.R_ohm)
        assert _all_leaves_finite(g), args


def test_share_demand_moves_the_load_to_the_healthy_string():
    np.testing.assert_allclose(share_demand(2.6e6, [1.0, 1.0]), [1.3e6, 1.3e6])
    np.testing.assert_allclose(share_demand(1.3e6, [1.0, 0.0]), [1.3e6, 0.0])
    np.testing.assert_array_equal(share_demand(1.3e6, [0.0, 0.0]), [0.0, 0.0])
    # The healthy string then carries the whole demand; the open one, nothing.
    shares = share_demand(1.3e6, jnp.array([1.0, 0.0]))
    s = [solve_string(dataclasses.replace(PARAMS, connected=c), p, 300.0, 800.0)
         for c, p in zip((1.0, 0.0), shares)]
    assert float(s[0].P_motor_shaft + s[1].P_motor_shaft) == pytest.approx(1.3e6, rel=1e-15)


def test_residual_inside_a_callers_newton():
    """The residual as a caller's Newton sees it: unknown V_recv / V_nominal, slope about -1,
    the closed-form root found from V_nominal, healthy or open."""
    for c, P in ((1.0, MOTOR_RATED_W), (1.0, 0.3e6), (0.0, MOTOR_RATED_W)):
        params = dataclasses.replace(PARAMS, connected=c)
        fn = lambda x: jnp.atleast_1d(string_residual(params, x[0] * V_NOM, P, 300.0))  # noqa: E731
        res = newton_solve(fn, jnp.array([1.0]), tol=1e-14)
        assert int(res.status) == NewtonStatus.CONVERGED
        V = float(res.x[0]) * V_NOM
        assert V == pytest.approx(float(receiving_voltage(params, P, 300.0)), rel=1e-12)
        slope = float(jax.jacfwd(fn)(res.x)[0, 0])
        assert -1.1 < slope < -0.9


def test_energy_balances_off_the_solution():
    """Mid-iteration (V_recv not yet converged) the state still conserves energy, so a
    caller's spool torque never disagrees with the motor power it is asked for."""
    s = string_solution(PARAMS, 970.0, MOTOR_RATED_W, 300.0, 800.0)
    assert abs(float(s.residual)) > 1e-3
    assert float(s.P_generator_shaft) == pytest.approx(float(s.P_motor_shaft + s.P_loss_total),
                                                       rel=1e-13)


@pytest.mark.parametrize("P_battery", [-2.0e5, 0.0, 4.0e5])
def test_a_battery_on_the_bus_takes_its_power_off_the_generator(P_battery):
    """A battery's converter delivering P_b into the sending-end bus: the cable and motor side
    are as without it (the bus voltage is the rectifier's), the rectifier's output falls by
    P_b, and the energy closes with the battery as a source, generator shaft + P_b = motor
    shaft + losses; charging (P_b < 0) loads the generator more. An open string's battery
    delivers nothing."""
    alone = solve_string(PARAMS, 1.0e6, 300.0, 800.0)
    V = alone.V_recv
    s = string_solution(PARAMS, V, 1.0e6, 300.0, 800.0, P_battery)
    for name in ("P_motor_elec", "P_inverter_in", "I_cable", "P_cable_in", "P_cable_loss", "residual"):
        assert float(getattr(s, name)) == float(getattr(alone, name)), name
    assert float(s.P_battery_bus) == P_battery
    eta_r = PARAMS.rectifier.eff
    assert float(s.P_rectifier_in) * eta_r == pytest.approx(float(alone.P_cable_in) - P_battery, rel=1e-12)
    assert float(s.P_generator_shaft + s.P_battery_bus) == pytest.approx(
        float(s.P_motor_shaft + s.P_loss_total), rel=1e-12)
    assert (float(s.P_generator_shaft) - float(alone.P_generator_shaft)) * P_battery <= 0.0
    open_ = string_solution(dataclasses.replace(PARAMS, connected=0.0), V_NOM, 1.0e6, 300.0, 800.0, P_battery)
    assert float(open_.P_battery_bus) == 0.0 and float(open_.P_generator_shaft) == 0.0


def test_general_solver_matches_the_string_closed_form():
    """The 2-bus DC network through the AC solver: purely resistive branch, rectifier bus a
    slack at 1 pu, inverter a constant-power PQ load with Q = 0. Base 1 MW and 1 kV (1 Ω)."""
    S_base, V_base = 1.0e6, V_NOM
    Z_base = V_base**2 / S_base
    ybus = build_ybus(2, make_branches([0], [1], [PARAMS.cable.R_ohm / Z_base], [0.0]))
    P_motor = P_FAN / 2

    def solve(P):
        P_load = PARAMS.connected * P / (PARAMS.motor.eff * PARAMS.inverter.eff)
        problem = PowerFlowProblem(
            ybus=ybus, bus_type=jnp.array([BusType.SLACK, BusType.PQ]),
            p_spec=jnp.array([0.0, -P_load / S_base]), q_spec=jnp.zeros(2),
            v_spec=jnp.ones(2), delta_spec=jnp.zeros(2))
        return solve_power_flow(problem, tol=1e-13)

    res = jax.jit(jax.vmap(solve))(P_motor)
    assert np.all(np.asarray(res.status) == PowerFlowStatus.CONVERGED)
    np.testing.assert_allclose(np.asarray(res.delta), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.asarray(res.q), 0.0, atol=1e-12)
    closed = jax.vmap(receiving_voltage, in_axes=(None, 0, None))(PARAMS, P_motor, 300.0)
    np.testing.assert_allclose(np.asarray(res.v[:, 1]) * V_base, np.asarray(closed), rtol=1e-12)
    # The slack supplies the cable's input: rectifier output of the string.
    s = jax.vmap(solve_string, in_axes=(None, 0, None, None))(PARAMS, P_motor, 300.0, 800.0)
    np.testing.assert_allclose(np.asarray(res.p[:, 0]) * S_base, np.asarray(s.P_cable_in),
                               rtol=1e-10, atol=1e-6)
