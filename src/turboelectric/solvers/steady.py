"""Steady state of one GTF: the flow residuals and both spool torque balances driven to zero.

Unknowns (scaled): the seven flow independents of `systems.gtf`, then N_L and N_H as
fractions of their design value corrected to the fan-face temperature (so a design-point
guess stays close anywhere in the envelope), then, when a corrected-fan-speed target is
given, the corrected fuel flow Wf/(δ2·√θ2) as a fraction of its design value.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import ConvergenceError, LimitError
from turboelectric.solvers.kept import kept
from turboelectric.solvers.newton import NewtonResult, first_failure, newton_solve
from turboelectric.systems.gtf import (FLOW_INDEPENDENTS, FLOW_RESIDUALS, GTFDesign, GTFInputs,
                                       GTFOutputs, check_gtf_inputs, evaluate, inlet_state)
from turboelectric.systems.gtf_design import design_guess
from turboelectric.units import FT

UNKNOWNS = FLOW_INDEPENDENTS + ("N_L", "N_H")
_N_L, _N_H = UNKNOWNS.index("N_L"), UNKNOWNS.index("N_H")
RESIDUALS = FLOW_RESIDUALS + ("LP_torque", "HP_torque")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SteadyResult:
    """A solved operating point: the Newton result (scaled unknowns), the inputs actually
    used (Wf filled in when a speed target was solved for) and every output."""

    newton: NewtonResult
    inputs: GTFInputs
    outputs: GTFOutputs


def _physical(design: GTFDesign, inputs: GTFInputs, x, nfc_target):
    _, Tt2, Pt2 = inlet_state(design, inputs)
    theta = jnp.sqrt(Tt2 / design.Tt2_des)
    N_L = x[_N_L] * design.N_L_des * theta
    N_H = x[_N_H] * design.N_H_des * theta
    if nfc_target is not None:
        # a speed target adds Wf after the named unknowns
        Wf = x[len(UNKNOWNS)] * design.Wf_des * (Pt2 / design.Pt2_des) * theta
        inputs = dataclasses.replace(inputs, Wf=Wf)
    return inputs, x[:len(FLOW_INDEPENDENTS)], N_L, N_H


def _residual(design, inputs, x, nfc_target):
    inputs, x_flow, N_L, N_H = _physical(design, inputs, x, nfc_target)
    r_flow, torques, out = evaluate(design, inputs, x_flow, N_L, N_H)
    r = [r_flow, jnp.stack([torques[0] / design.torque_L_des, torques[1] / design.torque_H_des])]
    if nfc_target is not None:
        r.append(jnp.atleast_1d((out.Nfc_pct - nfc_target) / 100.0))
    return jnp.concatenate(r), (inputs, out)


def initial_guess(design: GTFDesign, with_fuel: bool) -> jax.Array:
    """Design-point guess for the scaled unknowns."""
    x = design_guess(design)
    return jnp.concatenate([x, jnp.ones(1)]) if with_fuel else x


def solve_point(design: GTFDesign, inputs: GTFInputs, nfc_target=None, x0=None, *,
                tol=1e-10, max_iter=80) -> SteadyResult:
    """Solve one operating point (traceable: jit/vmap it, or use `solve_steady`).

    nfc_target  corrected fan speed in % of design: when given, fuel flow is solved for and
                `inputs.Wf` is ignored.
    """
    if x0 is None:
        x0 = initial_guess(design, nfc_target is not None)
    res = newton_solve(lambda x: _residual(design, inputs, x, nfc_target), x0, tol=tol, max_iter=max_iter,
                       has_aux=True)
    used, out = res.aux
    return SteadyResult(newton=dataclasses.replace(res, aux=None), inputs=used, outputs=out)


_solve_fuel = jax.jit(lambda d, i, x0: solve_point(d, i, None, x0))
_solve_nfc = kept(jax.jit(lambda d, i, n, x0: solve_point(d, i, n, x0)))
_solve_fuel_batch = jax.jit(jax.vmap(lambda d, i, x0: solve_point(d, i, None, x0), in_axes=(None, 0, 0)))
_solve_nfc_batch = jax.jit(jax.vmap(lambda d, i, n, x0: solve_point(d, i, n, x0), in_axes=(None, 0, 0, 0)))


def solve_steady(design: GTFDesign, inputs: GTFInputs, nfc_target=None, x0=None, *,
                 check: bool = True) -> SteadyResult:
    """Solve one or many operating points (batched when the inputs carry a leading axis).

    With check=True a point that does not converge raises `SteadyStateError`, naming the
    point and its residual; with check=False the caller inspects `result.newton.status`.
    """
    with_fuel = nfc_target is not None
    check_gtf_inputs(inputs, fuel_given=not with_fuel)
    if with_fuel:
        check_nfc_target(nfc_target)
    batched = jnp.ndim(inputs.alt_m) > 0
    if x0 is None:
        x0 = initial_guess(design, with_fuel)
        if batched:
            x0 = jnp.broadcast_to(x0, (jnp.shape(inputs.alt_m)[0],) + x0.shape)
    if batched:
        inputs = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, jnp.shape(inputs.alt_m)), inputs)
    # strong float64 leaves: a weakly typed Python float would make a program of its own
    inputs = jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), inputs)
    x0 = jnp.asarray(x0, float)
    if with_fuel:
        nfc = jnp.asarray(nfc_target, float)
        res = (_solve_nfc_batch if batched else _solve_nfc)(design, inputs, nfc, x0)
    else:
        res = (_solve_fuel_batch if batched else _solve_fuel)(design, inputs, x0)
    if check:
        check_converged(res)
    return res


NFC_TARGET_RANGE = (40.0, 110.0)  # corrected fan speed targets the maps cover [% of design]


def check_nfc_target(nfc_target) -> None:
    """Reject corrected-fan-speed targets outside NFC_TARGET_RANGE, naming the value."""
    v = np.atleast_1d(np.asarray(nfc_target, float))
    lo, hi = NFC_TARGET_RANGE
    bad = ~np.isfinite(v) | (v < lo) | (v > hi)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise LimitError(f"corrected fan speed target{'' if v.size == 1 else f'[{i}]'} = {v[i]:g} % "
                         f"is outside {lo:g}..{hi:g} % of design")


class SteadyStateError(ConvergenceError):
    """An operating point did not converge; the message names it and its residual."""


def describe_point(inputs: GTFInputs, i=None) -> str:
    pick = (lambda v: np.asarray(v).reshape(-1)[i]) if i is not None else (lambda v: np.asarray(v).item())
    ft = pick(inputs.alt_m) / FT
    return (f"alt {pick(inputs.alt_m):.0f} m ({ft:.0f} ft), Mach {pick(inputs.mach):.3f}, "
            f"dT_isa {pick(inputs.dT_isa):+.1f} K, Wf {pick(inputs.Wf):.4f} kg/s")


def check_converged(result: SteadyResult, tol=1e-8) -> None:
    """Raise SteadyStateError for the first point whose scaled residual norm is not below tol."""
    failure = first_failure(result.newton, tol)
    if failure is None:
        return
    i, norm, status, suffix = failure
    batched = np.ndim(result.newton.status) > 0
    r = np.asarray(result.newton.residual).reshape(-1, np.shape(result.newton.residual)[-1])[i]
    names = RESIDUALS + ("Nfc_target",)
    worst = int(np.nanargmax(np.abs(np.where(np.isfinite(r), r, np.inf))))
    where = f"point {i} ({describe_point(result.inputs, i)})" if batched else f"the point ({describe_point(result.inputs)})"
    raise SteadyStateError(
        f"steady state did not converge at {where}: scaled residual norm {norm:.3e} "
        f"(limit {tol:.0e}) after {int(np.atleast_1d(np.asarray(result.newton.iterations))[i])} iterations, "
        f"largest residual {names[worst]} = {r[worst]:.3e}; Newton {status}" + suffix)
