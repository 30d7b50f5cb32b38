"""Damped Newton-Raphson with an exact Jacobian, usable under jit and vmap.

Every lane of a vmapped call iterates until it converges or runs out of iterations; lanes
that are done are frozen by while_loop's batching. Failure never raises under jit: the
result carries a status, and `check_converged` turns it into an error at the API edge.

The pieces newton_solve and `solvers.chord` share live here: the step limit (`limit_step`),
the start of a while_loop whose first pass only evaluates (`blank_evaluation`) and the
accept-or-keep choice over a state (`select`). The status codes and the convergence norm are
`turboelectric.status`'s, shared with the power flow in the electrical layer.
"""

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.status import SolverStatus, residual_norm, solve_status

__all__ = ["NewtonResult", "NewtonStatus", "blank_evaluation", "failed_points", "first_failure", "limit_step",
           "newton_solve", "select"]

# the name the steady solvers and their callers have always used for the shared codes
NewtonStatus = SolverStatus


def limit_step(dx, max_step):
    """The Newton step dx with non-finite entries zeroed (a singular Jacobian) and shortened
    so that no unknown moves by more than max_step: the same numbers as
    dx · min(1, max_step / max |dx|), with a finite tangent at dx = 0 (forward-mode
    derivatives through the loop, where 0 · inf would be nan)."""
    dx = jnp.where(jnp.isfinite(dx), dx, 0.0)
    return dx * (max_step / jnp.maximum(jnp.max(jnp.abs(dx)), max_step))


def blank_evaluation(fn_aux, x0):
    """Zeros shaped as what fn_aux(x0) returns, (residual, aux): the state a while_loop
    starts from when its first pass evaluates the start itself, so that the model has one
    call site in the compiled loop instead of a second one before it."""
    zeros = lambda a: jnp.zeros(a.shape, a.dtype)  # noqa: E731
    return jax.tree_util.tree_map(zeros, jax.eval_shape(fn_aux, x0))


def select(keep_new, new, old):
    """new where keep_new, else old, leaf by leaf over matching pytrees (traceable)."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(keep_new, a, b), new, old)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class NewtonResult:
    """x solution [-]; residual at x [-]; residual_norm its 2-norm [-] (convergence itself
    is judged on max |residual|, as in every solver here; callers' tolerances on this field
    are on the 2-norm); iterations used; status a `SolverStatus` code (0 converged); aux what
    a has_aux residual returned beside the residual at x (None otherwise); jacobian ∂fn/∂x
    at x, exact (what the implicit function theorem needs for the sensitivities of the
    solution)."""

    x: jax.Array
    residual: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    status: jax.Array
    aux: object = None
    jacobian: jax.Array | None = None


def newton_solve(fn, x0, *, tol=1e-10, max_iter=60, max_step=0.25, max_backtracks=8, has_aux=False) -> NewtonResult:
    """Solve fn(x) = 0 for a square, scaled system (unknowns and residuals of order one).

    tol       converged when max |fn(x)| < tol
    max_step  largest change of any unknown in one step; Newton steps are shortened to it
    max_backtracks  step halvings allowed when the residual norm grows or turns non-finite
    has_aux   fn returns (r, aux); the aux at the solution comes back in `result.aux`, so a
              caller needs no extra model evaluation for its outputs
    """
    x0 = jnp.asarray(x0, dtype=float)
    fn_aux = fn if has_aux else (lambda x: (fn(x), None))

    def evaluate(x):
        # The model has this one call site: value, aux and Jacobian come from one
        # forward-mode pass, and full steps and backtracks alike go through it. Separate
        # sites for the start, the Jacobian, the full step and the halvings put five copies
        # of the model into the compiled program and tripled its compile time.
        def value_twice(x):
            r, aux = fn_aux(x)
            return r, (r, aux)

        J, (r, aux) = jax.jacfwd(value_twice, has_aux=True)(x)
        return r, aux, J

    def not_done(s):
        _, r, _, _, _, _, _, k, _, started = s
        n = residual_norm(r)
        return ~started | ((n >= tol) & (k < max_iter) & jnp.isfinite(n))

    def trial(s):
        # One evaluation per pass, at x + alpha·dx: a point that lowers the residual norm
        # (or the last halving allowed, or the start) is accepted and sets the next Newton
        # step; otherwise the step is halved and tried again.
        x, r, aux, J, dx, alpha, r_norm, k, i, started = s
        x_try = x + alpha * dx
        r_try, aux_try, J_try = evaluate(x_try)
        # the 2-norm, not max |r|: see `residual_norm`
        n_try = residual_norm(r_try, ord=2)
        accept = (n_try < r_norm) | (i >= max_backtracks) | ~started
        x, r, aux, J, dx, r_norm = select(accept, (x_try, r_try, aux_try, J_try,
                                                   limit_step(jnp.linalg.solve(J_try, -r_try), max_step), n_try),
                                          (x, r, aux, J, dx, r_norm))
        return (x, r, aux, J, dx, jnp.where(accept, 1.0, 0.5 * alpha), r_norm,
                k + (accept & started).astype(k.dtype), jnp.where(accept, 0, i + 1), jnp.asarray(True))

    r0, aux0 = blank_evaluation(fn_aux, x0)
    start = (x0, r0, aux0, jnp.zeros((r0.shape[0], x0.shape[0]), float), jnp.zeros_like(x0), jnp.asarray(1.0),
             jnp.asarray(jnp.inf), jnp.asarray(0), jnp.asarray(0), jnp.asarray(False))
    x, r, aux, J, *_, k, _, _ = jax.lax.while_loop(not_done, trial, start)
    # reported raw (a nan stays nan, not inf): the number callers and messages have always shown
    return NewtonResult(x=x, residual=r, residual_norm=jnp.linalg.norm(r), iterations=k, status=solve_status(r, tol),
                        aux=aux, jacobian=J)


def failed_points(status, residual_norm, tol):
    """Indices (flat) of the points of a solve, batched or not, that did not converge or
    whose residual norm is not below tol; eager, for error reporting at the API edge."""
    status = np.atleast_1d(np.asarray(status))
    norms = np.atleast_1d(np.asarray(residual_norm))
    return np.flatnonzero((status != SolverStatus.CONVERGED) | ~(norms < tol))


def first_failure(result: NewtonResult, tol):
    """The first failed point of a solve (batched or not) for an error message, or None:
    (flat index, its residual norm, the Newton status message, a " (k of n points
    failed)" suffix, empty for a single point)."""
    bad = failed_points(result.status, result.residual_norm, tol)
    if bad.size == 0:
        return None
    status = np.atleast_1d(np.asarray(result.status))
    norms = np.atleast_1d(np.asarray(result.residual_norm))
    i = int(bad[0])
    suffix = f" ({bad.size} of {status.size} points failed)" if np.ndim(result.status) > 0 else ""
    return i, float(norms[i]), SolverStatus(int(status[i])).message(), suffix
