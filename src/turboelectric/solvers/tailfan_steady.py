"""Steady state of the tail fan: its two flow residuals driven to zero at a given shaft speed
or corrected speed or, for a given shaft power, with the net shaft torque as a third residual.

Unknowns (scaled): the flow independents of `systems.tailfan` (Wc2/Wc2_des, R-line), then
the shaft speed as a fraction of its design value corrected to the fan-face temperature.
A speed or corrected-speed target makes the third equation the speed itself (linear: the
first Newton step meets it), so the three targets are one system and one compiled
program, the kind of target a traced number: the controller design solves the fan by
speed (66 points), by power (660) and the schedules by power (726), and each was a
program of its own (4 to 7 s of compilation apiece). Batches are padded to whole
multiples of BATCH_BUCKET points for the same reason.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import ConvergenceError, InputError
from turboelectric.gas.station import T_STD
from turboelectric.solvers.batches import pad_last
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


class TailFanSolveError(ConvergenceError):
    """A tail-fan operating point did not converge; the message names it and its residual."""


def _theta_ratio(design, Tt2):
    return jnp.sqrt(Tt2 / design.Tt2_des)


def _speed_guess(design, inputs, P_shaft):
    # Fan laws: corrected power ∝ Nc³ on the operating line; Pt2, Tt2 carry the flight
    # condition, so the guess stays close from sea-level static to cruise.
    _, Tt2, Pt2 = inlet_state(design, inputs)
    corrected = P_shaft / (design.P_des * (Pt2 / design.Pt2_des) * _theta_ratio(design, Tt2))
    return jnp.cbrt(jnp.maximum(corrected, 1e-6))


_MODES = ("power", "speed", "corrected")
BATCH_BUCKET = 768  # points; a batch is padded up to a multiple of it (module notes)


def _target_ratio(design, Tt2, target, mode):
    """The speed ratio N/(N_des·θ) a speed (mode 1) or corrected-speed (mode 2) target
    means; any value for a power target (mode 0), whose third equation is the torque."""
    theta = _theta_ratio(design, Tt2)
    N = jnp.where(mode == 1, target, target / 100.0 * design.Nc_des * jnp.sqrt(Tt2 / T_STD))
    return N / (design.N_des * theta)


def _solve_point(design, inputs, target, x0, mode, tol, max_iter):
    _, Tt2, _ = inlet_state(design, inputs)
    theta = _theta_ratio(design, Tt2)
    power = mode == 0
    ratio = _target_ratio(design, Tt2, target, mode)

    def speed(x):
        return x[2] * design.N_des * theta

    def residual(x):
        r, _, out = evaluate_tailfan(design, inputs, x[:2], speed(x))
        # net torque with the motors delivering `target` watts at this speed
        torque = (target - out.P_fan) / speed(x)
        return jnp.concatenate([r, jnp.atleast_1d(jnp.where(power, torque / design.torque_des, x[2] - ratio))]), out.P_fan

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
    ratio = jnp.where(mode == 0, _speed_guess(design, inputs, target), _target_ratio(design, Tt2, target, mode))
    # Corrected flow follows corrected speed on a fan's operating line.
    return jnp.stack([ratio, design.Rline_des + 0.0 * ratio, ratio])


def _solve(design, inputs, target, x0, mode, tol, max_iter):
    # x0 all NaN: no start given (one program whether or not a caller gives one)
    x0 = jnp.where(jnp.isnan(x0), _initial_guess(design, inputs, target, mode), x0)
    return _solve_point(design, inputs, target, x0, mode, tol, max_iter)


_solve_jit = jax.jit(_solve, static_argnums=(6,))


@partial(jax.jit, static_argnums=(6,))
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
        raise InputError("solve_tailfan needs exactly one of N, P_shaft, Nc_pct; got "
                         + (", ".join({"speed": "N", "power": "P_shaft", "corrected": "Nc_pct"}[k]
                                      for k in given) or "none"))
    (mode, target), = given.items()
    check_tailfan_inputs(inputs, design, torques_given=False)
    _check_target(design, mode, target)
    code = np.asarray(_MODES.index(mode))
    tol = np.asarray(tol, float)
    # The batch is prepared in numpy: eager JAX operations here would each compile.
    inputs = jax.tree_util.tree_map(lambda v: np.asarray(v, float), inputs)
    target = np.asarray(target, float)
    x0 = np.full(3, np.nan) if x0 is None else np.asarray(x0, float)
    if np.ndim(inputs.alt_m) > 0:
        n = np.shape(inputs.alt_m)[0]
        padded = -(-n // BATCH_BUCKET) * BATCH_BUCKET
        # every leaf n long, then padded with copies of the last point (cut off again below)
        pad = lambda v, tail=(): pad_last(np.broadcast_to(v, (n,) + tail), padded)  # noqa: E731
        inputs = jax.tree_util.tree_map(pad, inputs)
        res = _solve_batch(design, inputs, pad(target), pad(x0, x0.shape[-1:]), code, tol, max_iter)
        res = jax.tree_util.tree_map(lambda v: np.asarray(v)[:n], res)
    else:
        res = _solve_jit(design, inputs, target, x0, code, tol, max_iter)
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
