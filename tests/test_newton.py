"""Newton and chord solvers against problems with known roots, and the status codes, norm and
step limit they share."""

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.electrical.powerflow import PowerFlowStatus
from turboelectric.solvers.chord import chord_solve, chord_solve_implicit
from turboelectric.solvers.newton import NewtonStatus, limit_step, newton_solve
from turboelectric.status import SolverStatus, residual_norm, solve_status


def circle_line(x, c):
    # x0² + x1² = 2c², x0 = x1  →  root (c, c) from a positive start
    return jnp.stack([x[0] ** 2 + x[1] ** 2 - 2.0 * c**2, x[0] - x[1]])


def test_known_root_and_quadratic_convergence():
    res = newton_solve(lambda x: circle_line(x, 1.5), jnp.array([1.0, 2.0]), tol=1e-13)
    assert int(res.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(np.asarray(res.x), [1.5, 1.5], rtol=1e-13)
    # quadratic convergence needs only a handful of iterations from this start
    assert int(res.iterations) <= 7


def test_batched_lanes_converge_independently():
    cs = jnp.array([0.5, 1.0, 3.0, 10.0])
    starts = jnp.stack([cs * 1.3, cs * 0.8], axis=1)
    res = jax.jit(jax.vmap(lambda c, x0: newton_solve(lambda x: circle_line(x, c), x0, tol=1e-12, max_step=5.0)))(cs, starts)
    assert np.all(np.asarray(res.status) == NewtonStatus.CONVERGED)
    np.testing.assert_allclose(np.asarray(res.x), np.stack([cs, cs], axis=1), rtol=1e-12)


def test_a_batch_member_already_solved_buys_its_neighbours_no_jacobians():
    """Chord solves side by side share a refresh when any member still iterating asks for
    one. A member solved at its start, still asking for the Jacobian its first solve never
    needed, must not make every iteration of a neighbour a refresh: the neighbour, started
    from a stale inverse, spends the Jacobians and iterations it spends alone, and lands on
    the same bits."""
    def fn(x, c):
        return jnp.array([x[0] ** 2 + x[1] ** 2 - 2.0 * c * c, x[0] - x[1]]), None

    def solve(x0, c, J_inv, need, batch_axis=None):
        return chord_solve(lambda x: fn(x, c), x0, J_inv, need_jacobian=need, tol=1e-12, refresh_ratio=0.05,
                           batch_axis=batch_axis)

    root = jnp.array([1.0, 1.0])
    # a stale inverse, of the Jacobian at another point
    J_inv = jnp.linalg.inv(jax.jacfwd(lambda x: fn(x, 1.0)[0])(jnp.array([2.0, 0.5])))
    alone = solve(jnp.array([1.2, 1.1]), 1.0, J_inv, False)
    both = jax.vmap(lambda x0, c, J, need: solve(x0, c, J, need, batch_axis="lane"), axis_name="lane")(
        jnp.stack([jnp.array([1.2, 1.1]), root]), jnp.array([1.0, 1.0]), jnp.stack([J_inv, jnp.zeros((2, 2))]),
        jnp.array([False, True]))
    assert bool(alone.converged) and np.asarray(both.converged).all()
    assert int(alone.jacobians) >= 1 and int(alone.iterations) > int(alone.jacobians)
    assert int(both.jacobians[0]) == int(alone.jacobians)
    assert int(both.iterations[0]) == int(alone.iterations)
    np.testing.assert_array_equal(np.asarray(both.x[0]), np.asarray(alone.x))
    assert int(both.iterations[1]) == 0 and int(both.jacobians[1]) == 0


def test_no_root_reports_iteration_limit():
    # x² + 1 = 0 has no real root: the solver must stop and say so, not return a fake root
    res = newton_solve(lambda x: x**2 + 1.0, jnp.array([0.3]), max_iter=30)
    assert int(res.status) == NewtonStatus.MAX_ITERATIONS
    assert float(res.residual_norm) >= 1.0


def test_step_limit_keeps_iterates_in_domain():
    # log(x) = 0 from x = 10: a full Newton step lands at x < 0 where log is NaN; the step
    # limit and backtracking must keep every iterate finite and still converge to x = 1.
    res = newton_solve(lambda x: jnp.log(x), jnp.array([10.0]), max_step=0.5, tol=1e-12)
    assert int(res.status) == NewtonStatus.CONVERGED
    np.testing.assert_allclose(np.asarray(res.x), [1.0], atol=1e-12)


def test_one_status_enumeration_for_every_solver():
    # the names callers use are the one enumeration, with the codes they always had
    assert NewtonStatus is SolverStatus and PowerFlowStatus is SolverStatus
    assert [(s.name, int(s)) for s in SolverStatus] == [
        ("CONVERGED", 0), ("MAX_ITERATIONS", 1), ("NONFINITE", 2), ("STALLED", 3)]
    assert all(s.message() for s in SolverStatus)


def test_chord_reports_the_same_status_codes_as_newton():
    def chord(fn, x0, **kw):
        return chord_solve(lambda x: (fn(x), None), jnp.asarray(x0), None, need_jacobian=True, **kw)

    # log(x) from 10 with a long step limit: chord has no backtracking, so its first step
    # lands at x < 0, where Newton's line search would have halved it
    for fn, x0, kw, status in ((lambda x: circle_line(x, 1.5), [1.0, 2.0], {}, SolverStatus.CONVERGED),
                               (lambda x: x**2 + 1.0, [0.3], {}, SolverStatus.MAX_ITERATIONS),
                               (jnp.log, [10.0], {"max_step": 20.0}, SolverStatus.NONFINITE)):
        c = chord(fn, x0, **kw)
        assert int(c.status) == status and bool(c.converged) == (status == SolverStatus.CONVERGED)
    assert int(newton_solve(lambda x: x**2 + 1.0, jnp.array([0.3])).status) == SolverStatus.MAX_ITERATIONS
    # the implicit variant carries the code through custom_root's float diagnostics
    implicit = chord_solve_implicit(lambda x: (circle_line(x, 1.5), None), jnp.array([1.0, 2.0]), None,
                                    need_jacobian=True)
    assert int(implicit.status) == SolverStatus.CONVERGED and bool(implicit.converged)


def test_residual_norm_judges_a_non_finite_residual_failed():
    r = jnp.array([3.0, -4.0])
    assert float(residual_norm(r)) == 4.0 and float(residual_norm(r, ord=2)) == 5.0
    for bad in (jnp.nan, jnp.inf):
        assert float(residual_norm(r.at[0].set(bad))) == np.inf
        assert int(solve_status(r.at[0].set(bad), 1e-10)) == SolverStatus.NONFINITE
    assert int(solve_status(r, 1e-10)) == SolverStatus.MAX_ITERATIONS
    assert int(solve_status(r, 1e-10, stopped=jnp.asarray(SolverStatus.STALLED))) == SolverStatus.STALLED
    assert int(solve_status(1e-12 * r, 1e-10, stopped=jnp.asarray(SolverStatus.STALLED))) == SolverStatus.CONVERGED


def test_step_limit_shortens_long_steps_keeps_short_ones_and_has_a_tangent_at_zero():
    np.testing.assert_array_equal(limit_step(jnp.array([1.0, -0.5]), 0.25), [0.25, -0.125])
    np.testing.assert_array_equal(limit_step(jnp.array([0.1, jnp.nan]), 0.25), [0.1, 0.0])
    tangent = jax.jacfwd(lambda d: limit_step(d, 0.25))(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(tangent)))


def test_a_jacobian_by_blocks_is_the_jacobian_of_a_block_diagonal_system():
    """block_jacobian seeds every block's j-th column in one pass: for a system whose
    residuals depend only on their own block's unknowns it is jax.jacfwd's Jacobian, with
    blocks of unequal size (3, 1, 2)."""
    from turboelectric.solvers.chord import block_jacobian

    def f(x):
        a, b, c = x[:3], x[3:4], x[4:]
        return jnp.concatenate([jnp.array([a[0] * a[1], jnp.sin(a[2]) + a[0] ** 2, a[1] * a[2] ** 3]), jnp.exp(b),
                                jnp.array([c[0] * c[1], c[1] - c[0] ** 2])])

    x = jnp.array([0.3, -1.2, 0.7, 0.1, 2.0, -0.4])
    full = np.asarray(jax.jacfwd(f)(x))
    np.testing.assert_allclose(np.asarray(block_jacobian(f, x, (3, 1, 2))), full, rtol=1e-15, atol=0.0)
    assert np.count_nonzero(full) > 0
