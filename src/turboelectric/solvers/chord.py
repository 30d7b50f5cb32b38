"""Newton with a carried Jacobian (chord iterations, refreshed when contraction is poor).

A transient solves nearly the same algebraic system at every step: the Jacobian from the
previous step is a good one, and re-using it turns most steps into one or two residual
evaluations. The Jacobian is recomputed whenever an iteration fails to shrink the residual
by `refresh_ratio`, so accuracy never depends on a stale matrix — only the speed does.
"""

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ChordResult:
    """x solution; aux what fn returned beside the residual at x; J_inv the inverse of the
    Jacobian used last (to carry to the next solve); jacobian_current whether it may be carried (False when the
    last iteration asked for a fresh one that was never computed); residual_norm the
    max-norm of the residual at x; iterations; jacobians evaluated; converged flag."""

    x: jax.Array
    aux: object
    J_inv: jax.Array
    jacobian_current: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    jacobians: jax.Array
    converged: jax.Array


def chord_solve(fn, x0, J_inv0, *, need_jacobian=False, tol=1e-10, max_iter=30, refresh_ratio=0.25,
                max_step=0.25, batch_axis=None) -> ChordResult:
    """Solve r(x) = 0 from x0 using the inverse Jacobian J_inv0 until it stops contracting,
    then fresh Jacobians.

    fn(x) -> (r, aux): aux (any pytree) is returned for the solution, so a caller that
    needs more than the residual at the root does not evaluate its model again.
    The inverse is carried, not the matrix: a chord iteration is then one matrix-vector
    product instead of a factorisation, which costs more than the residual evaluation of a
    small system. The scaled systems here are well conditioned, and an inexact step only
    costs an iteration, never accuracy: convergence is judged on the residual.
    need_jacobian (traceable bool): J_inv0 is not usable (first solve of a run); the first
    iteration evaluates one. A start that already satisfies `tol` evaluates none.
    batch_axis: the vmap axis name when many systems are solved side by side (a batch of
    cases in one scan). Under vmap a cond on a batched flag becomes a select that runs
    both branches, so every iteration would pay for a Jacobian; with the axis named, the
    flag is reduced over the batch first and one refresh serves every member whenever any
    of them needs it.
    """
    jac = jax.jacfwd(lambda x: fn(x)[0])

    def norm(r):
        n = jnp.max(jnp.abs(r))
        return jnp.where(jnp.isfinite(n), n, jnp.inf)

    def not_done(s):
        x, r, aux, J_inv, need, k, nj, started = s
        return ~started | ((norm(r) >= tol) & (k < max_iter))

    def iterate(s):
        # The first pass only evaluates the start (no step), so the residual has one call
        # site in the loop instead of a second one before it: one copy of the model fewer
        # in every compiled transient.
        x, r, aux, J_inv, need, k, nj, started = s
        refresh = need & started
        # The model's Jacobian has one call site, here: every refresh goes through it, so a
        # compiled transient holds one copy of the forward-mode program.
        if batch_axis is not None:
            refresh = jax.lax.psum(refresh.astype(jnp.int32), batch_axis) > 0
        J_inv = jax.lax.cond(refresh, lambda: jnp.linalg.inv(jac(x)), lambda: J_inv)
        dx = jnp.where(started, -J_inv @ r, 0.0)
        dx = jnp.where(jnp.isfinite(dx), dx, 0.0)
        # the same numbers as min(1, max_step / max|dx|), with a finite tangent at dx = 0
        # (forward-mode derivatives through the loop: 0 * inf would be nan)
        dx = dx * (max_step / jnp.maximum(jnp.max(jnp.abs(dx)), max_step))
        x_new = x + dx
        r_new, aux_new = fn(x_new)
        good = (norm(r_new) <= refresh_ratio * norm(r)) | (norm(r_new) < tol) | ~started
        # A stale Jacobian that stops contracting: undo the step, retry with a fresh one.
        # A fresh Jacobian that contracts slowly (far from the root): keep going, refreshed.
        retry = ~good & ~refresh
        x_next = jnp.where(retry, x, x_new)
        r_next = jnp.where(retry, r, r_new)
        aux_next = jax.tree_util.tree_map(lambda a, b: jnp.where(retry, a, b), aux, aux_new)
        return (x_next, r_next, aux_next, J_inv, jnp.where(started, ~good, need), k + started.astype(k.dtype),
                nj + refresh.astype(nj.dtype), jnp.asarray(True))

    x0 = jnp.asarray(x0, float)
    zeros = lambda a: jnp.zeros(a.shape, a.dtype)  # noqa: E731
    r_shape, aux_shape = jax.eval_shape(fn, x0)
    aux0 = jax.tree_util.tree_map(zeros, aux_shape)
    J_inv0 = jnp.zeros((x0.shape[0], r_shape.shape[0]), dtype=float) if J_inv0 is None else J_inv0
    x, r, aux, J_inv, need, k, nj, _ = jax.lax.while_loop(
        not_done, iterate, (x0, zeros(r_shape), aux0, J_inv0, jnp.asarray(need_jacobian), jnp.asarray(0),
                            jnp.asarray(0), jnp.asarray(False)))
    n = norm(r)
    return ChordResult(x=x, aux=aux, J_inv=J_inv, jacobian_current=~need, residual_norm=n, iterations=k, jacobians=nj,
                       converged=n < tol)


def chord_solve_implicit(fn, x0, J_inv0, **kwargs) -> ChordResult:
    """`chord_solve` whose solution carries derivatives in both modes (jax.grad too): the
    iterations run as they do there, and the derivative of the root with respect to
    everything `fn` closes over comes from the implicit function theorem, dx/dp =
    −(∂r/∂x)⁻¹ ∂r/∂p (`lax.custom_root`), never from the iterations themselves (a
    while_loop, which reverse mode cannot differentiate). `aux` is evaluated once more at
    the root, so that it carries the same derivatives. kwargs: those of `chord_solve`."""
    def solve(residual, guess):
        sol = chord_solve(lambda z: (residual(z), None), guess, J_inv0, **kwargs)
        # the diagnostics as floats: custom_root gives its aux (zero) tangents, which a
        # bool or an int cannot carry
        return sol.x, (sol.J_inv, jnp.stack([sol.jacobian_current, sol.residual_norm, sol.iterations, sol.jacobians,
                                             sol.converged]).astype(float))

    def tangent_solve(linear, y):
        # the systems are small (tens of unknowns): the linearised residual as a matrix
        return jnp.linalg.solve(jax.jacfwd(linear)(y), y)

    x, (J_inv, diag) = jax.lax.custom_root(lambda z: fn(z)[0], jnp.asarray(x0, float), solve, tangent_solve,
                                           has_aux=True)
    diag = jax.lax.stop_gradient(diag)
    _, aux = fn(x)
    count = lambda v: jnp.round(v).astype(jnp.int32)  # noqa: E731
    return ChordResult(x=x, aux=aux, J_inv=jax.lax.stop_gradient(J_inv), jacobian_current=diag[0] > 0.5,
                       residual_norm=diag[1], iterations=count(diag[2]), jacobians=count(diag[3]),
                       converged=diag[4] > 0.5)
