"""Open-loop schedules of the STARC-ABL propulsion system (paper §IV.B, Fig. 7), as tables on
the 726-point envelope grid: altitude rows × their six Mach numbers × corrected fan speed
Nfc 60..100 % of design (ascending, `systems.envelope.grid_axes`).

Tables [unit], per GTF unless said:
  VBV               LPC bleed fraction [-]
  VAFN              bypass nozzle area ratio [-]
  P_LP_ext_W        generator power taken from the LP spool [W]
  tailfan_power_W   shaft power both motors deliver to the tail fan [W]
  tailfan_nc_pct    tail-fan corrected speed that absorbs that power [% of design Nc]
  tailfan_VAFN      tail-fan nozzle area ratio [-]

Procedure (`solve_schedule_points`), on the steady-state model the dynamic model runs on:
1. Variable geometry, by rule on (Nfc, Mach):
   - VBV: the baseline rule of `systems.operating.baseline_VBV` plus the paper's fix for the
     LPC stall margin at idle (§V.B.1, "the valve open by 10 % during idle"):
     `vbv_idle_opening` (a bleed fraction, added) at and below VBV_IDLE_NFC_PCT (the
     envelope's flight idle), tapering linearly to nothing at VBV_IDLE_TAPER_END_NFC_PCT;
     the sum is clipped to 0..VBV_MAX. Where the baseline is already at VBV_MAX (idle at
     Mach ≥ 0.7) the opening adds nothing.
   - VBV, step 1b, the LPC stall-margin floor: at every grid point the VBV is the larger of
     the rule's and the one at which the steady LPC stall margin equals `SM_LPC_floor_pct`
     (15 %, *assumed*: the 10 % the paper's limiter design keeps, plus 5 points for the
     acceleration, when the LPC operating line runs above its steady one), within
     0..VBV_MAX. SM_LPC rises monotonically with VBV at a fixed Nfc (the bleed behind the
     LPC lowers its operating line; checked over the valve's travel on the whole grid), so
     the root is found for the whole grid at once (`raise_to_floor`: a secant from the
     rule's VBV, then Illinois regula falsi), on the envelope solved with the extraction
     demand of step 2; it leaves SM_LPC within SM_LPC_FLOOR_TOL_PCT above the floor. A
     point below the floor even at VBV_MAX keeps VBV_MAX and is flagged (a warning,
     `ScheduleSteady.SM_LPC_unmet`): with NASA's generic maps these are idle points at
     high altitude and Mach, where the rule already has the valve wide open. The idle
     opening stays on top: the larger of the two holds. The bleed costs the HPC some
     margin (less core flow) and heats the core a little.
   - GTF VAFN, step 1a, the fan stall-margin floor: the baseline rule `baseline_VAFN(mach)`,
     opened (within VAFN_RANGE) wherever the fan's steady stall margin is below
     `SM_fan_floor_pct` (11 %, *assumed*: the 10 % the controller keeps plus a point), by the
     same root finder as the VBV; a larger nozzle lowers the fan's operating line at a fixed
     Nfc. It acts at low power and low flight speed, where a fixed rule leaves the fan
     closest to stall. Solved first, on the VBV rule: the VBV barely moves the fan.
   - Tail-fan VAFN: TAILFAN_VAFN_STATIC (fully open) at Mach 0, closing linearly to 1.0 at
     TAILFAN_VAFN_CLOSED_MACH (the design Mach number), opened further (within the tail
     fan's VAFN_RANGE) wherever the tail fan's steady stall margin at its scheduled power
     is below the same floor (step 3). Opening the nozzle lowers the fan's operating line;
     closing it again by cruise keeps its corrected speed below the map's edge at high
     Mach and power.
2. Extraction, the paper's "matching the turbofan to the design fan percent corrected
   speed with constraints on maximum turbine inlet temperature" (§IV.B) and its NPSS
   baseline (§V.C): at every grid point the GTF is held at the point's Nfc by its fuel flow
   and asked for the generator power the tail fan's design needs, `LP_extraction_W`
   (3,500 hp through a Table 2 string, half per GTF), no more than a string takes to give
   its motor's rated 1.3 MW (so the tail fan never gets more than 2.6 MW). The steady state
   caps that demand at `LP_extraction_ratio` (33 %, the top-of-climb ratio) of the LPT
   power. Where the resulting T4 exceeds `T4_max_K`, the extraction is lowered until T4
   sits on the ceiling (less generator load needs less fuel for the same Nfc), by
   regula falsi between no extraction and the uncapped one, the whole grid at once. A
   point still over the ceiling with no extraction at all is hot for another reason (at
   idle with the VBV wide open at high altitude on the end-of-life engine): it keeps its
   extraction and is flagged (a warning, `ScheduleSteady.T4_unmet`). With the default
   ceiling (the [N3] cycle's rolling-takeoff T4, 3,400 °R) the new engine's points stay
   below it; the end-of-life engine's reach it at high power.
   The floor and the ceiling pull against each other where both act: the floor's bleed
   heats the core, and the ceiling's lower extraction (less fuel for the same Nfc) takes
   LPC margin away (up to 5 points on the end-of-life engine). So step 1b runs first, then
   the ceiling; where the ceiling lowered the extraction, step 1b runs again on the
   extraction it left and the ceiling again on the new VBV, until both hold.
3. Tail fan: the two strings (`electrical.network`, each its own GTF's extraction) deliver
   tailfan_power_W = 2 × the motor shaft power whose generator shaft power equals
   P_LP_ext_W (string model inverted by fixed-point iterations); the tail-fan nozzle is
   opened to the fan floor at that shaft power (step 1a's rule for the tail fan), and the
   tail fan's steady state there gives tailfan_nc_pct.

Rebuilding the envelope with the scheduled VBV changes the steady points, so P_LP_ext_W
and everything after it come from the envelope solved with the scheduled VBV
(`solvers.envelope.solve_envelope(VBV=..., P_LP_ext=...)`).

Lookup: `schedule_at` interpolates every table on (alt, Mach, Nfc) (`systems.envelope.
corner_weights`), edges held; it is traceable (jit, vmap, grad).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.electrical.network import MOTOR_RATED_W, TAIL_FAN_RATED_W, StringParams, solve_string
from turboelectric.errors import ConvergenceError, InputError, LimitError
from turboelectric.notes import ModelNote
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.newton import failed_points
from turboelectric.solvers.steady import SteadyResult
from turboelectric.solvers.tailfan_steady import TailFanSteady, solve_tailfan
from turboelectric.units import FT, HP, RANKINE, RPM
from turboelectric.systems.envelope import corner_weights, envelope_points, grid_axes, to_grid
from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.operating import baseline_VAFN, baseline_VBV, baseline_starc_inputs
from turboelectric.systems.parameters import NEW_ENGINE, VAFN_RANGE, VBV_MAX, GTFDesignInputs, GTFHealth
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs
from turboelectric.systems.tailfan_parameters import VAFN_RANGE as TAILFAN_VAFN_RANGE

# [P §V.B.1]: "the VBV schedule was altered to have the valve open by 10 % during idle".
VBV_IDLE_OPENING = 0.10  # added bleed fraction [-]
VBV_IDLE_NFC_PCT = 60.0  # flight idle, the envelope's lowest power setting [% Nfc]
VBV_IDLE_TAPER_END_NFC_PCT = 76.0  # *assumed*: the idle opening is gone by 76 % Nfc
# *assumed* tail-fan nozzle rule (see the module notes): fully open at rest, design area
# from its design Mach number on.
# Fully open at rest. An opening of +10 % at rest, left to the fan floor to open further
# where the steady margin needs it, let the takeoff's transient take the tail fan 1.5 points
# below 10 %: during the spool-up it runs off its steady line.
TAILFAN_VAFN_STATIC = TAILFAN_VAFN_RANGE[1]
TAILFAN_VAFN_CLOSED_MACH = 0.80
# [N3] pyCycle N+3 cycle: the rolling-takeoff T4, the hottest the cycle runs.
T4_MAX_K = 3400.0 * RANKINE
T4_CEILING_TOL_K = 0.5  # how close the ceiling iterations bring T4 to T4_max_K [K]
_T4_CEILING_ITERATIONS = 30
# *assumed* LPC stall-margin floor of the steady schedule: the paper's limiter design keeps
# LPC and HPC SM ≥ 10 %; 5 points more are left for the acceleration, during which the LPC
# operating line runs above its steady one.
SM_LPC_FLOOR_PCT = 15.0
SM_LPC_FLOOR_TOL_PCT = 0.05  # the floor iterations leave SM_LPC in floor..floor + this [% points]
_SM_FLOOR_ITERATIONS = 20
# *assumed* fan stall-margin floors of the steady schedule (GTF fan and tail fan): the 10 %
# the controller keeps, plus one point for the transient (at the points that need the nozzle
# opened, low power at low speed, a fan moves away from stall as it spools up).
SM_FAN_FLOOR_PCT = 11.0
SM_FAN_FLOOR_TOL_PCT = 0.05
# First steps of the nozzle floors' iterations: about dSM_fan/dVAFN at sea-level static
# idle, where the nozzles open most.
_SM_FAN_PER_VAFN_GUESS = 22.0  # [% per unit area ratio]
# First step of the floor iterations, before a secant exists: about the slope dSM_LPC/dVBV
# at high power, where most raised points are; elsewhere the slope is smaller (≈ 40 at
# idle), so the step falls short and the secant takes over from below.
_SM_LPC_PER_VBV_GUESS = 250.0  # [% per unit bleed fraction]
# The floor (more bleed: hotter) and the ceiling (less extraction: less LPC margin) pull on
# each other where both act; the passes settle where both hold.
_FLOOR_CEILING_PASSES = 8
_CONVERGED_TOL = 1e-8  # the scaled residual norm `check_converged` accepts
_STRING_INVERSE_ITERATIONS = 8


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Schedules:
    """The schedule tables on the envelope grid.

    alt_m (n_alt,) [m]; mach (n_alt, n_mach) [-]; nfc_pct (n_power,) ascending [% of
    design Nfc]; tables (n_alt, n_mach, n_power): VBV [-], VAFN [-], P_LP_ext_W [W] per
    GTF, tailfan_power_W [W] both motors, tailfan_nc_pct [% of design Nc], tailfan_VAFN
    [-]; nfc_design_rpm the GTF's design corrected fan speed [rpm] (for the paper's axes);
    vbv_idle_opening [-], SM_LPC_floor_pct [%] (nan: none) and T4_max_K [K] the build
    settings.
    """

    alt_m: jax.Array
    mach: jax.Array
    nfc_pct: jax.Array
    VBV: jax.Array
    VAFN: jax.Array
    P_LP_ext_W: jax.Array
    tailfan_power_W: jax.Array
    tailfan_nc_pct: jax.Array
    tailfan_VAFN: jax.Array
    nfc_design_rpm: jax.Array
    vbv_idle_opening: jax.Array
    T4_max_K: jax.Array
    SM_LPC_floor_pct: jax.Array


TABLES = ("VBV", "VAFN", "P_LP_ext_W", "tailfan_power_W", "tailfan_nc_pct", "tailfan_VAFN")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ScheduledValues:
    """The schedules at one operating point: VBV [-], VAFN [-], P_LP_ext_W [W] per GTF,
    tailfan_power_W [W], tailfan_nc_pct [% of design Nc], tailfan_VAFN [-]."""

    VBV: jax.Array
    VAFN: jax.Array
    P_LP_ext_W: jax.Array
    tailfan_power_W: jax.Array
    tailfan_nc_pct: jax.Array
    tailfan_VAFN: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ScheduleSteady:
    """The steady states the schedules are read from, shape (726,) in `envelope_points`
    order: gtf (one GTF, scheduled VBV/VAFN, extraction after the T4 ceiling), tailfan (at
    tailfan_power_W and tailfan_VAFN); VBV, VAFN, tailfan_VAFN [-]; P_LP_ext_demand_W the
    demand given to the steady state [W]; tailfan_power_W [W]; nfc_design_rpm [rpm];
    vbv_idle_opening [-]; T4_max_K [K]; T4_limited marks the points whose extraction the
    T4 ceiling lowered, T4_unmet those over the ceiling even without extraction (left as
    demanded); VBV_rule the VBV of the rule alone (step 1), before the stall-margin floor
    [-]; SM_LPC_floor_pct the floor [%] (nan: built without one); SM_LPC_unmet marks the
    points below the floor even at VBV_MAX (left there); SM_LPC_min_pct the lowest steady
    LPC stall margin of the other points [%]; SM_fan_floor_pct the fans' floor [%] (nan:
    none), SM_fan_unmet and tailfan_SM_unmet the points below it even with the GTF's or the
    tail fan's nozzle fully open."""

    gtf: SteadyResult
    tailfan: TailFanSteady
    VBV: jax.Array
    VAFN: jax.Array
    tailfan_VAFN: jax.Array
    P_LP_ext_demand_W: jax.Array
    tailfan_power_W: jax.Array
    nfc_design_rpm: jax.Array
    vbv_idle_opening: jax.Array
    T4_max_K: jax.Array
    T4_limited: jax.Array
    T4_unmet: jax.Array
    VBV_rule: jax.Array
    SM_LPC_floor_pct: jax.Array
    SM_LPC_unmet: jax.Array
    SM_LPC_min_pct: jax.Array
    SM_fan_floor_pct: jax.Array
    SM_fan_unmet: jax.Array
    tailfan_SM_unmet: jax.Array


def scheduled_VBV(nfc_pct, mach, vbv_idle_opening=VBV_IDLE_OPENING):
    """VBV bleed fraction [-] at nfc_pct [% Nfc], Mach [-]: the baseline rule plus the idle
    opening, tapered off by VBV_IDLE_TAPER_END_NFC_PCT, within 0..VBV_MAX."""
    taper = jnp.clip((VBV_IDLE_TAPER_END_NFC_PCT - nfc_pct) / (VBV_IDLE_TAPER_END_NFC_PCT - VBV_IDLE_NFC_PCT),
                     0.0, 1.0)
    return jnp.clip(baseline_VBV(nfc_pct, mach) + vbv_idle_opening * taper, 0.0, VBV_MAX)


def scheduled_tailfan_VAFN(mach):
    """Tail-fan nozzle area ratio [-] at flight Mach number [-] (see the module notes)."""
    return 1.0 + (TAILFAN_VAFN_STATIC - 1.0) * jnp.clip(1.0 - mach / TAILFAN_VAFN_CLOSED_MACH, 0.0, 1.0)


def motor_power_for_extraction(string: StringParams, P_generator_W):
    """Motor shaft power [W] a string delivers when its generator takes P_generator_W [W]
    from the LP spool (the string model inverted; speeds do not enter its powers)."""
    P_generator_W = jnp.asarray(P_generator_W, float)
    eff = (string.generator.eff * string.rectifier.eff * string.inverter.eff * string.motor.eff)
    P_motor = P_generator_W * eff
    # The chain is linear but for the cable's I²R, a fraction of a percent: the fixed point
    # contracts by about that fraction per step.
    for _ in range(_STRING_INVERSE_ITERATIONS):
        P_gen = solve_string(string, P_motor, 1.0, 1.0).P_generator_shaft
        P_motor = P_motor * jnp.where(P_gen > 0.0, P_generator_W / jnp.where(P_gen > 0.0, P_gen, 1.0), 0.0)
    return P_motor


def extraction_for_rated_motor(string: StringParams) -> float:
    """Generator shaft power [W] one string needs for its motor's rated shaft power."""
    return float(solve_string(string, MOTOR_RATED_W, 1.0, 1.0).P_generator_shaft)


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


def _note_unmet(unmet, at_max, pts, what, where, name, action):
    if unmet.any():
        i = int(np.flatnonzero(unmet)[np.argmin(at_max[unmet])])
        warnings.warn(f"{what} at {int(unmet.sum())} envelope points even with {where}, lowest at alt "
                      f"{pts['alt_m'][i]:.0f} m, Mach {pts['mach'][i]:.2f}, Nfc {pts['nfc_pct'][i]:.0f} % ({name} "
                      f"{at_max[i]:.1f} %): {action}", ModelNote, stacklevel=3)


def solve_schedule_points(design_gtf: GTFDesign, design_tailfan: TailFanDesign,
                          health: GTFHealth = NEW_ENGINE, vbv_idle_opening: float = VBV_IDLE_OPENING, *,
                          SM_LPC_floor_pct: float | None = SM_LPC_FLOOR_PCT, T4_max_K: float = T4_MAX_K,
                          SM_fan_floor_pct: float | None = SM_FAN_FLOOR_PCT,
                          string: StringParams | None = None, VBV_at_least=None,
                          p: GTFDesignInputs = GTFDesignInputs()) -> ScheduleSteady:
    """Solve the 726 steady states the schedules are read from (procedure: module notes).

    health of the GTF the schedules are built on; vbv_idle_opening [-] added at idle;
    SM_LPC_floor_pct the steady LPC stall margin the VBV is opened to [%] (None: the rule
    alone); T4_max_K the turbine-inlet ceiling [K]; string the electrical string of each
    GTF (default `StringParams.starc_abl()`); p supplies LP_extraction_W [W];
    VBV_at_least (726,) a lower bound on the VBV (e.g. what an end-of-life engine needs for
    the floor: one schedule must serve the engine over its whole life);
    SM_fan_floor_pct the steady stall margin the GTF's bypass nozzle and the tail fan's
    nozzle are opened to [%] (None: their rules alone).
    """
    if not 0.0 <= vbv_idle_opening <= VBV_MAX:
        raise LimitError(f"vbv_idle_opening = {vbv_idle_opening:g} is outside 0..{VBV_MAX:g} (the VBV range)")
    if SM_LPC_floor_pct is not None and not np.isfinite(SM_LPC_floor_pct):
        raise InputError(f"SM_LPC_floor_pct = {SM_LPC_floor_pct:g} is not finite (None turns the floor off)")
    string = StringParams.starc_abl() if string is None else string
    pts = envelope_points()
    alt, mach, nfc = (jnp.asarray(pts[k]) for k in ("alt_m", "mach", "nfc_pct"))
    VBV_rule = np.asarray(scheduled_VBV(nfc, mach, vbv_idle_opening))
    if VBV_at_least is not None:
        VBV_rule = np.clip(np.maximum(VBV_rule, np.asarray(VBV_at_least, float)), 0.0, VBV_MAX)
    demand = np.full(nfc.shape, min(p.LP_extraction_W, extraction_for_rated_motor(string)))
    VAFN, fan_unmet = None, np.zeros(VBV_rule.shape, bool)
    if SM_fan_floor_pct is not None:
        VAFN, fan_unmet, fan_at_max = _open_VAFN_to_fan_floor(design_gtf, health, VBV_rule, demand, SM_fan_floor_pct)
        _note_unmet(fan_unmet, fan_at_max, pts, f"fan stall margin stays below its floor {SM_fan_floor_pct:g} %",
                    f"the VAFN at its maximum {VAFN_RANGE[1]:g}", "SM_fan", "their VAFN is left there")
    VBV, SM_unmet, d = VBV_rule, np.zeros(VBV_rule.shape, bool), demand
    for n in range(_FLOOR_CEILING_PASSES):
        if SM_LPC_floor_pct is not None:
            # on the extraction the last pass's ceiling left: where it cut the generator
            # load, the LPC has lost stall margin (less fuel for the same Nfc)
            VBV, SM_unmet, SM_at_max = _raise_VBV_to_SM_floor(design_gtf, health, VBV_rule, d, SM_LPC_floor_pct,
                                                              guess=VBV if n else None, VAFN=VAFN)
        env, d, limited, unmet, T_zero = _solve_with_T4_ceiling(design_gtf, health, VBV, demand, T4_max_K, VAFN)
        SM = np.asarray(env.outputs.SM_LPC)
        if SM_LPC_floor_pct is None or not limited.any() or np.all(
                SM[~SM_unmet] >= SM_LPC_floor_pct - SM_LPC_FLOOR_TOL_PCT):
            break
    else:
        miss = SM_LPC_floor_pct - SM[~SM_unmet].min()
        raise ConvergenceError(f"the VBV floor and the T4 ceiling did not settle in {_FLOOR_CEILING_PASSES} passes "
                               f"(LPC stall margin up to {miss:.2f} % points below the floor)")
    demand = d
    if SM_unmet.any():
        i = int(np.flatnonzero(SM_unmet)[np.argmin(SM_at_max[SM_unmet])])
        warnings.warn(
            f"LPC stall margin stays below its floor {SM_LPC_floor_pct:g} % at {int(SM_unmet.sum())} envelope "
            f"points even with the VBV at its maximum {VBV_MAX:g}, lowest at alt {pts['alt_m'][i]:.0f} m, Mach "
            f"{pts['mach'][i]:.2f}, Nfc {pts['nfc_pct'][i]:.0f} % (SM_LPC {SM_at_max[i]:.1f} %): their VBV is "
            f"left at {VBV_MAX:g} (ScheduleSteady.SM_LPC_unmet marks them)", ModelNote, stacklevel=2)
    if unmet.any():
        i = int(np.flatnonzero(unmet)[0])
        warnings.warn(
            f"T4 stays above its ceiling {T4_max_K:.1f} K at {int(unmet.sum())} envelope points even "
            f"without extraction, first at alt {pts['alt_m'][i]:.0f} m, Mach {pts['mach'][i]:.2f}, Nfc "
            f"{pts['nfc_pct'][i]:.0f} % (T4 {T_zero[i]:.1f} K): their extraction is left as demanded "
            f"(ScheduleSteady.T4_unmet marks them)", ModelNote, stacklevel=2)

    P_tail = jnp.minimum(2.0 * motor_power_for_extraction(string, env.outputs.P_LP_ext), TAIL_FAN_RATED_W)
    tf_VAFN = scheduled_tailfan_VAFN(mach)
    tf_unmet = np.zeros(VBV_rule.shape, bool)
    if SM_fan_floor_pct is not None:
        tf_VAFN, tf_unmet, tf_at_max = _open_tailfan_VAFN_to_floor(design_tailfan, np.asarray(alt), np.asarray(mach),
                                                                   np.asarray(P_tail), SM_fan_floor_pct)
        _note_unmet(tf_unmet, tf_at_max, pts, f"tail-fan stall margin stays below its floor {SM_fan_floor_pct:g} %",
                    f"its nozzle at the maximum {TAILFAN_VAFN_RANGE[1]:g}", "SM_fan", "its VAFN is left there")
        tf_VAFN = jnp.asarray(tf_VAFN)
    tf = solve_tailfan(design_tailfan, TailFanInputs(alt_m=alt, mach=mach, VAFN=tf_VAFN), P_shaft=P_tail)
    f = lambda v: jnp.asarray(v, float)  # noqa: E731
    SM_met = np.asarray(env.outputs.SM_LPC)[~SM_unmet]
    return ScheduleSteady(gtf=env, tailfan=tf, VBV=f(VBV), VAFN=env.inputs.VAFN, tailfan_VAFN=tf_VAFN,
                          P_LP_ext_demand_W=f(demand), tailfan_power_W=P_tail,
                          nfc_design_rpm=f(design_gtf.Nfc_des / RPM), vbv_idle_opening=f(vbv_idle_opening),
                          T4_max_K=f(T4_max_K), T4_limited=jnp.asarray(limited), T4_unmet=jnp.asarray(unmet),
                          VBV_rule=f(VBV_rule),
                          SM_LPC_floor_pct=f(np.nan if SM_LPC_floor_pct is None else SM_LPC_floor_pct),
                          SM_LPC_unmet=jnp.asarray(SM_unmet),
                          SM_LPC_min_pct=f(SM_met.min() if SM_met.size else np.nan),
                          SM_fan_floor_pct=f(np.nan if SM_fan_floor_pct is None else SM_fan_floor_pct),
                          SM_fan_unmet=jnp.asarray(fan_unmet), tailfan_SM_unmet=jnp.asarray(tf_unmet))


def schedules_from_steady(steady: ScheduleSteady) -> Schedules:
    """The schedule tables read off solved steady states."""
    alts, mach, nfc = grid_axes()
    return Schedules(
        alt_m=jnp.asarray(alts), mach=jnp.asarray(mach), nfc_pct=jnp.asarray(nfc),
        VBV=to_grid(steady.VBV), VAFN=to_grid(steady.VAFN),
        P_LP_ext_W=to_grid(steady.gtf.outputs.P_LP_ext), tailfan_power_W=to_grid(steady.tailfan_power_W),
        tailfan_nc_pct=to_grid(steady.tailfan.outputs.Nc_pct), tailfan_VAFN=to_grid(steady.tailfan_VAFN),
        nfc_design_rpm=steady.nfc_design_rpm, vbv_idle_opening=steady.vbv_idle_opening,
        T4_max_K=steady.T4_max_K, SM_LPC_floor_pct=steady.SM_LPC_floor_pct)


def build_schedules(design_gtf: GTFDesign, design_tailfan: TailFanDesign, health: GTFHealth = NEW_ENGINE,
                    vbv_idle_opening: float = VBV_IDLE_OPENING, **kwargs) -> Schedules:
    """Build the schedules (procedure: module notes); kwargs go to `solve_schedule_points`."""
    return schedules_from_steady(solve_schedule_points(design_gtf, design_tailfan, health, vbv_idle_opening,
                                                       **kwargs))


@jax.jit
def schedule_at(sched: Schedules, alt_m, mach, nfc_pct) -> ScheduledValues:
    """Every schedule at one operating point (alt_m [m], mach [-], nfc_pct [% Nfc]),
    interpolated on the grid with its edges held. Traceable; vmap it for many points."""
    idx, w = corner_weights(sched.alt_m, sched.mach, sched.nfc_pct, alt_m, mach, nfc_pct)
    pick = lambda table: jnp.dot(w, table[idx[:, 0], idx[:, 1], idx[:, 2]])  # noqa: E731
    return ScheduledValues(**{name: pick(getattr(sched, name)) for name in TABLES})


@jax.jit
def scheduled_starc_inputs(sched: Schedules, alt_m, mach, nfc_pct, dT_isa=0.0, health1: GTFHealth = NEW_ENGINE,
                           health2: GTFHealth = NEW_ENGINE, connected=(1.0, 1.0)):
    """STARCInputs with both GTFs at nfc_pct [%] on the schedules: their VBV and VAFN, the
    tail fan's nozzle, and the scheduled extraction as the network's first guess.
    Traceable."""
    sc = schedule_at(sched, alt_m, mach, nfc_pct)
    base = baseline_starc_inputs(alt_m, mach, nfc_pct, dT_isa, health1=health1, health2=health2, connected=connected,
                                 tailfan_VAFN=sc.tailfan_VAFN, P_LP_ext_guess=sc.P_LP_ext_W)
    return dataclasses.replace(base, gtf1=dataclasses.replace(base.gtf1, VBV=sc.VBV, VAFN=sc.VAFN),
                               gtf2=dataclasses.replace(base.gtf2, VBV=sc.VBV, VAFN=sc.VAFN))


def schedule_table(sched: Schedules) -> list[dict]:
    """One row per grid point (altitude rows, Mach, Nfc ascending), SI with the paper's
    English units beside them, for a CSV."""
    tables = {name: np.asarray(getattr(sched, name)) for name in TABLES}
    alts, machs, nfcs = (np.asarray(v) for v in (sched.alt_m, sched.mach, sched.nfc_pct))
    nfc_rpm = float(sched.nfc_design_rpm) / 100.0
    rows = []
    for ia, alt in enumerate(alts):
        for im, mach in enumerate(machs[ia]):
            for ip, nfc in enumerate(nfcs):
                t = {k: float(v[ia, im, ip]) for k, v in tables.items()}
                rows.append({
                    "alt_m": float(alt), "alt_ft": float(alt) / FT, "mach": float(mach),
                    "Nfc_pct": float(nfc), "Nfc_rpm": float(nfc) * nfc_rpm,
                    "VBV": t["VBV"], "VAFN": t["VAFN"],
                    "P_LP_ext_W": t["P_LP_ext_W"], "P_LP_ext_hp": t["P_LP_ext_W"] / HP,
                    "tailfan_power_W": t["tailfan_power_W"], "tailfan_power_hp": t["tailfan_power_W"] / HP,
                    "tailfan_Nc_pct": t["tailfan_nc_pct"], "tailfan_VAFN": t["tailfan_VAFN"],
                })
    return rows


# Altitude rows drawn in the figure [ft], each at its lowest and highest Mach number.
_PLOT_ALTITUDES_FT = (0.0, 10_000.0, 20_000.0, 30_000.0, 35_000.0, 40_000.0)


def schedules_figure(sched: Schedules):
    """Fig. 7 of the paper from the tables, a matplotlib Figure: (a) one GTF's extraction
    [hp], (b) the tail fan's shaft power [hp], against corrected fan speed [rpm], for
    altitude rows at their lowest (solid) and highest (dashed) Mach number."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 (plotting only here)
    from matplotlib.figure import Figure  # noqa: PLC0415

    alts = np.asarray(sched.alt_m) / FT
    machs = np.asarray(sched.mach)
    rpm = np.asarray(sched.nfc_pct) * float(sched.nfc_design_rpm) / 100.0
    P_ext = np.asarray(sched.P_LP_ext_W) / HP
    P_tail = np.asarray(sched.tailfan_power_W) / HP

    fig = Figure(figsize=(10.0, 4.2))
    FigureCanvasAgg(fig)
    ax_a, ax_b = fig.subplots(1, 2, sharex=True)
    colors = [f"C{i}" for i in range(len(_PLOT_ALTITUDES_FT))]
    for color, alt_ft in zip(colors, _PLOT_ALTITUDES_FT):
        ia = int(np.argmin(np.abs(alts - alt_ft)))
        for im, style in ((0, "-"), (machs.shape[1] - 1, "--")):
            label = f"{alts[ia]:,.0f} ft, M {machs[ia, im]:.2f}"
            ax_a.plot(rpm, P_ext[ia, im], style, color=color, label=label)
            ax_b.plot(rpm, P_tail[ia, im], style, color=color, label=label)
    ax_a.set_title("(a) power extraction, one GTF")
    ax_a.set_ylabel("extraction [hp]")
    ax_b.set_title("(b) tail-fan shaft power, both motors")
    ax_b.set_ylabel("tail-fan power [hp]")
    for ax in (ax_a, ax_b):
        ax.set_xlabel("corrected fan speed [rpm]")
        ax.grid(True, lw=0.4)
    ax_b.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    return fig


def plot_schedules(sched: Schedules, path) -> Path:
    """`schedules_figure` written to `path` atomically (a temporary file beside it, then
    renamed); the format follows the suffix."""
    fig = schedules_figure(sched)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png")
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a figure is for reading
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
