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
    status a `NewtonStatus` code (0 converged)."""

    x: jax.Array
    residual: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    status: jax.Array


def newton_solve(fn, x0, *, tol=1e-10, max_iter=60, max_step=0.25, max_backtracks=8) -> NewtonResult:
    """Solve fn(x) = 0 for a square, scaled system (unknowns and residuals of order one).

    tol       converged when max |fn(x)| < tol
    max_step  largest change of any unknown in one step; Newton steps are shortened to it
    max_backtracks  step halvings allowed when the residual norm grows or turns non-finite
    """
    x0 = jnp.asarray(x0, dtype=float)
    jac = jax.jacfwd(fn)

    def norm(r):
        n = jnp.linalg.norm(r)
        return jnp.where(jnp.isfinite(n), n, jnp.inf)

    def not_done(state):
        x, r, k = state
        return (jnp.max(jnp.abs(r)) >= tol) & (k < max_iter) & jnp.all(jnp.isfinite(r))

    def iterate(state):
        x, r, k = state
        dx = jnp.linalg.solve(jac(x), -r)
        dx = jnp.where(jnp.isfinite(dx), dx, 0.0)
        dx = dx * jnp.minimum(1.0, max_step / (jnp.max(jnp.abs(dx)) + 1e-300))
        r_norm = norm(r)

        def shorter(s):
            alpha, _, _, i = s
            alpha = 0.5 * alpha
            r_try = fn(x + alpha * dx)
            return alpha, r_try, norm(r_try), i + 1

        def worse(s):
            _, _, n_try, i = s
            return (n_try >= r_norm) & (i < max_backtracks)

        r_full = fn(x + dx)
        alpha, r_new, _, _ = jax.lax.while_loop(worse, shorter, (1.0, r_full, norm(r_full), 0))
        return x + alpha * dx, r_new, k + 1

    r0 = fn(x0)
    x, r, k = jax.lax.while_loop(not_done, iterate, (x0, r0, jnp.asarray(0)))
    converged = jnp.max(jnp.abs(r)) < tol
    finite = jnp.all(jnp.isfinite(r))
    status = jnp.where(converged, NewtonStatus.CONVERGED,
                       jnp.where(finite, NewtonStatus.MAX_ITERATIONS, NewtonStatus.NONFINITE))
    return NewtonResult(x=x, residual=r, residual_norm=jnp.linalg.norm(r), iterations=k, status=status)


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
