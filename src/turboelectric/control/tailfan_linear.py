"""The tail fan as a linear plant for `solvers.linearize`: its model as a function of flat
state, speed and input vectors, with total motor torque in and TAILFAN_LINEAR_OUTPUTS out,
and the linearization of many steady points at once (`control.gain_design` builds the
tail fan's PWLM on it).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from turboelectric.solvers.linearize import linearize
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs, tailfan_plant

__all__ = ["TAILFAN_LINEAR_INPUTS", "TAILFAN_LINEAR_OUTPUTS", "tailfan_linear_fn"]

TAILFAN_LINEAR_INPUTS = ("tau_motors",)
TAILFAN_LINEAR_OUTPUTS = ("Nc_pct", "Fn", "P_motors", "SM_fan")


def tailfan_linear_fn(design: TailFanDesign, base: TailFanInputs):
    """fn(x, s, u) -> (r, ds, y) on flat vectors for solvers.linearize: u = (total motor
    torque [N·m],) split evenly between the motors, y = TAILFAN_LINEAR_OUTPUTS."""

    def fn(x, s, u):
        inputs = dataclasses.replace(base, tau_motor_1=0.5 * u[0], tau_motor_2=0.5 * u[0])
        r, ds, out = tailfan_plant(design, x, s, inputs)
        return r, ds, jnp.stack([getattr(out, k) for k in TAILFAN_LINEAR_OUTPUTS])

    return fn


def _linearize_tailfan_point(design, steady):
    u = steady.inputs
    return linearize(tailfan_linear_fn(design, u), steady.newton.x[:2], jnp.atleast_1d(steady.outputs.N),
                     jnp.atleast_1d(u.tau_motor_1 + u.tau_motor_2))


_linearize_tailfan = jax.jit(jax.vmap(_linearize_tailfan_point, in_axes=(None, 0)))
