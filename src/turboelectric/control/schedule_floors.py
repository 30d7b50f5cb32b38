"""The root finders that move the schedule points' actuators onto their limits, every point
of the 726-point envelope grid at once (steps 1a, 1b and 2 of the procedure in
`control.schedule_points`): the stall-margin floors by `raise_to_floor` (the VBV to the
LPC's, the GTF's bypass nozzle and the tail fan's nozzle to the fans'), and the T4 ceiling
on the extraction by regula falsi.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from turboelectric.control.schedule_rules import scheduled_tailfan_VAFN
from turboelectric.errors import ConvergenceError
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.newton import failed_points
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.operating import baseline_VAFN
from turboelectric.systems.parameters import VAFN_RANGE, VBV_MAX
from turboelectric.systems.tailfan import TailFanInputs
from turboelectric.systems.tailfan_parameters import VAFN_RANGE as TAILFAN_VAFN_RANGE

__all__ = [
    "T4_CEILING_TOL_K",
    "SM_LPC_FLOOR_TOL_PCT",
    "SM_FAN_FLOOR_TOL_PCT",
    "raise_to_floor",
]

T4_CEILING_TOL_K = 0.5  # how close the ceiling iterations bring T4 to T4_max_K [K]
_T4_CEILING_ITERATIONS = 30
SM_LPC_FLOOR_TOL_PCT = 0.05  # the floor iterations leave SM_LPC in floor..floor + this [% points]
_SM_FLOOR_ITERATIONS = 20
SM_FAN_FLOOR_TOL_PCT = 0.05
# First steps of the nozzle floors' iterations: about dSM_fan/dVAFN at sea-level static
# idle, where the nozzles open most.
_SM_FAN_PER_VAFN_GUESS = 22.0  # [% per unit area ratio]
# First step of the floor iterations, before a secant exists: about the slope dSM_LPC/dVBV
# at high power, where most raised points are; elsewhere the slope is smaller (≈ 40 at
# idle), so the step falls short and the secant takes over from below.
_SM_LPC_PER_VBV_GUESS = 250.0  # [% per unit bleed fraction]
_CONVERGED_TOL = 1e-8  # the scaled residual norm `check_converged` accepts


def _unconverged(newton, shape):
    # the mask of a batched solve's points that did not converge (check=False solves)
    failed = np.zeros(shape, bool)
    failed[failed_points(newton.status, newton.residual_norm, _CONVERGED_TOL)] = True
    return failed


def _raise_VBV_to_SM_floor(design, health, VBV_rule, demand, floor_pct, guess=None, VAFN=None):
    # Returns the scheduled VBV, the mask of the points that stay below the floor even at
    # VBV_MAX and their SM_LPC there [%]. guess: a first trial VBV (a previous pass's
    # answer) in place of the first step on the guessed slope.
    # SM_LPC rises monotonically with VBV at a fixed Nfc (bleed behind the LPC lowers its
    # operating line), so each point has one root in VBV_rule..VBV_MAX or none.
    # check=False: a trial bleed far above the need at high power can stop a Newton solve
    # (and, through the walk's warm starts, the points below it); such a trial is retried
    # halfway back to the last good one.
    target = floor_pct + 0.5 * SM_LPC_FLOOR_TOL_PCT

    def evaluate(v):
        env = solve_envelope(design, health, VBV=v, P_LP_ext=demand, VAFN=VAFN, check=False)
        failed = _unconverged(env.newton, v.shape)
        return np.asarray(env.outputs.SM_LPC) - target, failed

    VBV_rule = np.asarray(VBV_rule, float)
    first = evaluate(VBV_rule)
    if first[1].any():  # the rule itself must solve: the checked solve says where it does not
        solve_envelope(design, health, VBV=VBV_rule, P_LP_ext=demand, VAFN=VAFN)
    VBV, unmet, f_unmet = raise_to_floor(evaluate, VBV_rule, VBV_MAX, SM_LPC_FLOOR_TOL_PCT, _SM_LPC_PER_VBV_GUESS,
                                         guess=guess, first=first, what="LPC stall-margin floor (VBV)")
    return VBV, unmet, f_unmet + target


def _open_VAFN_to_fan_floor(design, health, VBV, demand, floor_pct):
    # The GTF's bypass nozzle opened where the fan's steady stall margin is below the floor
    # (a larger nozzle lowers the fan's operating line at a fixed Nfc); returns (VAFN,
    # unmet mask, SM_fan there at the range's top [%]).
    target = floor_pct + 0.5 * SM_FAN_FLOOR_TOL_PCT

    def evaluate(v):
        env = solve_envelope(design, health, VBV=VBV, P_LP_ext=demand, VAFN=v, check=False)
        failed = _unconverged(env.newton, v.shape)
        return np.asarray(env.outputs.SM_fan) - target, failed

    rule = np.asarray(baseline_VAFN(jnp.asarray(envelope_points()["mach"])), float)
    VAFN, unmet, f = raise_to_floor(evaluate, rule, VAFN_RANGE[1], SM_FAN_FLOOR_TOL_PCT, _SM_FAN_PER_VAFN_GUESS,
                                    what="fan stall-margin floor (VAFN)")
    return VAFN, unmet, f + target


def _open_tailfan_VAFN_to_floor(design_tailfan, alt, mach, P_tail, floor_pct):
    # The same for the tail fan's nozzle, at the shaft power the strings give it.
    target = floor_pct + 0.5 * SM_FAN_FLOOR_TOL_PCT

    def evaluate(v):
        tf = solve_tailfan(design_tailfan, TailFanInputs(alt_m=alt, mach=mach, VAFN=v), P_shaft=P_tail, check=False)
        failed = _unconverged(tf.newton, v.shape)
        return np.asarray(tf.outputs.SM_fan) - target, failed

    rule = np.asarray(scheduled_tailfan_VAFN(mach), float)
    VAFN, unmet, f = raise_to_floor(evaluate, rule, TAILFAN_VAFN_RANGE[1], SM_FAN_FLOOR_TOL_PCT,
                                    _SM_FAN_PER_VAFN_GUESS, what="tail-fan stall-margin floor (tail-fan VAFN)")
    return VAFN, unmet, f + target


def raise_to_floor(evaluate, x_rule, x_max, tol, slope_guess, *, guess=None, first=None, what="floor"):
    """Raise an actuator x from its rule's value, point by point, until a margin meets its
    floor: evaluate(x) -> (margin − target, failed mask), the margin rising monotonically
    with x, so that each point has one root in x_rule..x_max or none. The root aimed at
    sits within ±tol/2 of the target. Returns (x, unmet, the margin − target at x_max
    where unmet). A failed trial (the solve did not converge there) is retried halfway
    back to the last good one; first: evaluate(x_rule) when the caller has it. numpy,
    every point at once (one evaluate per iteration)."""
    f, failed = evaluate(x_rule) if first is None else first
    f_unmet = f.copy()  # the deficit at x_max, for the caller's warning
    below_floor = f < -0.5 * tol
    unmet = below_floor & (x_rule >= x_max)
    active = below_floor & ~unmet
    # lo: the largest x known below the floor (prev the one before it, for the secant);
    # hi: the smallest known above it (nan until found); cap: the smallest failed trial.
    lo, f_lo = x_rule.copy(), f.copy()
    prev, f_prev = np.full_like(lo, np.nan), np.full_like(lo, np.nan)
    hi, f_hi = np.full_like(lo, np.nan), np.full_like(lo, np.nan)
    cap = np.full_like(lo, np.inf)
    side = np.zeros(lo.shape, int)
    x_now = x_rule.copy()
    for k in range(_SM_FLOOR_ITERATIONS):
        if not active.any():
            break
        bracketed = ~np.isnan(hi)
        # Below the floor on both sides: secant through the last two points (the first step
        # on the guessed slope); once bracketed: Illinois (regula falsi that halves the stale
        # end's value), which keeps the bracket and converges superlinearly.
        slope = np.where(np.isnan(prev), slope_guess, (f_lo - f_prev) / np.where(np.isnan(prev), 1.0, lo - prev))
        slope = np.where(slope > 0.0, slope, slope_guess)  # a guard; monotone in practice
        x = np.where(bracketed, (lo * f_hi - hi * f_lo) / np.where(bracketed, f_hi - f_lo, 1.0), lo - f_lo / slope)
        if k == 0 and guess is not None:
            x = np.where(guess > lo, guess, x)
        x = np.clip(x, lo, x_max)
        x = np.where(x >= cap, 0.5 * (lo + cap), x)
        x_now = np.where(active, x, x_now)
        f, failed = evaluate(x_now)
        failed &= active
        cap = np.where(failed, x_now, cap)
        ok = active & ~failed
        done = ok & (np.abs(f) < 0.5 * tol)
        newly_unmet = ok & ~done & (f < 0.0) & (x_now >= x_max)
        above = ok & ~done & (f > 0.0)
        below = ok & ~done & ~newly_unmet & (f < 0.0)
        f_lo = np.where(above & (side == 1), 0.5 * f_lo, f_lo)
        f_hi = np.where(below & (side == -1), 0.5 * f_hi, f_hi)
        prev, f_prev = np.where(below, lo, prev), np.where(below, f_lo, f_prev)
        lo, f_lo = np.where(below, x_now, lo), np.where(below, f, f_lo)
        hi, f_hi = np.where(above, x_now, hi), np.where(above, f, f_hi)
        side = np.where(above, 1, np.where(below, -1, side))
        f_unmet = np.where(newly_unmet, f, f_unmet)
        unmet |= newly_unmet
        active &= ~(done | newly_unmet)
    if active.any():
        raise ConvergenceError(f"{what} iterations did not converge in {_SM_FLOOR_ITERATIONS} steps "
                               f"at {int(active.sum())} envelope points")
    return np.where(unmet, x_max, x_now), unmet, f_unmet


def _solve_with_T4_ceiling(design, health, VBV, demand, T4_max_K, VAFN=None):
    # Returns the envelope, the demand it was solved with, the masks of the points whose
    # extraction the ceiling lowered and of those it could not bring under the ceiling, and
    # the T4 of the latter without extraction [K].
    solve = lambda d: solve_envelope(design, health, VBV=VBV, P_LP_ext=d, VAFN=VAFN)  # noqa: E731
    env = solve(demand)
    T_full = np.asarray(env.outputs.T4)
    over = T_full > T4_max_K + T4_CEILING_TOL_K
    none = np.zeros_like(over)
    if not over.any():
        return env, demand, none, none, T_full
    # Bracket the extraction that puts T4 on the ceiling between none and what was taken
    # (the 33 % cap may be what limited it); where even no extraction leaves T4 above the
    # ceiling, extraction is not what heats the point: it keeps its extraction, flagged.
    T_zero = np.asarray(solve(np.where(over, 0.0, demand)).outputs.T4)
    limited = over & (T_zero <= T4_max_K)
    unmet = over & ~limited
    lo, f_lo = np.zeros_like(demand), T_zero - T4_max_K
    hi, f_hi = np.asarray(env.outputs.P_LP_ext), T_full - T4_max_K
    side = np.zeros(demand.shape, int)
    d = demand
    # Illinois (regula falsi that halves the stale end's value): it keeps the bracket and
    # converges superlinearly; every step is one batched solve of the whole grid.
    for _ in range(_T4_CEILING_ITERATIONS):
        x = np.where(limited, (lo * f_hi - hi * f_lo) / np.where(limited, f_hi - f_lo, 1.0), demand)
        d = np.where(limited, x, demand)
        env = solve(d)
        x, f = np.asarray(env.outputs.P_LP_ext), np.asarray(env.outputs.T4) - T4_max_K
        if np.all(np.abs(f[limited]) < T4_CEILING_TOL_K):
            break
        above = f > 0.0
        hi, f_hi = np.where(above, x, hi), np.where(above, f, f_hi)
        lo, f_lo = np.where(above, lo, x), np.where(above, f_lo, f)
        f_lo = np.where(above & (side == 1), 0.5 * f_lo, f_lo)
        f_hi = np.where(~above & (side == -1), 0.5 * f_hi, f_hi)
        side = np.where(above, 1, -1)
    else:
        raise ConvergenceError(f"T4 ceiling iterations did not converge in {_T4_CEILING_ITERATIONS} steps "
                               f"(largest miss {np.max(np.abs(f[limited])):.2f} K)")
    return env, d, limited, unmet, T_zero
