"""AC power flow: Newton-Raphson in polar form on a bus admittance matrix (paper Eq. 2-3).

Everything here is in per unit on one system base (S_base, and V_base per voltage level);
this is the only per-unit module of the package. Angles are in radians.

    P_i = sum_j V_i V_j |Y_ij| cos(d_i - d_j - g_ij)        (Eq. 2)
    Q_i = sum_j V_i V_j |Y_ij| sin(d_i - d_j - g_ij)        (Eq. 3)

with Y_ij = |Y_ij| exp(j g_ij), P and Q the net injections (generation minus load).

Bus types are an integer array (MATPOWER codes: 1 PQ, 2 PV, 3 slack) and the unknowns are
always the full (d, V) of every bus, 2n of them: a slack bus contributes the trivial rows
d - d_spec and V - V_spec, a PV bus the row V - V_spec in place of its Q balance. The
Jacobian is then 2n x 2n for any mix of bus types, so one compiled solver serves every
case of a given size, and a batch may differ in bus types (vmap over a PV → PQ switch, a
lost generator) without recompiling. The trivial rows cost a little linear algebra and are
satisfied exactly by the first full Newton step.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import jax
import jax.numpy as jnp

from turboelectric.errors import ConvergenceError
from turboelectric.status import SolverStatus, residual_norm, solve_status

__all__ = ["Branches", "BusType", "PowerFlowProblem", "PowerFlowResult", "PowerFlowStatus", "build_ybus",
           "bus_injections", "check_converged", "flat_start", "make_branches", "power_flow_jacobian",
           "power_flow_residual", "solve_power_flow"]


class BusType(IntEnum):
    """MATPOWER bus type codes."""

    PQ = 1
    PV = 2
    SLACK = 3


# the name the power-flow callers and tests have always used for the shared codes
PowerFlowStatus = SolverStatus


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Branches:
    """Branch data in per unit, one entry per branch (MATPOWER's branch matrix, columns split).

    from_bus, to_bus  bus indices, 0-based (integer arrays)
    r, x              series resistance and reactance [pu]
    b                 total shunt susceptance (line charging, a transformer's magnetizing
                      susceptance), half at each end [pu]
    g                 total shunt conductance (line leakage, a transformer's iron loss), half
                      at each end [pu]; MATPOWER has no such column, pandapower has (BR_G)
    tap               off-nominal turns ratio on the from side [-]; 0 means 1 (a line), as in
                      MATPOWER
    shift             phase shift of the from-side ideal transformer [rad]
    status            1 in service, 0 out (may be fractional only as a continuation device) [-]
    """

    from_bus: jax.Array
    to_bus: jax.Array
    r: jax.Array
    x: jax.Array
    b: jax.Array
    g: jax.Array
    tap: jax.Array
    shift: jax.Array
    status: jax.Array


def make_branches(from_bus, to_bus, r, x, b=None, tap=None, shift=None, status=None, *,
                  g=None) -> Branches:
    """Branches from array-likes, filling lines' defaults: b 0, g 0, tap 1, shift 0 [rad],
    status 1. g is keyword-only so that MATPOWER's column order stays the positional one."""
    r = jnp.asarray(r, dtype=float)
    zeros, ones = jnp.zeros_like(r), jnp.ones_like(r)
    return Branches(
        from_bus=jnp.asarray(from_bus, dtype=jnp.int32), to_bus=jnp.asarray(to_bus, dtype=jnp.int32),
        r=r, x=jnp.asarray(x, dtype=float),
        b=zeros if b is None else jnp.asarray(b, dtype=float),
        g=zeros if g is None else jnp.asarray(g, dtype=float),
        tap=ones if tap is None else jnp.asarray(tap, dtype=float),
        shift=zeros if shift is None else jnp.asarray(shift, dtype=float),
        status=ones if status is None else jnp.asarray(status, dtype=float),
    )


def build_ybus(n_bus: int, branches: Branches, bus_shunts=None) -> jax.Array:
    """Bus admittance matrix [pu], complex (n_bus, n_bus).

    Each branch is a pi section (series y_s = 1/(r + jx), y_sh = (g + j b)/2 at each end)
    behind an ideal transformer of complex ratio t = tap·exp(j·shift) on the from side, which
    gives the two-port (MATPOWER's convention, with pandapower's shunt conductance):
        Y_ff = (y_s + y_sh) / |t|²   Y_ft = -y_s / conj(t)
        Y_tf = -y_s / t              Y_tt =  y_s + y_sh
    bus_shunts: complex shunt admittance G + jB at each bus [pu] (MATPOWER (Gs + j Bs)/baseMVA,
    i.e. the injection at V = 1 pu); None for none. n_bus must be static under jit.
    """
    tap = jnp.where(branches.tap == 0.0, 1.0, branches.tap)
    t = tap * jnp.exp(1j * branches.shift)
    y_s = branches.status / (branches.r + 1j * branches.x)
    y_end = y_s + 0.5 * (branches.g + 1j * branches.b) * branches.status
    f, k = branches.from_bus, branches.to_bus
    y = jnp.zeros((n_bus, n_bus), dtype=complex)
    y = y.at[f, f].add(y_end / (tap * tap))
    y = y.at[f, k].add(-y_s / jnp.conj(t))
    y = y.at[k, f].add(-y_s / t)
    y = y.at[k, k].add(y_end)
    if bus_shunts is not None:
        y = y + jnp.diag(jnp.asarray(bus_shunts, dtype=complex))
    return y


def _coupling(ybus, delta):
    # A_ij = G cos + B sin and C_ij = G sin - B cos of d_i - d_j, so that P = v·(A v) and
    # Q = v·(C v): Eq. 2-3 with |Y| cos g = G and |Y| sin g = B expanded, differentiable
    # with respect to Y where an entry is zero (no angle of a zero admittance is taken).
    g, b = jnp.real(ybus), jnp.imag(ybus)
    d = delta[:, None] - delta[None, :]
    c, s = jnp.cos(d), jnp.sin(d)
    return g * c + b * s, g * s - b * c


def bus_injections(ybus, v, delta):
    """Net injections (P, Q) [pu] at every bus from magnitudes v [pu] and angles delta [rad]
    (Eq. 2-3)."""
    a, c = _coupling(ybus, delta)
    return v * (a @ v), v * (c @ v)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PowerFlowProblem:
    """One power-flow case, per unit.

    ybus        bus admittance matrix, complex (n, n) [pu]
    bus_type    `BusType` codes, integer (n,)
    p_spec      specified net active injection, generation minus load [pu]; ignored at slack
    q_spec      specified net reactive injection [pu]; used at PQ buses only
    v_spec      voltage magnitude set point [pu]; used at slack and PV buses
    delta_spec  voltage angle set point [rad]; used at slack buses
    """

    ybus: jax.Array
    bus_type: jax.Array
    p_spec: jax.Array
    q_spec: jax.Array
    v_spec: jax.Array
    delta_spec: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PowerFlowResult:
    """v [pu] and delta [rad] at every bus; p, q the injections they give [pu] (slack P and PV
    Q included); mismatch_norm the largest absolute residual [pu] (power mismatch or set-point
    error); iterations used; status a `SolverStatus` code (0 converged). When not converged
    v, delta are the last accepted iterate (finite whenever the inputs are) and are no answer."""

    v: jax.Array
    delta: jax.Array
    p: jax.Array
    q: jax.Array
    mismatch_norm: jax.Array
    iterations: jax.Array
    status: jax.Array


def power_flow_residual(problem: PowerFlowProblem, v, delta):
    """The 2n residuals [pu]: first n the P rows (d - d_spec at slack buses), then n the Q rows
    (V - V_spec at slack and PV buses)."""
    p, q = bus_injections(problem.ybus, v, delta)
    slack = problem.bus_type == BusType.SLACK
    pq = problem.bus_type == BusType.PQ
    r_p = jnp.where(slack, delta - problem.delta_spec, p - problem.p_spec)
    r_q = jnp.where(pq, q - problem.q_spec, v - problem.v_spec)
    return jnp.concatenate([r_p, r_q])


def power_flow_jacobian(problem: PowerFlowProblem, v, delta):
    """d(`power_flow_residual`)/d(delta, v), (2n, 2n), in closed form.

    Forward-mode autodiff of the residual gives the same matrix but pushes 2n tangents
    through the n x n sums, O(n³) work and memory per Newton step; the closed form is O(n²).
    From P = v·(A v), Q = v·(C v) (see `_coupling`), with dA/dd_j = C and dC/dd_j = -A
    column j off the diagonal:
        dP/dd = diag(v) C diag(v) - diag(Q)    dP/dv = diag(v) A + diag(A v)
        dQ/dd = diag(P) - diag(v) A diag(v)    dQ/dv = diag(v) C + diag(C v)
    Set-point rows (slack angle, slack and PV magnitude) are rows of the identity.
    """
    n = v.shape[0]
    a, c = _coupling(problem.ybus, delta)
    av, cv = a @ v, c @ v
    p, q = v * av, v * cv
    vv = v[:, None] * v[None, :]
    eye = jnp.eye(n)
    j_p = jnp.concatenate([vv * c - jnp.diag(q), v[:, None] * a + jnp.diag(av)], axis=1)
    j_q = jnp.concatenate([jnp.diag(p) - vv * a, v[:, None] * c + jnp.diag(cv)], axis=1)
    slack = problem.bus_type == BusType.SLACK
    pq = problem.bus_type == BusType.PQ
    zeros = jnp.zeros((n, n))
    j_p = jnp.where(slack[:, None], jnp.concatenate([eye, zeros], axis=1), j_p)
    j_q = jnp.where(pq[:, None], j_q, jnp.concatenate([zeros, eye], axis=1))
    return jnp.concatenate([j_p, j_q], axis=0)


def flat_start(problem: PowerFlowProblem):
    """(v, delta): set points where given, 1 pu and the slack angle elsewhere."""
    slack = problem.bus_type == BusType.SLACK
    v = jnp.where(problem.bus_type == BusType.PQ, 1.0, problem.v_spec)
    # One angle for all non-slack buses; with several slacks their mean is as good as any.
    d_ref = jnp.sum(jnp.where(slack, problem.delta_spec, 0.0)) / jnp.maximum(jnp.sum(slack), 1)
    delta = jnp.where(slack, problem.delta_spec, d_ref)
    return v, delta


def solve_power_flow(problem: PowerFlowProblem, v0=None, delta0=None, *, tol=1e-10, max_iter=30,
                     max_step=0.5, max_backtracks=30) -> PowerFlowResult:
    """Newton-Raphson power flow with a backtracking line search; jit- and vmap-safe.

    v0, delta0      initial guess [pu], [rad]; None for `flat_start`
    tol             converged when every residual is below tol [pu]
    max_iter        iteration cap
    max_step        largest change of any V [pu] or angle [rad] in one step; longer Newton
                    steps are shortened to it, keeping a flat start away from far-off roots
    max_backtracks  step halvings tried before declaring the iteration STALLED
    A step is accepted when it lowers the 2-norm of the residual by the Armijo fraction 1e-4
    of the step length; none found means the Newton direction gives no descent, which happens
    where the Jacobian is singular at a nonzero mismatch (past the nose of the PV curve), so
    the solver stops there and says so instead of wandering for max_iter steps.
    """
    n = problem.bus_type.shape[0]
    vf, df = flat_start(problem)
    v0 = vf if v0 is None else jnp.asarray(v0, dtype=float)
    delta0 = df if delta0 is None else jnp.asarray(delta0, dtype=float)

    def fn(x):
        return power_flow_residual(problem, x[n:], x[:n])

    def jac(x):
        return power_flow_jacobian(problem, x[n:], x[:n])

    armijo = 1e-4

    def not_done(state):
        _, r, k, stop = state
        return (stop == 0) & (residual_norm(r) >= tol) & (k < max_iter)

    def iterate(state):
        x, r, k, _ = state
        dx = jnp.linalg.solve(jac(x), -r)
        finite_step = jnp.all(jnp.isfinite(dx))
        dx = jnp.where(finite_step, dx, 0.0)
        dx = dx * jnp.minimum(1.0, max_step / (jnp.max(jnp.abs(dx)) + 1e-300))
        # the 2-norm, not max |r|: see `residual_norm`
        n0 = residual_norm(r, ord=2)

        def insufficient(s):
            alpha, _, n_try, i = s
            return (n_try > (1.0 - armijo * alpha) * n0) & (i < max_backtracks)

        def halve(s):
            alpha, _, _, i = s
            alpha = 0.5 * alpha
            r_try = fn(x + alpha * dx)
            return alpha, r_try, residual_norm(r_try, ord=2), i + 1

        r_full = fn(x + dx)
        alpha, r_try, n_try, _ = jax.lax.while_loop(insufficient, halve,
                                                    (1.0, r_full, residual_norm(r_full, ord=2), 0))
        accepted = finite_step & (n_try <= (1.0 - armijo * alpha) * n0)
        stop = jnp.where(finite_step, jnp.where(accepted, 0, SolverStatus.STALLED), SolverStatus.NONFINITE)
        x = jnp.where(accepted, x + alpha * dx, x)
        r = jnp.where(accepted, r_try, r)
        return x, r, k + 1, stop

    x0 = jnp.concatenate([delta0, v0])
    state = (x0, fn(x0), jnp.asarray(0), jnp.asarray(0))
    x, r, k, stop = jax.lax.while_loop(not_done, iterate, state)
    delta, v = x[:n], x[n:]
    p, q = bus_injections(problem.ybus, v, delta)
    return PowerFlowResult(v=v, delta=delta, p=p, q=q, mismatch_norm=residual_norm(r), iterations=k,
                           status=solve_status(r, tol, stopped=stop))


def check_converged(result: PowerFlowResult) -> PowerFlowResult:
    """Raise ConvergenceError unless every lane of `result` converged (outside jit only)."""
    status = jnp.atleast_1d(result.status)
    bad = [int(s) for s in status if int(s) != SolverStatus.CONVERGED]
    if bad:
        worst = float(jnp.max(jnp.atleast_1d(result.mismatch_norm)))
        raise ConvergenceError(f"power flow failed in {len(bad)} of {status.size} cases: "
                               f"{SolverStatus(bad[0]).message()} (largest mismatch {worst:.3g} pu)")
    return result
