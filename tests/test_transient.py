"""GTF transient and linearization: steady states hold, steps settle on the steady-state
solution, the implicit-function-theorem linear model matches finite differences and the
nonlinear response."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.solvers.linearize import linearize, simulate_linear
from turboelectric.solvers.newton import newton_solve
from turboelectric.solvers.pwlm import build_pwlm, interpolate
from turboelectric.solvers.steady import solve_steady
from turboelectric.solvers.transient import TransientError, check_transient, simulate
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.gtf_dynamics import GTFPlant, gtf_linear_fn, gtf_plant, input_vector, scaled_inertias
from turboelectric.systems.operating import baseline_inputs

DT = 0.015
N = int(10.0 / DT)  # one run length for every test: one compilation


@pytest.fixture(scope="module")
def plant():
    d = design_gtf()
    return GTFPlant(d, scaled_inertias(d))


def _steady(plant, alt, mach, nfc):
    inp = baseline_inputs(alt, mach, nfc)
    # transients take the extraction as the generator's demand: freeze the scheduled value
    ss = solve_steady(plant.design, inp, nfc_target=nfc)
    inp = dataclasses.replace(ss.inputs, P_LP_ext=ss.outputs.P_LP_ext, LP_ext_max_fraction=jnp.asarray(1.0))
    s = jnp.stack([ss.outputs.N_L, ss.outputs.N_H])
    return inp, s, ss.newton.x[:7]


_sim = jax.jit(lambda p, s0, x0, U: simulate(gtf_plant, p, s0, x0, U, DT))


def _series(u, n, **scaled):
    U = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (n,) + jnp.shape(v)), u)
    return dataclasses.replace(U, **{k: getattr(U, k) * f for k, f in scaled.items()})


def test_steady_state_stays_put(plant):
    u, s0, x0 = _steady(plant, 10668.0, 0.78, 90.0)
    res = _sim(plant, s0, x0, _series(u, N))
    check_transient(res)
    drift = np.max(np.abs(np.asarray(res.states) / np.asarray(s0) - 1.0))
    assert drift < 1e-6


@pytest.mark.parametrize("alt, mach, nfc", [(10668.0, 0.78, 90.0), (0.0, 0.0, 80.0)])
def test_fuel_step_settles_on_the_new_steady_state(plant, alt, mach, nfc):
    u, s0, x0 = _steady(plant, alt, mach, nfc)
    res = _sim(plant, s0, x0, _series(u, N, Wf=1.03))
    check_transient(res)
    target = solve_steady(plant.design, dataclasses.replace(u, Wf=u.Wf * 1.03))
    s_ss = np.asarray([target.outputs.N_L, target.outputs.N_H])
    assert np.max(np.abs(np.asarray(res.states[-1]) / s_ss - 1.0)) < 1e-5
    # and the spools did move: the test is not passed by a frozen run
    assert np.min(np.abs(s_ss / np.asarray(s0) - 1.0)) > 1e-3


def test_autodiff_A_matches_central_differences(plant):
    u, s0, x0 = _steady(plant, 6096.0, 0.6, 85.0)
    fn = gtf_linear_fn(plant, u)
    lm = linearize(fn, x0, s0, input_vector(u))

    def rates(s):
        # the derivative with the flow balance re-solved at the perturbed speeds
        sol = newton_solve(lambda x: fn(x, s, input_vector(u))[0], x0, tol=1e-13)
        return fn(sol.x, s, input_vector(u))[1]

    # small steps: the cubic maps have piecewise second derivatives, so the O(h²) error of
    # central differences holds only within a map cell
    h = 1e-5 * np.asarray(s0)
    cols = [(rates(s0 + h[j] * jnp.eye(2)[j]) - rates(s0 - h[j] * jnp.eye(2)[j])) / (2 * h[j]) for j in range(2)]
    A_fd = np.stack([np.asarray(c) for c in cols], axis=1)
    assert np.max(np.abs(A_fd - np.asarray(lm.A))) / np.max(np.abs(np.asarray(lm.A))) < 1e-5


def _step_error(plant, pw, i, step, n):
    pts = envelope_points()
    alt, mach, nfc = pts["alt_m"][i], pts["mach"][i], pts["nfc_pct"][i]
    u, s0, x0 = _steady(plant, alt, mach, nfc)
    lm = interpolate(pw, alt, mach, nfc)
    # at a grid point the interpolated model is that point's own linearization
    np.testing.assert_allclose(np.asarray(lm.s_eq), np.asarray(s0), rtol=1e-9)
    res = _sim(plant, s0, x0, _series(u, n, Wf=1.0 + step))
    check_transient(res)
    du = jnp.zeros((n, lm.B.shape[1])).at[:, 0].set(step * u.Wf)
    _, dY = simulate_linear(lm, du, DT)
    nl = np.asarray(res.outputs.Nfc_pct) - float(lm.y_eq[0])
    assert abs(nl[-1]) > 0
    return np.max(np.abs(nl - np.asarray(dY[:, 0]))) / abs(nl[-1])


# One point per altitude row from sea level to 37,500 ft, the middle Mach number of the
# row, 88 % corrected fan speed: envelope index = row·66 + 3·11 + 3.
TEN_POINTS = [row * 66 + 3 * 11 + 3 for row in range(10)]


@pytest.fixture(scope="module")
def pwlm(plant):
    return build_pwlm(plant.design)


def test_pwlm_step_response_matches_nonlinear_at_ten_points(plant, pwlm):
    errors = [_step_error(plant, pwlm, i, 0.01, N) for i in TEN_POINTS]
    assert max(errors) < 0.02, errors


def test_remaining_mismatch_is_plant_nonlinearity(plant, pwlm):
    # Where the 1 % response departs most from the linear one (96 % Nfc, where the fan runs
    # across a speed line of its map), halving the step halves the mismatch: a second-order
    # effect of the plant, not an error of the linear model.
    i = 3 * 66 + 3 * 11 + 1
    e1 = _step_error(plant, pwlm, i, 0.01, N)
    e2 = _step_error(plant, pwlm, i, 0.005, N)
    assert 0.4 < e2 / e1 < 0.6


def test_pwlm_interpolates_between_grid_points(plant, pwlm):
    pw = pwlm
    a = interpolate(pw, pw.alt_m[3], pw.mach[3, 2], 80.0)
    b = interpolate(pw, pw.alt_m[3], pw.mach[3, 2], 84.0)
    mid = interpolate(pw, pw.alt_m[3], pw.mach[3, 2], 82.0)
    np.testing.assert_allclose(np.asarray(mid.A), 0.5 * (np.asarray(a.A) + np.asarray(b.A)), rtol=1e-12)
    # every envelope point is open-loop stable: both spool eigenvalues negative
    eig = np.linalg.eigvals(np.asarray(pw.models.A).reshape(-1, 2, 2))
    assert np.all(eig.real < 0)


def test_failed_step_names_the_time(plant):
    u, s0, x0 = _steady(plant, 10668.0, 0.78, 90.0)
    n = N
    U = _series(u, n)
    # a fuel cut to 2 % at t = 1 s: the spools run down out of the maps and the flow
    # balance stops converging; the run must stop there and say so, with no NaN
    wf = jnp.where(jnp.arange(n) * DT >= 1.0, 0.02 * u.Wf, u.Wf)
    res = _sim(plant, s0, x0, dataclasses.replace(U, Wf=wf))
    assert np.all(np.isfinite(np.asarray(res.states)))
    with pytest.raises(TransientError, match=r"transient stopped at t = \d+\.\d{3} s"):
        check_transient(res)
    assert float(res.fail_time) >= 1.0
