"""Damped Newton-Raphson with an exact Jacobian, usable under jit and vmap.

Every lane of a vmapped call iterates until it converges or runs out of iterations; lanes
that are done are frozen by while_loop's batching. Failure never raises under jit: the
result carries a status, and `check_converged` turns it into an error at the API edge.
"""

from dataclasses import dataclass
from enum import IntEnum

import jax
import jax.numpy as jnp


class NewtonStatus(IntEnum):
    CONVERGED = 0
    MAX_ITERATIONS = 1
    NONFINITE = 2

    def message(self) -> str:
        return {
            NewtonStatus.CONVERGED: "converged",
            NewtonStatus.MAX_ITERATIONS: "reached the iteration limit: the point may lie outside the "
            "maps or the solvable envelope; a closer initial guess or more iterations may help",
            NewtonStatus.NONFINITE: "hit a non-finite residual: an iterate left the physical domain "
            "(for example a pressure ratio below one)",
        }[self]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class NewtonResult:
    """x solution [-]; residual at x [-]; residual_norm its 2-norm [-]; iterations used;
    status a `NewtonStatus` code (0 converged); aux what a has_aux residual returned
    beside the residual at x (None otherwise); jacobian ∂fn/∂x at x, exact (what the
    implicit function theorem needs for the sensitivities of the solution)."""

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

    def norm(r):
        n = jnp.linalg.norm(r)
        return jnp.where(jnp.isfinite(n), n, jnp.inf)

    def newton_step(r, J):
        dx = jnp.linalg.solve(J, -r)
        dx = jnp.where(jnp.isfinite(dx), dx, 0.0)
        # min(1, max_step / max|dx|), with a finite tangent at dx = 0 (0 * inf would be nan)
        return dx * (max_step / jnp.maximum(jnp.max(jnp.abs(dx)), max_step))

    def not_done(s):
        _, r, _, _, _, _, _, k, _, started = s
        return ~started | ((jnp.max(jnp.abs(r)) >= tol) & (k < max_iter) & jnp.all(jnp.isfinite(r)))

    def trial(s):
        # One evaluation per pass, at x + alpha·dx: a point that lowers the residual norm
        # (or the last halving allowed, or the start) is accepted and sets the next Newton
        # step; otherwise the step is halved and tried again.
        x, r, aux, J, dx, alpha, r_norm, k, i, started = s
        x_try = x + alpha * dx
        r_try, aux_try, J_try = evaluate(x_try)
        n_try = norm(r_try)
        accept = (n_try < r_norm) | (i >= max_backtracks) | ~started
        pick = lambda new, old: jnp.where(accept, new, old)  # noqa: E731
        return (pick(x_try, x), pick(r_try, r), jax.tree_util.tree_map(pick, aux_try, aux), pick(J_try, J),
                pick(newton_step(r_try, J_try), dx), jnp.where(accept, 1.0, 0.5 * alpha), pick(n_try, r_norm),
                k + (accept & started).astype(k.dtype), jnp.where(accept, 0, i + 1), jnp.asarray(True))

    r_shape, aux_shape = jax.eval_shape(fn_aux, x0)
    zeros = lambda a: jnp.zeros(a.shape, a.dtype)  # noqa: E731
    start = (x0, zeros(r_shape), jax.tree_util.tree_map(zeros, aux_shape),
             jnp.zeros((r_shape.shape[0], x0.shape[0]), float), jnp.zeros_like(x0), jnp.asarray(1.0), jnp.asarray(jnp.inf),
             jnp.asarray(0), jnp.asarray(0), jnp.asarray(False))
    x, r, aux, J, *_, k, _, _ = jax.lax.while_loop(not_done, trial, start)
    converged = jnp.max(jnp.abs(r)) < tol
    finite = jnp.all(jnp.isfinite(r))
    status = jnp.where(converged, NewtonStatus.CONVERGED,
                       jnp.where(finite, NewtonStatus.MAX_ITERATIONS, NewtonStatus.NONFINITE))
    return NewtonResult(x=x, residual=r, residual_norm=jnp.linalg.norm(r), iterations=k, status=status, aux=aux,
                        jacobian=J)


def failed_points(status, residual_norm, tol):
    """Indices (flat) of the points of a solve, batched or not, that did not converge or
    whose residual norm is not below tol; eager, for error reporting at the API edge."""
    import numpy as np  # noqa: PLC0415

    status = np.atleast_1d(np.asarray(status))
    norms = np.atleast_1d(np.asarray(residual_norm))
    return np.flatnonzero((status != NewtonStatus.CONVERGED) | ~(norms < tol))


def first_failure(result: NewtonResult, tol):
    """The first failed point of a solve (batched or not) for an error message, or None:
    (flat index, its residual norm, the Newton status message, a " (k of n points
    failed)" suffix, empty for a single point)."""
    import numpy as np  # noqa: PLC0415

    bad = failed_points(result.status, result.residual_norm, tol)
    if bad.size == 0:
        return None
    status = np.atleast_1d(np.asarray(result.status))
    norms = np.atleast_1d(np.asarray(result.residual_norm))
    i = int(bad[0])
    suffix = f" ({bad.size} of {status.size} points failed)" if np.ndim(result.status) > 0 else ""
    return i, float(norms[i]), NewtonStatus(int(status[i])).message(), suffix
