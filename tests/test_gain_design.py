"""Gain design of the Fig. 8 loop: every loop the tool designs is rebuilt here in
python-control from the plant matrices, the spec's actuator, sensor and delay and the
designed Kp, Ki, and must meet GM ≥ 6 dB, PM ≥ 60°, stability and ≤ 1 % overshoot; the
gains follow the stated rule in closed form; the scheduled lookups interpolate the tables."""

import dataclasses

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.control.gain_design import (GTF_LOOP, TAILFAN_LOOP, GainDesignError, build_tailfan_plant,
                                               FADEC_COLUMNS, FADEC_REGULATED, design_gains, design_tailfan_gains,
                                               fadec_table, loop_report, pade_coefficients, scheduled_fadec,
                                               scheduled_gains, scheduled_tailfan_gains)
from turboelectric.gas.station import T_STD
from turboelectric.solvers.linearize import LinearModel
from turboelectric.solvers.pwlm import PWLM, build_pwlm
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.tailfan import TailFanInputs, inlet_state
from turboelectric.systems.tailfan_design import design_tailfan


def _loop(A, b, c, d, Kp, Ki, spec):
    """The test's own loop: (open loop L, closed loop Nfc_cmd → Nfc), python-control TFs."""
    # G = c (sI − A)⁻¹ b + d by the determinant lemma, det(sI − A + b c) − det(sI − A)
    # over det(sI − A); leading terms that cancel to rounding are dropped
    den = np.poly(A)
    num = np.poly(A - np.outer(b, c)) - den + d * den
    G = control.tf(num[int(np.argmax(np.abs(num) > 1e-12 * np.max(np.abs(num)))):], den)
    pi = control.tf([Kp, Ki], [1.0, 0.0])
    delay = control.tf(*control.pade(spec.delay_samples * spec.dt, spec.pade_order))
    actuator = control.tf([1.0], [spec.tau_actuator, 1.0])
    sensor = control.tf([1.0], [spec.tau_sensor, 1.0])
    forward = pi * delay * actuator * G
    return forward * sensor, control.feedback(forward, sensor)


def _node_loop(models, table, i, spec, u=0, y=0):
    m = jax.tree_util.tree_map(lambda v: np.asarray(v)[i], models)
    return _loop(m.A, m.B[:, u], m.C[y], m.D[y, u], float(table.Kp[i]), float(table.Ki[i]), spec)


def _check_margins(models, table, spec, nodes):
    worst_gm, worst_pm = np.inf, np.inf
    for i in nodes:
        L, T = _node_loop(models, table, i, spec)
        gm, pm, *_ = control.stability_margins(L)
        worst_gm, worst_pm = min(worst_gm, 20.0 * np.log10(gm)), min(worst_pm, pm)
        assert np.max(np.real(T.poles())) < 0.0, i
    assert worst_gm >= spec.gm_min_db, worst_gm
    assert worst_pm >= spec.pm_min_deg, worst_pm
    return worst_gm, worst_pm


def _check_steps(models, table, spec, nodes, max_rise_s=np.inf):
    for i in nodes:
        info = control.step_info(_node_loop(models, table, i, spec)[1])
        assert info["Overshoot"] <= spec.overshoot_max_pct, (i, info["Overshoot"])
        assert info["RiseTime"] <= max_rise_s, (i, info["RiseTime"])


def _sample(shape, k, seed=0):
    rng = np.random.default_rng(seed)
    return [np.unravel_index(j, shape) for j in rng.choice(int(np.prod(shape)), k, replace=False)]


# ---------------------------------------------------------------- fast: synthetic plants

def _synthetic(p_slow, p_fast, gain):
    """A (2, 2, 2) grid of plants G = gain / ((s + p_slow)(s + p_fast)) as a PWLM."""
    shape = (2, 2, 2)
    A = np.zeros(shape + (2, 2))
    A[..., 0, 0], A[..., 1, 1] = -p_slow, -p_fast
    A[..., 0, 1] = 1.0  # a coupled, non-normal pair: the poles stay on the diagonal
    B = np.zeros(shape + (2, 1))
    B[..., 1, 0] = gain
    C = np.zeros(shape + (1, 2))
    C[..., 0, 0] = 1.0
    z = jnp.zeros(shape + (2,))
    models = LinearModel(A=jnp.asarray(A), B=jnp.asarray(B), C=jnp.asarray(C), D=jnp.zeros(shape + (1, 1)),
                         s_eq=z, u_eq=z[..., :1], y_eq=z[..., :1], x_eq=z)
    return PWLM(models=models, alt_m=jnp.array([0.0, 1000.0]), mach=jnp.array([[0.0, 0.5], [0.2, 0.6]]),
                power_pct=jnp.array([60.0, 100.0]))


def _varied():
    rng = np.random.default_rng(3)
    return _synthetic(rng.uniform(0.3, 2.0, (2, 2, 2)), rng.uniform(4.0, 40.0, (2, 2, 2)),
                      rng.uniform(50.0, 3000.0, (2, 2, 2)))


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_pade_coefficients_are_python_controls(n):
    num, den = control.pade(0.0225, n)
    mine = pade_coefficients(0.0225, n)
    np.testing.assert_allclose(mine[0], np.asarray(num) / den[0], rtol=1e-12)
    np.testing.assert_allclose(mine[1], np.asarray(den) / den[0], rtol=1e-12)


def test_gains_follow_the_rule_in_closed_form():
    # With the PI zero on the slow pole, L(jω) = Kp·gain / (jω (jω + p_fast)) × lags of unit
    # (delay) or known magnitude, so 0 dB at ωc fixes Kp by hand.
    plant = _varied()
    table = design_gains(plant, GTF_LOOP)
    m = plant.models
    p_slow, p_fast, gain = -np.asarray(m.A[..., 0, 0]), -np.asarray(m.A[..., 1, 1]), np.asarray(m.B[..., 1, 0])
    w = GTF_LOOP.wc_target
    lags = np.hypot(1.0, w * GTF_LOOP.tau_actuator) * np.hypot(1.0, w * GTF_LOOP.tau_sensor)
    np.testing.assert_allclose(np.asarray(table.wc), w)
    np.testing.assert_allclose(np.asarray(table.Kp), w * np.hypot(w, p_fast) * lags / gain, rtol=1e-10)
    np.testing.assert_allclose(np.asarray(table.Ki) / np.asarray(table.Kp), p_slow, rtol=1e-10)
    _check_margins(plant.models, table, GTF_LOOP, list(np.ndindex(2, 2, 2)))


def test_tool_margins_agree_with_python_control():
    plant = _varied()
    table = design_gains(plant, GTF_LOOP)
    rep = loop_report(table, plant, GTF_LOOP, step=True)
    flat = lambda v: np.asarray(v).reshape(-1)  # noqa: E731
    # the tool reads margins on a frequency grid; python-control solves for the crossings
    np.testing.assert_allclose(flat(table.gm_db), rep.gm_db, atol=0.01)
    np.testing.assert_allclose(flat(table.pm_deg), rep.pm_deg, atol=0.01)
    np.testing.assert_allclose(flat(table.rise_time_s), rep.rise_time_s, rtol=1e-3)


def test_crossover_is_lowered_where_the_target_is_out_of_reach():
    # A fast pole at 4 rad/s takes ~50° of phase at 5 rad/s: PM < 60° there, so the
    # bisection must come down, and the loop it settles on must pass python-control.
    plant = _synthetic(np.full((2, 2, 2), 0.5), np.full((2, 2, 2), 4.0), np.full((2, 2, 2), 100.0))
    spec = dataclasses.replace(GTF_LOOP, wc_target=5.0)
    table = design_gains(plant, spec)
    assert np.all(np.asarray(table.wc) < 0.9 * spec.wc_target)
    nodes = list(np.ndindex(2, 2, 2))
    _check_margins(plant.models, table, spec, nodes)
    _check_steps(plant.models, table, spec, nodes[:2])
    # and no lower than it needs: for this second-order-like loop the overshoot binds before
    # the PM, and the bisection stops on its guard
    info = control.step_info(_node_loop(plant.models, table, (0, 0, 0), spec)[1])
    assert spec.overshoot_max_pct - 1.5 * spec.overshoot_guard_pct < info["Overshoot"]


def test_impossible_requirements_raise_naming_the_node():
    plant = _synthetic(np.full((2, 2, 2), 0.5), np.full((2, 2, 2), 4.0), np.full((2, 2, 2), 100.0))
    spec = dataclasses.replace(GTF_LOOP, wc_target=20.0, wc_min=15.0)
    with pytest.raises(GainDesignError, match=r"alt 0 m, Mach 0\.000, power 60\.0 %.*8 of 8 nodes"):
        design_gains(plant, spec)


# ---------------------------------------------------------------- GTF over the envelope

@pytest.fixture(scope="module")
def pwlm():
    return build_pwlm(design_gtf())


@pytest.fixture(scope="module")
def gtf_table(pwlm):
    return design_gains(pwlm)


@pytest.mark.slow
def test_gtf_margins_at_all_726_points(pwlm, gtf_table):
    nodes = list(np.ndindex(gtf_table.Kp.shape))
    assert len(nodes) == 726
    _check_margins(pwlm.models, gtf_table, GTF_LOOP, nodes)


@pytest.mark.slow
def test_gtf_crossover_is_the_target_and_zero_cancels_the_slow_spool(pwlm, gtf_table):
    # the margins held at the target everywhere, so python-control must find ωc = target
    for i in _sample(gtf_table.Kp.shape, 30):
        L, _ = _node_loop(pwlm.models, gtf_table, i, GTF_LOOP)
        assert control.stability_margins(L)[4] == pytest.approx(GTF_LOOP.wc_target, rel=1e-6)
    poles = np.linalg.eigvals(np.asarray(pwlm.models.A))
    assert np.max(np.abs(poles.imag)) == 0.0
    np.testing.assert_allclose(np.asarray(gtf_table.Ki) / np.asarray(gtf_table.Kp), -np.max(poles.real, axis=-1),
                               rtol=1e-9)


@pytest.mark.slow
def test_gtf_steps_are_critically_damped_and_within_the_papers_rise_times(pwlm, gtf_table):
    # a random sample plus the extremes of what the design reports
    rt = np.asarray(gtf_table.rise_time_s)
    gm = np.asarray(gtf_table.gm_db)
    extremes = [np.unravel_index(int(np.argmax(rt)), rt.shape), np.unravel_index(int(np.argmin(rt)), rt.shape),
                np.unravel_index(int(np.argmin(gm)), gm.shape)]
    # paper Fig. 10: all PWLM rise times within 5 s
    _check_steps(pwlm.models, gtf_table, GTF_LOOP, _sample(rt.shape, 30) + extremes, max_rise_s=5.0)


@pytest.mark.slow
def test_gtf_aggressive_target_still_meets_spec(pwlm):
    spec = dataclasses.replace(GTF_LOOP, wc_target=20.0)
    table = design_gains(pwlm, spec)
    assert np.max(np.asarray(table.wc)) < spec.wc_target
    _check_margins(pwlm.models, table, spec, _sample(table.Kp.shape, 60, seed=1))
    os_ = np.asarray(table.overshoot_pct)
    _check_steps(pwlm.models, table, spec, _sample(os_.shape, 15, seed=2)
                 + [np.unravel_index(int(np.argmax(os_)), os_.shape)])


@pytest.mark.slow
def test_scheduled_gains_are_the_table_at_nodes_and_interpolate_between(pwlm, gtf_table):
    lookup = jax.jit(scheduled_gains)
    Kp, Ki = np.asarray(gtf_table.Kp), np.asarray(gtf_table.Ki)
    alt, mach, power = np.asarray(pwlm.alt_m), np.asarray(pwlm.mach), np.asarray(pwlm.power_pct)
    for i in _sample(Kp.shape, 20, seed=4):
        kp, ki = lookup(gtf_table, pwlm, alt[i[0]], mach[i[0], i[1]], power[i[2]])
        assert float(kp) == pytest.approx(Kp[i], rel=1e-13) and float(ki) == pytest.approx(Ki[i], rel=1e-13)
    # halfway along power at a flight condition: linear interpolation gives the mean
    a, m, p = 4, 2, 5
    kp, _ = lookup(gtf_table, pwlm, alt[a], mach[a, m], 0.5 * (power[p] + power[p + 1]))
    assert float(kp) == pytest.approx(0.5 * (Kp[a, m, p] + Kp[a, m, p + 1]), rel=1e-12)
    # anywhere inside: between the least and the largest of the eight neighbours
    rng = np.random.default_rng(5)
    for _ in range(50):
        ia = int(rng.integers(0, alt.size - 1))
        q_alt = rng.uniform(alt[ia], alt[ia + 1])
        q_mach = rng.uniform(max(mach[ia, 0], mach[ia + 1, 0]), min(mach[ia, -1], mach[ia + 1, -1]))
        q_pow = rng.uniform(power[0], power[-1])
        ip = int(np.searchsorted(power, q_pow)) - 1
        near = []
        for r in (ia, ia + 1):
            im = min(max(int(np.searchsorted(mach[r], q_mach)) - 1, 0), mach.shape[1] - 2)
            near += [Kp[r, im + dm, ip + dp] for dm in (0, 1) for dp in (0, 1)]
        kp, _ = lookup(gtf_table, pwlm, q_alt, q_mach, q_pow)
        assert min(near) * (1 - 1e-12) <= float(kp) <= max(near) * (1 + 1e-12)
    # traceable: a derivative through the lookup exists and is finite
    dkp = jax.grad(lambda q: scheduled_gains(gtf_table, pwlm, alt[3], mach[3, 2], q)[0])(83.0)
    assert np.isfinite(float(dkp))


@pytest.mark.slow
def test_fadec_limiters_cross_over_with_the_set_point_loop(pwlm, gtf_table):
    # The limiter on output y has gain Kp·scale_y: its loop gain at the designed crossover
    # must equal the set-point loop's, |Kp·scale_y·G_y(jωc)| = |Kp·G_Nfc(jωc)|, with G from
    # python-control on the PWLM's matrices.
    table = fadec_table(pwlm, gtf_table)
    values = np.asarray(table.values)
    col = {k: i for i, k in enumerate(FADEC_COLUMNS)}
    for i in _sample(gtf_table.Kp.shape, 25, seed=7):
        m = jax.tree_util.tree_map(lambda v: np.asarray(v)[i], pwlm.models)
        n = m.A.shape[0]
        C = np.vstack([np.eye(n)[k] if kind == "x" else m.C[k] for kind, k in FADEC_REGULATED])
        D = np.array([0.0 if kind == "x" else m.D[k, 0] for kind, k in FADEC_REGULATED])
        G = control.ss(m.A, m.B[:, :1], C, D[:, None])(1j * float(gtf_table.wc[i]))[:, 0]
        gains = values[i][[col[f"scale_{k}"] for k in ("Nfc", "N_L", "N_H", "Ps3", "EGT")]] * np.abs(G)
        np.testing.assert_allclose(gains, np.abs(G[0]), rtol=1e-9)
        assert values[i][col["b_Ndot"]] == pytest.approx(m.B[1, 0], rel=1e-12)
    # why not the steady gains: at high altitude and low power EGT falls with more fuel in
    # steady state, yet the limiter's scale stays positive
    A, B, Cm, Dm = (np.asarray(v) for v in (pwlm.models.A, pwlm.models.B, pwlm.models.C, pwlm.models.D))
    dc_egt = np.einsum("...j,...j->...", Cm[..., 6, :], -np.linalg.solve(A, B[..., :, :1])[..., 0]) + Dm[..., 6, 0]
    assert np.any(dc_egt < 0.0) and np.all(values[..., col["scale_EGT"]] > 0.0)
    # one lookup gives the table's Kp, Ki at a node
    a, mi, p = 5, 3, 4
    v = scheduled_fadec(table, pwlm.alt_m[a], pwlm.mach[a, mi], pwlm.power_pct[p])
    assert float(v[0]) == pytest.approx(float(gtf_table.Kp[a, mi, p]), rel=1e-13)
    assert float(v[1]) == pytest.approx(float(gtf_table.Ki[a, mi, p]), rel=1e-13)


# ---------------------------------------------------------------- tail fan

@pytest.fixture(scope="module")
def tailfan():
    design = design_tailfan()
    plant = build_tailfan_plant(design)
    return design, plant, design_tailfan_gains(plant)


def test_tailfan_plant_is_the_shaft_equation(tailfan):
    design, plant, _ = tailfan
    m = plant.plant.models
    # dω/dt = (τ_motors − τ_fan(ω)) / I: the torque enters through 1/I
    np.testing.assert_allclose(np.asarray(m.B[..., 0, 0]), 1.0 / float(design.inertia), rtol=1e-12)
    # and the speed term is the fan's torque slope, with the flow re-matched at each speed
    i = (9, 3, 6)
    N0 = float(m.s_eq[i][0])
    u = TailFanInputs(alt_m=jnp.asarray(float(plant.plant.alt_m[i[0]])), mach=jnp.asarray(float(plant.plant.mach[i[:2]])))
    tau = [float(solve_tailfan(design, u, N=N0 * (1 + h)).outputs.P_fan) / (N0 * (1 + h)) for h in (1e-5, -1e-5)]
    slope = -(tau[0] - tau[1]) / (2e-5 * N0) / float(design.inertia)
    assert float(m.A[i][0, 0]) == pytest.approx(slope, rel=1e-6)
    # dNc/dN from the fan-face temperature alone
    _, Tt2, _ = inlet_state(design, u)
    assert float(plant.dNc_dN[i]) == pytest.approx(100.0 / (float(design.Nc_des) * np.sqrt(float(Tt2) / T_STD)),
                                                   rel=1e-12)
    assert float(m.C[i][0, 0]) == pytest.approx(float(plant.dNc_dN[i]), rel=1e-9)
    # the grid stays under the motors' power and the fan's speed limit
    assert np.max(np.asarray(plant.P_shaft)) <= float(design.P_des) * (1 + 1e-9)
    assert np.max(np.asarray(m.s_eq[..., 0])) <= float(design.N_max) * (1 + 1e-9)


def test_tailfan_margins_at_all_nodes(tailfan):
    _, plant, table = tailfan
    nodes = list(np.ndindex(table.gains.Kp.shape))
    _check_margins(plant.plant.models, table.gains, TAILFAN_LOOP, nodes)
    _check_steps(plant.plant.models, table.gains, TAILFAN_LOOP, _sample(table.gains.Kp.shape, 10))


def test_tailfan_is_faster_and_its_torque_step_fits_the_motors(tailfan):
    design, plant, table = tailfan
    rise = np.asarray(table.gains.rise_time_s)
    # paper §V.A: the electric tail fan responds faster than the GTF (whose loop rises in 1.2–2.0 s)
    assert np.max(rise) < 1.0
    # the proportional torque on a 10 % Nc step stays inside both motors' overload torque
    assert 10.0 * np.max(np.asarray(table.gains.Kp)) < 2.0 * float(design.torque_motor_max)


def test_tailfan_lookup_on_measured_nc(tailfan):
    _, plant, table = tailfan
    lookup = jax.jit(scheduled_tailfan_gains)
    alt, mach, nc = np.asarray(plant.plant.alt_m), np.asarray(plant.plant.mach), np.asarray(plant.nc_pct)
    Kp, Ki, dn = (np.asarray(v) for v in (table.gains.Kp, table.gains.Ki, plant.dNc_dN))
    for i in _sample(Kp.shape, 20, seed=6):
        kp, ki, d = lookup(table, alt[i[0]], mach[i[:2]], nc[i])
        np.testing.assert_allclose([kp, ki, d], [Kp[i], Ki[i], dn[i]], rtol=1e-12)
    a, m, p = 6, 1, 3
    kp, ki, _ = lookup(table, alt[a], mach[a, m], 0.5 * (nc[a, m, p] + nc[a, m, p + 1]))
    assert float(ki) == pytest.approx(0.5 * (Ki[a, m, p] + Ki[a, m, p + 1]), rel=1e-12)
    # beyond the top level the edge is held, not extrapolated
    kp, ki, _ = lookup(table, alt[a], mach[a, m], nc[a, m, -1] + 20.0)
    assert float(ki) == pytest.approx(Ki[a, m, -1], rel=1e-12)


def test_margin_finder_reads_crossings_both_ways_on_its_grid():
    # synthetic loop curves on the design's frequency grid: a phase that rises through −180°
    # (a conditionally stable loop) and one that falls through it, with the gain known there;
    # the gain margin is minus the gain at the crossing, wherever the phase comes from
    from turboelectric.control.gain_design import _W_GRID, _margins

    x = np.log(_W_GRID)[None, :]
    mag = np.full_like(x, -6.0) - 2.0 * x  # −6 dB at ω = 1 rad/s, falling 2 dB per e-fold
    rising = -180.0 + 40.0 * (x - 0.5)  # through −180° at ω = e^0.5
    falling = -180.0 - 40.0 * (x - 0.5)
    for phase in (rising, falling):
        gm, pm, w180 = (np.asarray(v) for v in _margins(jnp.asarray(mag), jnp.asarray(phase), GTF_LOOP))
        assert float(gm[0]) == pytest.approx(6.0 + 2.0 * 0.5, abs=1e-6)
        assert float(w180[0]) == pytest.approx(np.exp(0.5), rel=1e-6)
    # a phase that comes within half a degree of −180° and turns back has no crossing there
    near_miss = -180.5 - 0.5 * (x - 0.5) ** 2
    gm, _, w180 = _margins(jnp.asarray(mag), jnp.asarray(near_miss), GTF_LOOP)
    assert np.isinf(float(gm[0])) and np.isinf(float(w180[0]))
    # the gain crossing: 0 dB at ω = e^−3, where the phase is 180° − PM
    mag = -2.0 * (x + 3.0)
    gm, pm, _ = _margins(jnp.asarray(mag), jnp.asarray(falling), GTF_LOOP)
    assert float(pm[0]) == pytest.approx(180.0 + (-180.0 - 40.0 * (-3.0 - 0.5)), abs=1e-6)
