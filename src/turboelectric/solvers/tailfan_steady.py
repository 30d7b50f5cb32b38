"""Steady state of the tail fan: its two flow residuals driven to zero at a given shaft speed
or corrected speed or, for a given shaft power, with the net shaft torque as a third residual.

Unknowns (scaled): the flow independents of `systems.tailfan` (Wc2/Wc2_des, R-line), then,
for a power target, the shaft speed as a fraction of its design value corrected to the
fan-face temperature.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.gas.station import T_STD
from turboelectric.solvers.newton import NewtonResult, first_failure, newton_solve
from turboelectric.systems.input_checks import finite_in
from turboelectric.systems.tailfan import (TailFanDesign, TailFanInputs, TailFanOutputs,
                                           check_tailfan_inputs, evaluate_tailfan, inlet_state)
from turboelectric.systems.tailfan_parameters import NC_TARGET_RANGE


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanSteady:
    """A solved tail-fan operating point: the Newton result (scaled unknowns), the inputs
    actually used (motor torques filled in, split evenly) and every output."""

    newton: NewtonResult
    inputs: TailFanInputs
    outputs: TailFanOutputs


class TailFanSolveError(RuntimeError):
    """A tail-fan operating point did not converge; the message names it and its residual."""


def _theta_ratio(design, Tt2):
    return jnp.sqrt(Tt2 / design.Tt2_des)


def _speed_guess(design, inputs, P_shaft):
    # Fan laws: corrected power ∝ Nc³ on the operating line; Pt2, Tt2 carry the flight
    # condition, so the guess stays close from sea-level static to cruise.
    _, Tt2, Pt2 = inlet_state(design, inputs)
    corrected = P_shaft / (design.P_des * (Pt2 / design.Pt2_des) * _theta_ratio(design, Tt2))
    return jnp.cbrt(jnp.maximum(corrected, 1e-6))


def _solve_point(design, inputs, target, x0, mode, tol, max_iter):
    _, Tt2, _ = inlet_state(design, inputs)
    theta = _theta_ratio(design, Tt2)
    if mode == "power":
        def speed(x):
            return x[2] * design.N_des * theta

        def residual(x):
            r, _, out = evaluate_tailfan(design, inputs, x[:2], speed(x))
            # net torque with the motors delivering `target` watts at this speed
            torque = (target - out.P_fan) / speed(x)
            return jnp.concatenate([r, jnp.atleast_1d(torque / design.torque_des)]), out.P_fan
    else:
        N = target if mode == "speed" else target / 100.0 * design.Nc_des * jnp.sqrt(Tt2 / T_STD)

        def speed(x):
            return N

        def residual(x):
            r, _, out = evaluate_tailfan(design, inputs, x, N)
            return r, out.P_fan

    res = newton_solve(residual, x0, tol=tol, max_iter=max_iter, has_aux=True)
    N = speed(res.x)
    # The motors' torques do not enter the flow residuals: the fan's power at the solution
    # sets them, and one evaluation with them in place gives the outputs.
    half = 0.5 * res.aux / N
    used = dataclasses.replace(inputs, tau_motor_1=half, tau_motor_2=half)
    _, _, out = evaluate_tailfan(design, used, res.x[:2], N)
    return TailFanSteady(newton=dataclasses.replace(res, aux=None), inputs=used, outputs=out)


def _initial_guess(design, inputs, target, mode):
    _, Tt2, _ = inlet_state(design, inputs)
    if mode == "power":
        ratio = _speed_guess(design, inputs, target)
    elif mode == "speed":
        ratio = target / (design.N_des * _theta_ratio(design, Tt2))
    else:
        ratio = target / 100.0
    # Corrected flow follows corrected speed on a fan's operating line.
    x = jnp.stack([ratio, design.Rline_des + 0.0 * ratio])
    return jnp.concatenate([x, jnp.atleast_1d(ratio)]) if mode == "power" else x


def _solve(design, inputs, target, x0, mode, tol, max_iter):
    if x0 is None:
        x0 = _initial_guess(design, inputs, target, mode)
    return _solve_point(design, inputs, target, x0, mode, tol, max_iter)


_solve_jit = jax.jit(_solve, static_argnums=(4, 6))


@partial(jax.jit, static_argnums=(4, 6))
def _solve_batch(design, inputs, target, x0, mode, tol, max_iter):
    return jax.vmap(lambda u, t, x: _solve(design, u, t, x, mode, tol, max_iter))(inputs, target, x0)


def solve_tailfan(design: TailFanDesign, inputs: TailFanInputs, N=None, P_shaft=None,
                  Nc_pct=None, x0=None, *, tol=1e-10, max_iter=60, check=True) -> TailFanSteady:
    """Steady state of the tail fan; give exactly one of

    N        shaft speed [rad/s]: the motors supply whatever power the fan then needs
    P_shaft  shaft power of both motors [W]: the speed is solved for
    Nc_pct   corrected fan speed [% of design]: as N, from the fan-face temperature

    The motor torques of `inputs` are ignored; the result carries the torques that hold the
    point, split evenly between the two motors (paper §III: nominal operation takes the
    power evenly from both strings). Batched when the inputs carry a leading axis. With
    check=True a point that does not converge raises TailFanSolveError.
    """
    given = {k: v for k, v in (("speed", N), ("power", P_shaft), ("corrected", Nc_pct)) if v is not None}
    if len(given) != 1:
        raise ValueError("solve_tailfan needs exactly one of N, P_shaft, Nc_pct; got "
                         + (", ".join({"speed": "N", "power": "P_shaft", "corrected": "Nc_pct"}[k]
                                      for k in given) or "none"))
    (mode, target), = given.items()
    check_tailfan_inputs(inputs, design, torques_given=False)
    _check_target(design, mode, target)
    batched = jnp.ndim(inputs.alt_m) > 0
    target = jnp.asarray(target, float)
    if batched:
        n = jnp.shape(inputs.alt_m)[0]
        inputs = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(jnp.asarray(v, float), (n,)), inputs)
        target = jnp.broadcast_to(target, (n,))
        if x0 is not None:
            x0 = jnp.broadcast_to(x0, (n,) + jnp.shape(x0)[-1:])
        res = _solve_batch(design, inputs, target, x0, mode, tol, max_iter)
    else:
        res = _solve_jit(design, inputs, target, x0, mode, tol, max_iter)
    if check:
        check_tailfan_converged(res)
    return res


def _check_target(design, mode, target):
    if mode == "speed":
        finite_in("tail-fan speed N", target, 1e-3 * float(design.N_des), float(design.N_max),
                   " rad/s", " (the fan speed limit)")
    elif mode == "power":
        finite_in("tail-fan shaft power P_shaft", target, 1.0, float(design.P_des) * (1.0 + 1e-12),
                   " W", " (both motors at their maximum power)")
    else:
        finite_in("tail-fan corrected speed target Nc_pct", target, *NC_TARGET_RANGE, " %")


def check_tailfan_converged(result: TailFanSteady, tol=1e-8) -> None:
    """Raise TailFanSolveError for the first point whose scaled residual is not below tol."""
    failure = first_failure(result.newton, tol)
    if failure is None:
        return
    i, norm, status, suffix = failure
    pick = lambda v: float(np.asarray(v).reshape(-1)[i])  # noqa: E731
    u = result.inputs
    raise TailFanSolveError(
        f"tail-fan steady state did not converge at alt {pick(u.alt_m):.0f} m, Mach "
        f"{pick(u.mach):.3f}, dT_isa {pick(u.dT_isa):+.1f} K, VAFN {pick(u.VAFN):.3f}: scaled "
        f"residual norm {norm:.3e} (limit {tol:.0e}); Newton {status}" + suffix)
