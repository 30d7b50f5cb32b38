"""Newton with a carried Jacobian (chord iterations, refreshed when contraction is poor).

A transient solves nearly the same algebraic system at every step: the Jacobian from the
previous step is a good one, and re-using it turns most steps into one or two residual
evaluations. The Jacobian is recomputed whenever an iteration fails to shrink the residual
by `refresh_ratio`, so accuracy never depends on a stale matrix — only the speed does.

The step limit, the loop's start, the norm and the status are `solvers.newton`'s and
`turboelectric.status`'s. The loop itself is not newton_solve's with a flag: Newton
evaluates value and Jacobian together at every trial point (one forward-mode call site,
backtracking on the 2-norm), chord evaluates the value alone and the Jacobian only on a
refresh (a cond), steps with a carried inverse and judges contraction on max |r|. One loop
for both would carry a Jacobian evaluation into every chord iteration of the transient or
change the floats of one of them.
"""

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.solvers.newton import blank_evaluation, limit_step, select
from turboelectric.status import SolverStatus, residual_norm, solve_status

__all__ = ["ChordResult", "block_jacobian", "chord_solve", "chord_solve_implicit"]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ChordResult:
    """x solution; aux what fn returned beside the residual at x; J_inv the inverse of the
    Jacobian used last (to carry to the next solve); jacobian_current whether it may be carried (False when the
    last iteration asked for a fresh one that was never computed); residual_norm the
    max-norm of the residual at x; iterations; jacobians evaluated; status a `SolverStatus`
    code (0 converged; `converged` is that as a flag)."""

    x: jax.Array
    aux: object
    J_inv: jax.Array
    jacobian_current: jax.Array
    residual_norm: jax.Array
    iterations: jax.Array
    jacobians: jax.Array
    status: jax.Array

    @property
    def converged(self) -> jax.Array:
        return self.status == SolverStatus.CONVERGED


def block_jacobian(f, x, blocks):
    """The Jacobian of f at x (square: residual i belongs to unknown i's block) where it is
    block-diagonal, `blocks` the sizes of its diagonal blocks in order, by one
    forward-mode pass per column of the largest block instead of one per unknown: the
    blocks' columns are seeded together (column j of every block in pass j), each block's
    rows read from its own columns' pass, and every entry off the blocks is zero. Exact
    only where no residual depends on another block's unknowns (the caller's structure)."""
    sizes = tuple(int(b) for b in blocks)
    seed_of = jnp.concatenate([jnp.arange(b) for b in sizes])
    block_of = jnp.concatenate([jnp.full(b, k) for k, b in enumerate(sizes)])
    seeds = (seed_of[None, :] == jnp.arange(max(sizes))[:, None]).astype(jnp.result_type(x))
    passes = jax.vmap(lambda t: jax.jvp(f, (x,), (t,))[1])(seeds)  # (passes, residuals)
    return jnp.where(block_of[:, None] == block_of[None, :], passes[seed_of, :].T, 0.0)


def chord_solve(fn, x0, J_inv0, *, need_jacobian=False, tol=1e-10, max_iter=30, refresh_ratio=0.25,
                max_step=0.25, batch_axis=None, jacobian_blocks=None) -> ChordResult:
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
    jacobian_blocks: the sizes of the diagonal blocks where the system's Jacobian is
    block-diagonal by construction (`block_jacobian`: a refresh then costs one forward
    pass per column of the largest block), or None (every column its own pass).
    """
    residual = lambda x: fn(x)[0]  # noqa: E731
    if jacobian_blocks is None:
        jac = jax.jacfwd(residual)
    else:
        jac = lambda x: block_jacobian(residual, x, jacobian_blocks)  # noqa: E731

    def not_done(s):
        x, r, aux, J_inv, need, k, nj, started = s
        return ~started | ((residual_norm(r) >= tol) & (k < max_iter))

    def iterate(s):
        # The first pass only evaluates the start (no step), so the residual has one call
        # site in the loop instead of a second one before it: one copy of the model fewer
        # in every compiled transient.
        x, r, aux, J_inv, need, k, nj, started = s
        refresh = need & started
        # The model's Jacobian has one call site, here: every refresh goes through it, so a
        # compiled transient holds one copy of the forward-mode program.
        if batch_axis is not None:
            # Only members still iterating vote: under vmap the body also runs for those
            # already solved (their carry is frozen), and one that solved without
            # iterating keeps the first solve's request for a Jacobian (a settled idle
            # lane beside a moving one) — its vote would buy every iteration of the
            # batch a Jacobian it never uses.
            refresh = jax.lax.psum((refresh & not_done(s)).astype(jnp.int32), batch_axis) > 0
        J_inv = jax.lax.cond(refresh, lambda: jnp.linalg.inv(jac(x)), lambda: J_inv)
        x_new = x + limit_step(jnp.where(started, -J_inv @ r, 0.0), max_step)
        r_new, aux_new = fn(x_new)
        n_new = residual_norm(r_new)
        good = (n_new <= refresh_ratio * residual_norm(r)) | (n_new < tol) | ~started
        # A stale Jacobian that stops contracting: undo the step, retry with a fresh one.
        # A fresh Jacobian that contracts slowly (far from the root): keep going, refreshed.
        retry = ~good & ~refresh
        x_next, r_next, aux_next = select(retry, (x, r, aux), (x_new, r_new, aux_new))
        return (x_next, r_next, aux_next, J_inv, jnp.where(started, ~good, need), k + started.astype(k.dtype),
                nj + refresh.astype(nj.dtype), jnp.asarray(True))

    x0 = jnp.asarray(x0, float)
    r0, aux0 = blank_evaluation(fn, x0)
    J_inv0 = jnp.zeros((x0.shape[0], r0.shape[0]), dtype=float) if J_inv0 is None else J_inv0
    x, r, aux, J_inv, need, k, nj, _ = jax.lax.while_loop(
        not_done, iterate, (x0, r0, aux0, J_inv0, jnp.asarray(need_jacobian), jnp.asarray(0), jnp.asarray(0),
                            jnp.asarray(False)))
    return ChordResult(x=x, aux=aux, J_inv=J_inv, jacobian_current=~need, residual_norm=residual_norm(r),
                       iterations=k, jacobians=nj, status=solve_status(r, tol))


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
                                             sol.status]).astype(float))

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
                       status=count(diag[4]))
