"""The whole controller of the STARC-ABL system designed from its plant, in order:

1. schedules (VBV, VAFN, extraction, tail-fan power and speed) on the 726-point envelope
   of the new engine, with the bleed the end-of-life engine needs — `control.schedules`;
2. the PWLM of that scheduled envelope — `solvers.pwlm`;
3. the GTF set-point gains at every point from the PWLM, and the tail fan's from its own
   linearizations — `control.gain_design`;
4. the limits, from the same envelope — `control.limits` — and the acceleration schedule
   from the HPC stall-margin budget of the new and the end-of-life engine —
   `control.accel_design`;
5. the power management (PLA → commands, the altitude idle where the envelope's lowest
   setting is not operable) — `control.power_management`.

Nothing is typed in: change the plant and everything follows.
"""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp

from turboelectric.control.accel_design import design_accel_schedule
from turboelectric.control.closed_loop import ControllerDesign
from turboelectric.control.gain_design import build_tailfan_plant, design_gains, design_tailfan_gains, fadec_table
from turboelectric.control.limits import gtf_limits, tailfan_limits
from turboelectric.control.power_management import build_power_management, operable_idle
from turboelectric.control.schedules import schedules_from_steady, solve_schedule_points
from turboelectric.solvers.pwlm import build_pwlm
from turboelectric.systems.starc_abl import STARCDesign


def with_limits(ctrl: ControllerDesign, limits) -> ControllerDesign:
    """The same controller with other GTF limits (one GTFLimits for both engines)."""
    pair = jax.tree_util.tree_map(lambda v: jnp.stack([jnp.asarray(v, float)] * 2), limits)
    return dataclasses.replace(ctrl, gtf_limits=pair)


def design_controller(system: STARCDesign, *, vbv_idle_opening: float | None = None, egt_raise: float = 0.0,
                      progress=None) -> ControllerDesign:
    """Design everything (module notes) for the system's healths, at its limits' margins and
    with its design options (`STARCDesign.health`, `.limits`, `.design_options`);
    vbv_idle_opening, when given, replaces the system's. egt_raise raises the EGT limit by
    that fraction (the paper's 5 % after the end-of-life takeoff); progress(str) is told
    each stage."""
    say = progress or (lambda s: None)
    options = system.design_options
    vbv_idle_opening = options.vbv_idle_opening if vbv_idle_opening is None else vbv_idle_opening
    new, eol = system.health.new, system.health.eol
    say("schedules on the envelope")
    # the schedules' extraction follows the system's own strings (and, through the design,
    # its own design extraction), so a system from a user's file is scheduled as itself
    # The VBV must hold the LPC stall-margin floor over the engine's whole life: the
    # end-of-life engine, whose LPC runs closer to stall, sets the bleed; the new engine's
    # schedules are then built on that bleed.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its flagged points are reported by the new-engine build
        worn = solve_schedule_points(system.gtf, system.tailfan, eol, vbv_idle_opening,
                                     string=system.string)
    steady = solve_schedule_points(system.gtf, system.tailfan, new, vbv_idle_opening, VBV_at_least=worn.VBV,
                                   string=system.string)
    sched = schedules_from_steady(steady)
    say("piecewise linear model")
    pwlm = build_pwlm(system.gtf, new, envelope=steady.gtf)
    say("GTF gains at 726 points")
    gains = design_gains(pwlm)
    say("tail-fan gains")
    tf_gains = design_tailfan_gains(build_tailfan_plant(system.tailfan))
    limits = gtf_limits(steady.gtf, system.limits, egt_raise=egt_raise)
    say("acceleration schedule from the stall-margin budget")
    accel = design_accel_schedule(system, (steady, worn), pwlm, SM_floor_pct=options.SM_floor_pct)
    pm = build_power_management(sched, gtf_nfc_floor_pct=operable_idle(sched, (worn, steady), limits.EGT_max))
    pair = jax.tree_util.tree_map(lambda v: jnp.stack([v, v]), limits)
    return strongly_typed(ControllerDesign(
        pwlm=pwlm, gtf_gains=gains, fadec_table=fadec_table(pwlm, gains), tailfan_gains=tf_gains, schedules=sched,
        power=pm, gtf_limits=pair, tailfan_limits=tailfan_limits(system.tailfan, sched, 2.0 * float(system.string.motor.P_rated_W)),
        accel=accel))


def strongly_typed(ctrl: ControllerDesign) -> ControllerDesign:
    """The controller with every weakly typed JAX leaf (one made from a Python float) as a
    strongly typed array of its dtype: the values are the same, but a compiled program's
    signature holds each argument's weak type, so a controller changed by `with_limits` or
    `control.tuning.tuned` (strong leaves) would otherwise compile the closed loop again."""
    return jax.tree_util.tree_map(
        lambda v: jnp.asarray(v, dtype=v.dtype) if getattr(v, "weak_type", False) else v, ctrl)
