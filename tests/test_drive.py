"""The detailed electrical model's parts: PM machines against their analytic steady state and
the energy law, the bridge's losses, field-oriented control's flux weakening within the
bridge's voltage."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import turboelectric  # noqa: F401  (float64)
from turboelectric.electrical.converters import bridge_losses, dc_current, limit_voltage, size_bridge
from turboelectric.electrical.drive_control import current_loop_gains, current_references, mtpa_id
from turboelectric.electrical.machines import (SizingRule, current_derivatives, electromagnetic_torque,
                                               friction_torque, power_balance, size_pmsm, speed_derivative,
                                               steady_currents, steady_voltages)

V_DC = 1000.0
MOTOR = dict(P_rated_W=1.3e6, N_rated_rpm=3246.0)  # one of the two tail-fan motors at the fan's design speed
GENERATOR = dict(P_rated_W=1.44e6, N_rated_rpm=6772.0)  # on a GTF low spool at its design speed


@pytest.fixture(scope="module", params=["motor", "generator"])
def machine(request):
    return size_pmsm(**(MOTOR if request.param == "motor" else GENERATOR), V_dc=V_DC)


def _sweep(m):
    # speeds up to base speed, torques both ways (motoring and generating), within the current limit
    w = m.omega_rated * np.linspace(0.2, 1.0, 5)
    T_rated = m.P_rated_W / m.omega_rated
    T = T_rated * np.array([-1.0, -0.4, 0.1, 0.6, 1.0])
    return [(wi, Ti) for wi in w for Ti in T]


def test_steady_state_satisfies_the_voltage_equations_and_the_torque_formula(machine):
    m = machine
    for w, T in _sweep(m):
        i_d, i_q, T_made = (float(x) for x in current_references(m, T, w, V_DC))
        w_e = m.pole_pairs * w
        # the voltage equations at zero derivative, solved here for the currents independently
        A = np.array([[m.R_s, -w_e * m.L_q], [w_e * m.L_d, m.R_s]])
        v_d, v_q = (float(x) for x in steady_voltages(m, i_d, i_q, w))
        ref = np.linalg.solve(A, [v_d, v_q - w_e * m.psi_pm])
        got = np.array([float(x) for x in steady_currents(m, v_d, v_q, w)])
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * m.I_max)
        np.testing.assert_allclose(got, [i_d, i_q], rtol=1e-9, atol=1e-9 * m.I_max)
        did, diq = current_derivatives(m, i_d, i_q, v_d, v_q, w)
        assert abs(float(did)) * m.L_d < 1e-9 * m.V_max and abs(float(diq)) * m.L_q < 1e-9 * m.V_max
        T_analytic = 1.5 * m.pole_pairs * (m.psi_pm * i_q + (m.L_d - m.L_q) * i_d * i_q)
        assert float(electromagnetic_torque(m, i_d, i_q)) == pytest.approx(T_analytic, rel=1e-12)
        assert T_made == pytest.approx(T, rel=1e-9)  # within base speed every demand is met
        # power balance of the machine and of its bridge at this steady state
        pb = {k: float(v) for k, v in power_balance(m, i_d, i_q, v_d, v_q, w).items()}
        assert pb["P_elec"] == pytest.approx(pb["P_copper"] + pb["P_friction"] + pb["P_shaft"],
                                             rel=1e-6, abs=1e-6 * m.P_rated_W)
        b = size_bridge(m.I_max / 1.3)
        P_cond, P_sw = (float(x) for x in bridge_losses(b, v_d, v_q, i_d, i_q, V_DC))
        P_dc = float(dc_current(b, v_d, v_q, i_d, i_q, V_DC)) * V_DC
        assert P_dc == pytest.approx(pb["P_elec"] + P_cond + P_sw, rel=1e-6, abs=1e-6 * m.P_rated_W)
        assert P_cond > 0.0 and P_sw > 0.0


def test_dynamic_model_settles_to_the_analytic_steady_state(machine):
    # constant voltages at constant speed from zero current: the currents decay onto the closed form
    m = machine
    w = 0.7 * m.omega_rated
    i_d0, i_q0, _ = current_references(m, 0.8 * m.P_rated_W / m.omega_rated, w, V_DC)
    v_d, v_q = (float(x) for x in steady_voltages(m, i_d0, i_q0, w))
    f = jax.jit(lambda y: jnp.stack(current_derivatives(m, y[0], y[1], v_d, v_q, w)))
    tau = max(m.L_d, m.L_q) / m.R_s
    sol = solve_ivp(lambda t, y: np.asarray(f(jnp.asarray(y))), (0.0, 40.0 * tau), [0.0, 0.0], method="Radau",
                    rtol=1e-12, atol=1e-9, jac=lambda t, y: np.asarray(jax.jacfwd(f)(jnp.asarray(y))))
    np.testing.assert_allclose(sol.y[:, -1], [float(i_d0), float(i_q0)], rtol=1e-7, atol=1e-7 * m.I_max)


def test_energy_is_conserved_through_a_transient(machine):
    # electrical energy in = copper loss + magnetic energy stored + air-gap work, and air-gap work =
    # friction + shaft work + kinetic energy stored: integrated along a voltage step that spins the rotor up
    m = machine
    w0 = 0.5 * m.omega_rated
    i_d0, i_q0, _ = current_references(m, 0.5 * m.P_rated_W / m.omega_rated, w0, V_DC)
    v_d, v_q = (float(x) * 1.02 for x in steady_voltages(m, i_d0, i_q0, w0))
    T_load = 0.3 * m.P_rated_W / m.omega_rated

    def rhs(y):
        i_d, i_q, w = y[0], y[1], y[2]
        did, diq = current_derivatives(m, i_d, i_q, v_d, v_q, w)
        dw = speed_derivative(m, i_d, i_q, w, T_load)
        return jnp.stack([did, diq, dw, 1.5 * (v_d * i_d + v_q * i_q), 1.5 * m.R_s * (i_d ** 2 + i_q ** 2),
                          electromagnetic_torque(m, i_d, i_q) * w, friction_torque(m, w) * w, T_load * w])

    f = jax.jit(rhs)
    jac = jax.jit(jax.jacfwd(rhs))
    y0 = [float(i_d0), float(i_q0), w0, 0.0, 0.0, 0.0, 0.0, 0.0]
    sol = solve_ivp(lambda t, y: np.asarray(f(jnp.asarray(y))), (0.0, 0.05), y0, method="Radau", rtol=1e-11,
                    atol=1e-8, jac=lambda t, y: np.asarray(jac(jnp.asarray(y))))
    i_d, i_q, w, E_in, E_cu, E_gap, E_fric, E_shaft = sol.y[:, -1]
    W_mag = lambda a, b: 0.75 * (m.L_d * a ** 2 + m.L_q * b ** 2)  # noqa: E731
    dW_mag = W_mag(i_d, i_q) - W_mag(y0[0], y0[1])
    dW_kin = 0.5 * m.J * (w ** 2 - w0 ** 2)
    assert abs(w - w0) > 1e-3 * w0  # the rotor did move
    assert E_in == pytest.approx(E_cu + dW_mag + E_gap, rel=1e-6)
    assert E_gap == pytest.approx(E_fric + E_shaft + dW_kin, rel=1e-6)


def test_machine_and_bridge_efficiencies_at_rating(machine):
    # the sizing rule's targets: machine near 0.96, bridge near 0.98, in both directions of power
    m = machine
    b = size_bridge(m.I_max / 1.3)
    T = m.P_rated_W / m.omega_rated
    for sign in (1.0, -1.0):  # motoring, then generating (shaft drives, power goes to the link)
        T_gap = sign * T + float(friction_torque(m, m.omega_rated))
        i_d, i_q, _ = current_references(m, T_gap, m.omega_rated, V_DC)
        v_d, v_q = steady_voltages(m, i_d, i_q, m.omega_rated)
        pb = {k: float(v) for k, v in power_balance(m, i_d, i_q, v_d, v_q, m.omega_rated).items()}
        assert pb["P_elec"] == pytest.approx(pb["P_copper"] + pb["P_friction"] + pb["P_shaft"], rel=1e-9)
        P_dc = float(dc_current(b, v_d, v_q, i_d, i_q, V_DC)) * V_DC
        P_cond, P_sw = (float(x) for x in bridge_losses(b, v_d, v_q, i_d, i_q, V_DC))
        assert P_dc == pytest.approx(pb["P_elec"] + P_cond + P_sw, rel=1e-12)
        if sign > 0:
            eta_machine, eta_bridge = pb["P_shaft"] / pb["P_elec"], pb["P_elec"] / P_dc
        else:
            eta_machine, eta_bridge = pb["P_elec"] / pb["P_shaft"], P_dc / pb["P_elec"]
        assert 0.955 <= eta_machine <= 0.965, (sign, eta_machine)
        assert 0.975 <= eta_bridge <= 0.985, (sign, eta_bridge)


def test_flux_weakening_keeps_the_voltage_within_the_bridge(machine):
    # rated torque up to base speed, rated power above it, from half to 1.6 times base speed: above
    # base speed the d current goes below the MTPA one (negative), and the steady voltage the
    # references need stays inside V_dc/√3
    m = machine
    V_max = V_DC / math.sqrt(3.0)
    for k in np.linspace(0.5, 1.6, 23):
        w = k * m.omega_rated
        T = m.P_rated_W / max(w, m.omega_rated)
        i_d, i_q, T_made = (float(x) for x in current_references(m, T, w, V_DC))
        v_d, v_q = steady_voltages(m, i_d, i_q, w)
        assert float(jnp.hypot(v_d, v_q)) <= V_max * (1 + 1e-12), k
        assert math.hypot(i_d, i_q) <= m.I_max * (1 + 1e-12)
        if k > 1.05:
            assert i_d < float(mtpa_id(m, i_q)) < 0.0, k
        if k <= 1.0:
            assert T_made == pytest.approx(T, rel=1e-9)
    # the limit is reached, not only respected: at 1.6 x base speed the voltage sits on the margin circle
    assert float(jnp.hypot(*steady_voltages(m, i_d, i_q, w))) > 0.9 * V_max


def test_voltage_limit_keeps_direction_and_current_gains_cancel_the_pole(machine):
    vd, vq, limited = limit_voltage(900.0, 300.0, V_DC)
    assert bool(limited) and float(jnp.hypot(vd, vq)) == pytest.approx(V_DC / math.sqrt(3.0), rel=1e-14)
    assert float(vd / vq) == pytest.approx(3.0, rel=1e-14)
    g = current_loop_gains(machine, 6000.0)
    # PI zero Ki/Kp at the plant pole R/L: the loop is first order at ω_c
    assert g.Ki_q / g.Kp_q == pytest.approx(machine.R_s / machine.L_q, rel=1e-12)
    assert g.omega_c == pytest.approx(2 * math.pi * 600.0, rel=1e-12)


def test_sizing_rejects_a_machine_the_bus_cannot_drive():
    with pytest.raises(ValueError, match="exceeds the converter's 577 V peak phase voltage on a 1000 V bus"):
        size_pmsm(**MOTOR, V_dc=V_DC, rule=SizingRule(back_emf_fraction=0.98, q_reactance_pu=0.6))


def test_fault_command_rejects_a_bad_time_and_kind_before_designing():
    from typer.testing import CliRunner

    from turboelectric.cli import app

    res = CliRunner().invoke(app, ["fault", "--kind", "generator-trip", "--at", "20"])
    assert res.exit_code == 2 and "--at 20 s is outside 0.01..10 s" in res.output
    res = CliRunner().invoke(app, ["fault", "--kind", "rotor-burst"])
    assert res.exit_code == 2 and "rotor-burst" in res.output


def test_fault_series_put_the_event_on_string_one_at_its_time():
    from turboelectric.electrical.detailed import DetailedInputs, starc_abl_detailed
    from turboelectric.studies.electrical_faults import CLEARING_S, SAMPLE_S, fault_inputs

    d = starc_abl_detailed(1.44e6, 6772.0, 1.3e6, 2433.0, 18.0, 100.0, 100.0)
    u = DetailedInputs(omega_gen=jnp.full(2, 700.0), omega_cmd=jnp.asarray(300.0), omega_load=jnp.asarray(300.0),
                       T_load=jnp.asarray(5000.0), gen_on=jnp.ones(2), connected=jnp.ones(2), fault_G=jnp.zeros(2))
    t, s = fault_inputs(u, "dc-short-limited", 0.1, d, 0.2)
    hit = t >= 0.1 - 1e-12
    assert np.all(np.asarray(s.fault_G)[hit, 0] > 0) and np.all(np.asarray(s.fault_G)[~hit] == 0)
    assert np.all(np.asarray(s.fault_G)[:, 1] == 0)  # string 2 untouched
    cleared = t >= 0.1 + CLEARING_S - 1e-12
    assert np.all(np.asarray(s.connected)[cleared, 0] == 0) and np.all(np.asarray(s.connected)[~cleared, 0] == 1)
    assert t[1] - t[0] == pytest.approx(SAMPLE_S)
    with pytest.raises(ValueError, match="fault kind 'x' is not one of generator-trip, string-open, dc-short-limited"):
        fault_inputs(u, "x", 0.1, d, 0.2)
    with pytest.raises(ValueError, match="fault time 0.5 s is not inside the run's 0..0.2 s"):
        fault_inputs(u, "string-open", 0.5, d, 0.2)


def test_tailfan_shaft_speed_comes_from_the_fan_map_and_the_drive(system):
    # The detailed shaft loaded by the tail fan's map (a table from its steady solve at sea-level
    # static, the takeoff's nozzle area): on a command both motors can hold, the speed loop holds it
    # and the motors carry the fan's torque at that speed; with one string open and a command one
    # motor cannot hold, the speed falls to where that motor's torque limit meets the fan's torque,
    # found here by root-finding on the fan's own steady solve (not on the table).
    from scipy.optimize import brentq

    from turboelectric.control.schedules import TAILFAN_VAFN_STATIC
    from turboelectric.electrical.detailed import DetailedInputs, derivatives, settle, signals, starc_abl_detailed
    from turboelectric.electrical.network import MOTOR_RATED_W
    from turboelectric.solvers.tailfan_steady import solve_tailfan
    from turboelectric.systems.parameters import GTFDesignInputs
    from turboelectric.systems.tailfan import TailFanInputs

    def fan_torque(N):
        N = np.atleast_1d(np.asarray(N, float))
        k = N.size
        inputs = TailFanInputs(alt_m=np.zeros(k), mach=np.zeros(k), VAFN=np.full(k, TAILFAN_VAFN_STATIC))
        return np.asarray(solve_tailfan(system.tailfan, inputs, N=N).outputs.P_fan) / N

    grid = np.linspace(150.0, 300.0, 129)
    Q = fan_torque(grid)
    # a light shaft settles within the run; the balance it settles to does not depend on its inertia
    d = starc_abl_detailed(1.44e6, GTFDesignInputs().N_L_rpm, MOTOR_RATED_W, 2433.0, 1.0, 1e3, 1e3, motor_J=1.0)
    m = jax.tree_util.tree_map(lambda v: float(v[0]), d.strings.motor)
    w_gen = GTFDesignInputs().N_L_rpm * np.pi / 30.0

    def inputs(cmd, connected):
        return DetailedInputs(omega_gen=jnp.full(2, w_gen), omega_cmd=jnp.asarray(cmd), omega_load=jnp.asarray(cmd),
                              T_load=jnp.asarray(0.0), gen_on=jnp.ones(2), connected=jnp.asarray(connected, float),
                              fault_G=jnp.zeros(2), fan_N=jnp.asarray(grid), fan_Q=jnp.asarray(Q))

    @jax.jit
    def steady(u):
        x = settle(d, u, seconds=1.0)
        q = signals(d, x, u)
        return x.omega, q["T_m"], q["fric_m"], derivatives(d, x, u).omega

    # both strings, 230 rad/s: held, and the motors carry the fan
    w, T_m, fric, dw = (np.asarray(v) for v in steady(inputs(230.0, [1.0, 1.0])))
    assert float(w) == pytest.approx(230.0, rel=1e-9)
    assert float(np.sum(T_m - fric)) == pytest.approx(float(fan_torque(230.0)[0]), rel=1e-4)
    # one string, 240 rad/s: motor 1 at its torque limit (the magnet torque at the current limit,
    # which MTPA makes within the current limit below base speed) against the fan and both rotors'
    # friction
    T_limit = 1.5 * m.pole_pairs * m.psi_pm * m.I_max
    w_balance = brentq(lambda N: T_limit - 2.0 * (m.B * N + m.T_coulomb) - float(fan_torque(N)[0]), 180.0, 240.0,
                       xtol=1e-9)
    assert w_balance < 0.97 * 240.0 < m.omega_rated  # short of the command, below base speed
    w, T_m, fric, dw = (np.asarray(v) for v in steady(inputs(240.0, [1.0, 0.0])))
    assert abs(float(dw)) * 1.0 < 1e-6 * T_limit  # settled: J dω/dt is nothing next to the torques
    assert float(T_m[1]) == pytest.approx(0.0, abs=1e-6 * T_limit)  # the open string's drive is off
    assert float(w) == pytest.approx(w_balance, rel=2e-5)


def test_comparison_puts_the_speed_loop_on_the_transient_or_the_controllers_command():
    # the controller's command is a corrected speed: at a fan-face temperature θ·T_STD the shaft speed is
    # Nc/100 · Nc_des · √θ, which the record's own speed over corrected speed must reproduce
    from types import SimpleNamespace

    from turboelectric.control.closed_loop import TAILFAN_RECORDED
    from turboelectric.studies.electrical_compare import speed_command_of

    Nc_des, theta = 3.6e3 / np.pi, np.array([1.0, 1.0, 0.93, 0.93])
    N = np.array([212.0, 230.0, 240.0, 241.0])
    tf = np.zeros((4, len(TAILFAN_RECORDED)))
    tf[:, TAILFAN_RECORDED.index("N")] = N
    tf[:, TAILFAN_RECORDED.index("Nc_pct")] = 100.0 * N / (Nc_des * np.sqrt(theta))
    Nc_cmd = np.array([57.0, 61.0, 69.0, 69.0])
    result = SimpleNamespace(records={"tailfan": tf, "Nc_cmd": Nc_cmd})
    np.testing.assert_array_equal(speed_command_of(result, "transient"), N)
    np.testing.assert_allclose(speed_command_of(result, "controller"), Nc_cmd / 100.0 * Nc_des * np.sqrt(theta),
                               rtol=1e-14)
    with pytest.raises(ValueError, match="speed command 'x' is not one of transient, controller"):
        speed_command_of(result, "x")


@pytest.mark.parametrize("v_pu, derate", [(1.0, 1.0), (0.95, 1.0), (0.925, 0.75), (0.90, 0.5), (0.875, 0.25),
                                          (0.85, 0.0), (0.82, 0.0)])
def test_drive_derates_its_torque_limit_on_a_sagging_link(v_pu, derate):
    # the stated rule (electrical.detailed): a drive's torque limit is the magnet torque at its
    # current limit down to 95 % of the link's reference voltage, none at 85 %, linear between;
    # a speed loop asking for far more torque than that gets the limit
    import dataclasses

    from turboelectric.electrical.detailed import DetailedInputs, initial_state, signals, starc_abl_detailed

    d = starc_abl_detailed(1.44e6, 6772.0, 1.3e6, 2433.0, 1.0, 1e3, 1e3, motor_J=1.0)
    u = DetailedInputs(omega_gen=jnp.full(2, 6772.0 * np.pi / 30.0), omega_cmd=jnp.asarray(200.0),
                       omega_load=jnp.asarray(200.0), T_load=jnp.asarray(1e3), gen_on=jnp.ones(2),
                       connected=jnp.ones(2), fault_G=jnp.zeros(2))
    x = initial_state(d, u)
    V_ref = np.asarray(d.strings.voltage.V_ref)
    x = dataclasses.replace(x, V_i=jnp.asarray(v_pu * V_ref), x_speed=jnp.asarray(1e9))
    m = d.strings.motor
    magnet_torque_at_current_limit = 1.5 * np.asarray(m.pole_pairs) * np.asarray(m.psi_pm) * np.asarray(m.I_max)
    np.testing.assert_allclose(np.asarray(signals(d, x, u)["T_m_ref"]), derate * magnet_torque_at_current_limit,
                               rtol=1e-9, atol=1e-9)


def test_a_load_without_a_fan_map_is_quadratic_in_speed():
    # T_load at omega_load, growing as the square of the speed (a fan's law), when no fan
    # map is given
    from turboelectric.electrical.detailed import DetailedInputs, fan_torque

    u = DetailedInputs(omega_gen=jnp.ones(2), omega_cmd=jnp.asarray(200.0), omega_load=jnp.asarray(200.0),
                       T_load=jnp.asarray(3000.0), gen_on=jnp.ones(2), connected=jnp.ones(2), fault_G=jnp.zeros(2))
    for w, expected in ((200.0, 3000.0), (100.0, 750.0), (300.0, 6750.0), (0.0, 0.0)):
        assert float(fan_torque(u, jnp.asarray(w))) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_fan_map_load_is_quadratic_beyond_its_speed_range():
    # between the map's speeds its torque table, below and above it the fan law from the
    # nearest end point
    from turboelectric.electrical.detailed import DetailedInputs, fan_torque

    N, Q = jnp.asarray([150.0, 200.0, 250.0]), jnp.asarray([1000.0, 1900.0, 3000.0])
    u = DetailedInputs(omega_gen=jnp.ones(2), omega_cmd=jnp.asarray(200.0), omega_load=jnp.asarray(200.0),
                       T_load=jnp.asarray(0.0), gen_on=jnp.ones(2), connected=jnp.ones(2), fault_G=jnp.zeros(2),
                       fan_N=N, fan_Q=Q)
    for w, expected in ((225.0, 2450.0), (300.0, 3000.0 * (300.0 / 250.0) ** 2), (75.0, 1000.0 * 0.25)):
        assert float(fan_torque(u, jnp.asarray(w))) == pytest.approx(expected, rel=1e-12)
