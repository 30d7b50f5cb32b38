"""How a solve ended: one status enumeration for every solver of the package (the steady
Newton, the transient's chord iterations, the AC power flow), the residual norm that
convergence is judged in, and the decision between the two.

A bottom-layer module: it imports nothing from turboelectric, so the power flow in the
electrical layer and the solvers above it share it.
"""

from __future__ import annotations

from enum import IntEnum

import jax.numpy as jnp

__all__ = ["SolverStatus", "residual_norm", "solve_status"]


class SolverStatus(IntEnum):
    """The outcome of a solve, an integer code under jit (0 converged); `message` says what
    went wrong and what to change."""

    CONVERGED = 0
    MAX_ITERATIONS = 1
    NONFINITE = 2
    STALLED = 3

    def message(self) -> str:
        return {
            SolverStatus.CONVERGED: "converged",
            SolverStatus.MAX_ITERATIONS: "reached the iteration limit without meeting the tolerance: the point "
            "may have no solution near the start (an engine point outside its maps, a network beyond its transfer "
            "limit); a closer initial guess or more iterations may help",
            SolverStatus.NONFINITE: "hit a non-finite residual or step: an iterate left the physical domain, an "
            "input is not finite, or the Jacobian is singular; check the inputs and start closer to the solution",
            SolverStatus.STALLED: "no step along the Newton direction lowers the residual: the Jacobian is "
            "(nearly) singular at a nonzero residual, typically a loading beyond the network's maximum transfer "
            "(no solution exists); lower the demand",
        }[self]


_NORMS = {jnp.inf: lambda r: jnp.max(jnp.abs(r)), 2: jnp.linalg.norm}


def residual_norm(r, ord=jnp.inf):  # noqa: A002  (numpy's name for it)
    """max |r| (ord=inf), the norm every convergence test here is judged in, or the 2-norm
    (ord=2), the merit function the line searches descend on (smooth, unlike max |r|, so a
    trial step's decrease does not hinge on which residual happens to be the largest).
    A non-finite residual gives inf, so that it fails `norm < tol` and never counts as a
    decrease. Only these two orders (another is a KeyError)."""
    n = _NORMS[ord](r)
    return jnp.where(jnp.isfinite(n), n, jnp.inf)


def solve_status(r, tol, stopped=None):
    """The `SolverStatus` of a solve that ended at residual r (traceable): CONVERGED when
    max |r| < tol; otherwise the code the solver stopped on by itself (`stopped`, 0 where
    it did not: STALLED, say), else MAX_ITERATIONS while r is finite and NONFINITE once not."""
    n = residual_norm(r)
    ended = jnp.where(jnp.isfinite(n), SolverStatus.MAX_ITERATIONS, SolverStatus.NONFINITE)
    if stopped is not None:
        ended = jnp.where(stopped != 0, stopped, ended)
    return jnp.where(n < tol, SolverStatus.CONVERGED, ended)
