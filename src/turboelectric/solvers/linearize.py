"""Linearization with the algebraic loop solved exactly (implicit function theorem), and the
piecewise linear model (PWLM) over the envelope.

For a plant F(x, s, u) = 0 (flow balance), ds/dt = G(x, s, u), y = H(x, s, u), around an
equilibrium the algebraic independents move as dx = -F_x⁻¹ (F_s ds + F_u du), so

    A = G_s − G_x F_x⁻¹ F_s      B = G_u − G_x F_x⁻¹ F_u
    C = H_s − H_x F_x⁻¹ F_s      D = H_u − H_x F_x⁻¹ F_u

with every partial derivative from one forward-mode Jacobian: no perturbation sizes.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.ode import rk4_step


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class LinearModel:
    """State-space model about an equilibrium: d(δs)/dt = A δs + B δu, δy = C δs + D δu.
    s_eq, u_eq, y_eq the equilibrium states, inputs and outputs; x_eq its algebraic solution."""

    A: jax.Array
    B: jax.Array
    C: jax.Array
    D: jax.Array
    s_eq: jax.Array
    u_eq: jax.Array
    y_eq: jax.Array
    x_eq: jax.Array


def linearize(fn, x, s, u) -> LinearModel:
    """Linearize fn(x, s, u) -> (r, ds_dt, y) (flat arrays) at a solved point (r ≈ 0)."""
    nx, ns = x.size, s.size

    def stacked(z):
        r, ds, y = fn(z[:nx], z[nx:nx + ns], z[nx + ns:])
        return jnp.concatenate([r, ds, y]), y

    # the outputs at the point ride along as the aux: one copy of the model in the program
    z = jnp.concatenate([x, s, u])
    J, y0 = jax.jacfwd(stacked, has_aux=True)(z)
    nr, nd = nx, ns
    Fx, Fs, Fu = J[:nr, :nx], J[:nr, nx:nx + ns], J[:nr, nx + ns:]
    Gx, Gs, Gu = J[nr:nr + nd, :nx], J[nr:nr + nd, nx:nx + ns], J[nr:nr + nd, nx + ns:]
    Hx, Hs, Hu = J[nr + nd:, :nx], J[nr + nd:, nx:nx + ns], J[nr + nd:, nx + ns:]
    Xs = -jnp.linalg.solve(Fx, Fs)
    Xu = -jnp.linalg.solve(Fx, Fu)
    return LinearModel(A=Gs + Gx @ Xs, B=Gu + Gx @ Xu, C=Hs + Hx @ Xs, D=Hu + Hx @ Xu,
                       s_eq=s, u_eq=u, y_eq=y0, x_eq=x)


def simulate_linear(model: LinearModel, du, dt: float, ds0=None):
    """RK4 response of the linear model to input deviations du (n steps, nu), held over each
    step; returns (δs, δy) at the n+1 step boundaries."""
    ds = jnp.zeros(model.A.shape[0]) if ds0 is None else ds0

    def f(x, u):
        return model.A @ x + model.B @ u

    def step(x, u):
        return rk4_step(lambda x, _: f(x, u), x, dt), (x, model.C @ x + model.D @ u)

    x_end, (X, Y) = jax.lax.scan(step, ds, du)
    return (jnp.concatenate([X, x_end[None]]),
            jnp.concatenate([Y, (model.C @ x_end + model.D @ du[-1])[None]]))
