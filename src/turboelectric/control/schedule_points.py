"""The steady states the open-loop schedules (`control.schedules`) are read from: the 726
points of the envelope grid, each solved with its scheduled variable geometry, extraction
and tail-fan power (`solve_schedule_points` → ScheduleSteady).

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
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.schedule_floors import (SM_LPC_FLOOR_TOL_PCT, _open_tailfan_VAFN_to_floor,
                                                   _open_VAFN_to_fan_floor, _raise_VBV_to_SM_floor,
                                                   _solve_with_T4_ceiling)
from turboelectric.control.schedule_rules import VBV_IDLE_OPENING, scheduled_tailfan_VAFN, scheduled_VBV
from turboelectric.electrical.network import StringParams, solve_string
from turboelectric.errors import ConvergenceError, InputError, LimitError
from turboelectric.notes import ModelNote
from turboelectric.solvers.steady import SteadyResult
from turboelectric.solvers.tailfan_steady import TailFanSteady, solve_tailfan
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.gtf import GTFDesign, design_inputs_of
from turboelectric.systems.parameters import NEW_ENGINE, VAFN_RANGE, VBV_MAX, GTFDesignInputs, GTFHealth
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs
from turboelectric.systems.tailfan_parameters import VAFN_RANGE as TAILFAN_VAFN_RANGE
from turboelectric.units import RANKINE, RPM

__all__ = [
    "T4_MAX_K",
    "SM_LPC_FLOOR_PCT",
    "SM_FAN_FLOOR_PCT",
    "ScheduleSteady",
    "motor_power_for_extraction",
    "extraction_for_rated_motor",
    "solve_schedule_points",
]

# [N3] pyCycle N+3 cycle: the rolling-takeoff T4, the hottest the cycle runs.
T4_MAX_K = 3400.0 * RANKINE
# *assumed* LPC stall-margin floor of the steady schedule: the paper's limiter design keeps
# LPC and HPC SM ≥ 10 %; 5 points more are left for the acceleration, during which the LPC
# operating line runs above its steady one.
SM_LPC_FLOOR_PCT = 15.0
# *assumed* fan stall-margin floors of the steady schedule (GTF fan and tail fan): the 10 %
# the controller keeps, plus one point for the transient (at the points that need the nozzle
# opened, low power at low speed, a fan moves away from stall as it spools up).
SM_FAN_FLOOR_PCT = 11.0
# The floor (more bleed: hotter) and the ceiling (less extraction: less LPC margin) pull on
# each other where both act; the passes settle where both hold.
_FLOOR_CEILING_PASSES = 8
_STRING_INVERSE_ITERATIONS = 8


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
    return float(solve_string(string, string.motor.P_rated_W, 1.0, 1.0).P_generator_shaft)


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
                          p: GTFDesignInputs | None = None) -> ScheduleSteady:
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
    p = design_inputs_of(design_gtf) if p is None else p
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

    P_tail = jnp.minimum(2.0 * motor_power_for_extraction(string, env.outputs.P_LP_ext), 2.0 * string.motor.P_rated_W)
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

