"""Fixed-step transient of a plant whose states are spool speeds and whose flow balance is
algebraic: the T-MATS scheme.

A plant is a pure function `plant(params, x, s, u) -> (r, ds_dt, y)`: `x` the scaled
algebraic independents (R-lines, PRs, flows, bus voltages), `s` the states, `u` the inputs
of one step, `r` the algebraic residuals, `ds_dt` the state derivatives (paper Eq. 1) and `y`
any pytree of outputs. At every stage of the integrator the residuals are driven to zero
(chord Newton, warm-started, Jacobian carried from step to step), then the states advance.

Integrators: classical RK4 (default: fourth order at four algebraic solves per step, the
accuracy a 0.015 s step needs on a 0.3 s spool time constant) or forward Euler (one solve
per step, first order; for speed when the step is small against the dynamics).

Inputs are held constant over each step (zero-order hold, as a discrete controller does).
A step whose algebraic solve fails freezes the run there: the result says when and by how
much, and `check_transient` raises; no NaN is carried on.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import ConvergenceError, InputError
from turboelectric.solvers.chord import chord_solve, chord_solve_implicit


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TransientResult:
    """t [s] (n+1); states (n+1, ns); x algebraic independents (n+1, nx); outputs pytree with
    leading axis n+1 (None when not asked for); residual_norm of each recorded solve;
    iterations (Newton iterations, all stages) and jacobians evaluated per step; failed flag and fail_time [s] / fail_residual of the first
    failing step."""

    t: jax.Array
    states: jax.Array
    x: jax.Array
    outputs: object
    residual_norm: jax.Array
    iterations: jax.Array
    jacobians: jax.Array
    failed: jax.Array
    fail_time: jax.Array
    fail_residual: jax.Array


class TransientError(ConvergenceError):
    """The algebraic solve of a transient step did not converge."""


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StepCarry:
    """What one integrator step hands the next: states s, algebraic independents x (the
    warm start), dx the change of the start-of-step solution over the last step (the
    Euler step's predictor: the next start is guessed at x + dx), the carried inverse
    Jacobian and whether it must be refreshed, and whether the run has failed (its states
    are then frozen)."""

    s: jax.Array
    x: jax.Array
    dx: jax.Array
    J_inv: jax.Array
    need_jacobian: jax.Array
    failed: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StepRecord:
    """One step as recorded: the states and the solved independents at its start, the
    residual of that solve and the worst of all stages, whether the start solve and all
    stages converged, Newton iterations and Jacobians spent, and `measured`, what the
    caller's `measure(y)` picked from the outputs at the start of the step (a controller's
    sensors) or None."""

    s: jax.Array
    x: jax.Array
    residual_norm: jax.Array
    worst_residual: jax.Array
    start_converged: jax.Array
    converged: jax.Array
    iterations: jax.Array
    jacobians: jax.Array
    measured: object


def initial_carry(s0, x0) -> StepCarry:
    """Carry for the first step from states s0 and a guess x0 (the Jacobian is evaluated on
    the first step only if the guess does not already solve the flow balance)."""
    s0 = jnp.asarray(s0, float)
    x0 = jnp.asarray(x0, float)
    return StepCarry(s=s0, x=x0, dx=jnp.zeros_like(x0), J_inv=jnp.zeros((x0.shape[0], x0.shape[0])),
                     need_jacobian=jnp.asarray(True), failed=jnp.asarray(False))


def make_step(plant, params, dt: float, *, method: str = "rk4", tol: float = 1e-10, max_iter: int = 30,
              measure=None, refresh_ratio: float = 0.25, batch_axis=None, differentiable: bool = False,
              jacobian_blocks=None):
    """One fixed step of the T-MATS scheme as a function step(carry, u) -> (carry, record),
    to be driven by `lax.scan`: by `simulate` on a table of inputs, or by a closed loop
    whose controller computes u from the previous record's `measured`. Inputs are held
    over the step (zero-order hold). refresh_ratio: a chord iteration that shrinks the
    residual by less than this asks for a fresh Jacobian (see solvers.chord). The step
    length may be overridden per call (step(carry, u, dt=h), h traceable: a multi-rate
    profile). batch_axis: see solvers.chord (cases vmapped under that axis name).
    differentiable: each solve's root carries reverse-mode derivatives too
    (`solvers.chord.chord_solve_implicit`: one more plant evaluation per solve).
    jacobian_blocks: the diagonal blocks of the plant's flow-balance Jacobian where it is
    block-diagonal by construction (solvers.chord.block_jacobian), or None."""
    if method not in ("rk4", "euler"):
        raise InputError(f"integrator {method!r} is not one of 'rk4', 'euler'")

    def solve(u, s, x, J_inv, need):
        def fn(x):
            r, ds, y = plant(params, x, s, u)
            return r, (ds, None if measure is None else measure(y))

        # The measurement rides with the residual in every pass: what a controller reads
        # (speeds, Ps3, EGT) falls out of the flow balance for free, while a separate
        # evaluation at the root cost one more plant per step and one more copy of the
        # plant in every compiled closed loop.
        return (chord_solve_implicit if differentiable else chord_solve)(
            fn, x, J_inv, need_jacobian=need, tol=tol, max_iter=max_iter, refresh_ratio=refresh_ratio,
            batch_axis=batch_axis, jacobian_blocks=jacobian_blocks)

    # Butcher weights of the explicit stages. The stages run in one scan so the plant and
    # its Newton are compiled once, not once per stage; the first stage solves at the
    # step's start, where the record (and any measurement) is taken.
    if method == "euler":
        a_stage, b_stage = jnp.array([0.0]), jnp.array([1.0])
    else:
        a_stage, b_stage = jnp.array([0.0, 0.5, 0.5, 1.0]), jnp.array([1.0, 2.0, 2.0, 1.0]) / 6.0

    dt_default = dt

    def step(carry: StepCarry, u, dt=None):
        dt = dt_default if dt is None else dt
        s = carry.s

        def stage(c, ab):
            k_prev, acc, x, J_inv, need, ok, worst, n_jac, n_it = c
            a, b = ab
            sol = solve(u, s + a * dt * k_prev, x, J_inv, need)
            k, measured = sol.aux
            c = (k, acc + b * k, sol.x, sol.J_inv, ~sol.jacobian_current, ok & sol.converged,
                 jnp.maximum(worst, sol.residual_norm), n_jac + sol.jacobians, n_it + sol.iterations)
            return c, (sol.x, sol.residual_norm, sol.converged, measured)

        # Euler: the one solve is at the step's start, and the start solutions of
        # successive steps move smoothly, so the last change extrapolated is a better
        # guess than the last solution (one to two chord iterations fewer in a transient).
        # RK4's last stage already solves near the next start.
        x_guess = carry.x + carry.dx if method == "euler" else carry.x
        init = (jnp.zeros_like(s), jnp.zeros_like(s), x_guess, carry.J_inv, carry.need_jacobian,
                jnp.asarray(True), jnp.asarray(0.0), jnp.asarray(0), jnp.asarray(0))
        if method == "euler":
            # one stage: called directly, since a scan of length one is still a loop
            c, rec = stage(init, (a_stage[0], b_stage[0]))
            xs, rs, oks, ms = jax.tree_util.tree_map(lambda v: v[None], rec)
        else:
            c, (xs, rs, oks, ms) = jax.lax.scan(stage, init, (a_stage, b_stage))
        _, acc, x_n, J_n, need_n, ok, worst, n_jac, n_it = c
        s_n = s + dt * acc
        ok = ok & jnp.all(jnp.isfinite(s_n))
        # After a failure the states stay frozen; later steps are still evaluated (a scan
        # has a fixed length) but nothing they produce is kept.
        hold = carry.failed | ~ok
        new = StepCarry(s=jnp.where(hold, s, s_n), x=jnp.where(hold, carry.x, x_n),
                        dx=jnp.where(hold, 0.0, x_n - carry.x) if method == "euler" else carry.dx,
                        J_inv=jnp.where(hold, carry.J_inv, J_n), need_jacobian=need_n | hold,
                        failed=carry.failed | ~ok)
        record = StepRecord(s=s, x=xs[0], residual_norm=rs[0], worst_residual=worst, start_converged=oks[0],
                            converged=ok, iterations=n_it, jacobians=n_jac,
                            measured=jax.tree_util.tree_map(lambda v: v[0], ms))
        return new, record

    return step


def first_failure(records: StepRecord, n: int, dt: float):
    """(failed, fail_time [s], fail_residual) of a scan of n steps plus one padded step that
    only solves at the final state."""
    bad = jnp.concatenate([~records.converged[:n], ~records.start_converged[n:n + 1]])
    worst = jnp.concatenate([records.worst_residual[:n], records.residual_norm[n:n + 1]])
    k = jnp.argmax(bad)
    failed = jnp.any(bad)
    return failed, jnp.where(failed, dt * k, dt * n), jnp.where(failed, worst[k], records.residual_norm[n])


def simulate(plant, params, s0, x0, inputs, dt: float, *, method: str = "rk4", tol: float = 1e-10,
             max_iter: int = 30, outputs=True) -> TransientResult:
    """Integrate `plant` from states s0 (x0 a guess for the algebraic independents) over
    the input sequence `inputs` (a pytree whose leaves carry a leading time axis of n
    steps) with step dt [s]. Traceable: jit it with `method` and `outputs` static.

    outputs: True records the plant's whole output pytree at every instant, False none
    (states and independents only), a function y -> pytree records what it selects. The
    loop itself carries only states, independents and the Jacobian; the outputs are
    evaluated afterwards, all instants in one vectorised pass at the recorded (x, s, u),
    which are the converged points, so they are the same numbers at a fraction of the cost
    of stacking hundreds of output leaves inside the loop.
    """
    n = jax.tree_util.tree_leaves(inputs)[0].shape[0]
    step = make_step(plant, params, dt, method=method, tol=tol, max_iter=max_iter)
    # One extra step on the last input gives the solve at the final state from the same
    # compiled loop body (its state advance is discarded).
    padded = jax.tree_util.tree_map(lambda v: jnp.concatenate([v, v[-1:]], axis=0), inputs)
    _, rec = jax.lax.scan(step, initial_carry(s0, x0), padded)
    failed, fail_time, fail_residual = first_failure(rec, n, dt)
    if outputs is False:
        Y = None
    else:
        select = (lambda y: y) if outputs is True else outputs
        Y = jax.vmap(lambda x, s, u: select(plant(params, x, s, u)[2]))(rec.x, rec.s, padded)
    return TransientResult(
        t=dt * jnp.arange(n + 1), states=rec.s, x=rec.x, outputs=Y, residual_norm=rec.residual_norm,
        iterations=rec.iterations[:n], jacobians=rec.jacobians[:n], failed=failed, fail_time=fail_time,
        fail_residual=fail_residual)


def check_transient(result: TransientResult) -> None:
    """Raise TransientError naming the time and residual of the first failed step."""
    if bool(np.asarray(result.failed)):
        raise TransientError(
            f"transient stopped at t = {float(result.fail_time):.3f} s: the algebraic flow balance did not "
            f"converge (residual {float(result.fail_residual):.3e}); the operating point may have left the "
            "maps (check the inputs near that time) or the step may be too large")
