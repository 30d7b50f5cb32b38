"""The cruise lever step of a fleet's cases: each aircraft (its two GTFs' own wear and
scatter, its day's ISA deviation aloft) at cruise, the lever stepped by +10 % of its value
at t = STEP_TIME_S, flown in the same blocks and the same compiled loop as its takeoff
(`montecarlo_fleet`), so that a case keeps its neighbours and the results their
independence of how the blocks are split.

The condition: 35,000 ft, Mach 0.78, the power split study's cruise lever
(`powersplit.CRUISE_PLA_DEG`, *assumed*), stepped as the envelope study steps it (+10 % of
the lever, capped at maximum). The day's ISA deviation is applied aloft as on the ground
(*assumed*: one deviation for the whole atmosphere), but no colder than the gas
properties hold there (CRUISE_DT_MIN_K: a static temperature a kelvin above their floor,
`gas.T_MIN`): a cold day on the ground at −30 K would be below it at 35,000 ft. The
deviation each case flew is its `cruise_dT_isa_K` column.

Per case: the rise time of the total thrust, 10 % to 90 % of its change from the trim
before the step to the steady thrust the stepped lever commands (a second trim of the same
case; crossings interpolated, `envelope_response.rise_time`); inf where 90 % is not reached
within the window (a limiter holding the thrust below it, say); the stall margins' minima,
peak EGT, N_H and Ps3 after the step; the regulators that took control; the limits
exceeded; a failure's reason. Each column is named with the prefix `cruise_`.
"""

from __future__ import annotations

import functools

import numpy as np

from turboelectric.control.closed_loop import DT, RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, Profile, lane_rows, trim
from turboelectric.control.closed_loop_trims import trim_batch
from turboelectric.control.power_management import PLA_MAX_DEG
from turboelectric.gas.atmosphere import isa
from turboelectric.gas.thermo_tables import T_MIN
from turboelectric.studies.envelope_response import rise_time
from turboelectric.studies.montecarlo_fleet import (
    BLOCK,
    N_STEPS,
    flight_figures,
    fly_trimmed,
    masked,
    outcomes,
    rows_per_lane,
)
from turboelectric.studies.montecarlo_inputs import FleetSamples
from turboelectric.studies.powersplit import CRUISE_PLA_DEG
from turboelectric.studies.takeoff import STEP_TIME_S, takeoff_profile
from turboelectric.units import FT

__all__ = ["CRUISE_ALT_M", "CRUISE_DT_MIN_K", "CRUISE_FIGURES", "CRUISE_MACH", "CRUISE_PLA_DEG", "CRUISE_STEP_PLA_DEG",
           "cruise_block_figures", "cruise_dT_isa", "cruise_profile", "cruise_rows", "nominal_cruise_z"]

CRUISE_ALT_M = 35000 * FT
CRUISE_MACH = 0.78
CRUISE_STEP_PLA_DEG = min(1.1 * CRUISE_PLA_DEG, PLA_MAX_DEG)
CRUISE_DT_MIN_K = T_MIN + 1.0 - float(isa(CRUISE_ALT_M).Ts)
CRUISE_FIGURES = ("cruise_rise_s", "cruise_SM_LPC_min_pct", "cruise_SM_HPC_min_pct", "cruise_SM_fan_min_pct",
                  "cruise_SM_tailfan_min_pct", "cruise_EGT_max_K", "cruise_N_H_max_rad_s", "cruise_Ps3_max_Pa",
                  "cruise_Fn_before_N", "cruise_Fn_commanded_N")


def cruise_profile(dT: float, n: int = N_STEPS) -> Profile:
    """The cruise step's profile on a day dT [K] off ISA, n samples."""
    return takeoff_profile(duration_s=n * DT, pla_from=CRUISE_PLA_DEG, pla_to=CRUISE_STEP_PLA_DEG,
                           alt_m=CRUISE_ALT_M, mach=CRUISE_MACH, dT_isa=dT)


def cruise_rows(dT_isa_K: np.ndarray) -> dict:
    """The cruise step's profile of each case (lane) on its day, as the loop takes its
    rows: (lanes, N_STEPS) each."""
    return rows_per_lane(_cruise_row_template(), dT_isa=dT_isa_K)


@functools.cache
def _cruise_row_template() -> dict:
    return lane_rows(cruise_profile(0.0), N_STEPS)


def cruise_dT_isa(dT_isa_K) -> np.ndarray:
    """The ISA deviation each case flies its cruise step on (module notes) [K]."""
    return np.maximum(np.asarray(dT_isa_K, float), CRUISE_DT_MIN_K)


def nominal_cruise_z(system, ctrl) -> np.ndarray:
    """The system Newton's unknowns of the all-new system trimmed at the cruise lever on a
    standard day (the eager trim), every case's start."""
    return np.asarray(trim(system, ctrl, cruise_profile(0.0, 2))[2].newton.x)


def cruise_block_figures(system, ctrl, z_cruise, block: FleetSamples) -> dict:
    """The cruise step's columns (module notes) of one block of BLOCK cases."""
    h1, h2 = block.health(system.health)
    dT = cruise_dT_isa(block.dT_isa_K)
    at = dict(alt_m=np.full(BLOCK, CRUISE_ALT_M), mach=np.full(BLOCK, CRUISE_MACH), dT_isa=dT, health1=h1,
              health2=h2)
    start = trim_batch(system, ctrl, z_cruise, pla_deg=np.full(BLOCK, CRUISE_PLA_DEG), **at)
    # the steady state the stepped lever commands, from the state before the step (from the
    # nominal start where that trim failed: a NaN start would keep the batch iterating)
    z0 = np.where(np.asarray(start.converged)[:, None], np.asarray(start.z), np.asarray(z_cruise)[None, :])
    target = trim_batch(system, ctrl, z0, pla_deg=np.full(BLOCK, CRUISE_STEP_PLA_DEG), **at)
    rec, trimmed = fly_trimmed(system, ctrl, start, lambda lanes: cruise_rows(dT[lanes]))
    figs, flown, exceeded = flight_figures(ctrl, rec, prefix="cruise_")
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    total = rec["gtf"][:, :, :, col["Fn"]].sum(axis=2) + rec["tailfan"][:, :, tcol["Fn"]]
    t = DT * np.arange(N_STEPS)
    after = t >= STEP_TIME_S
    y0, y1 = np.asarray(start.outputs.Fn_total), np.asarray(target.outputs.Fn_total)
    out = {"cruise_rise_s": np.array([rise_time(t[after] - STEP_TIME_S, total[j, after], y0[j], y1[j])
                                      for j in range(BLOCK)]),
           **figs, "cruise_Fn_before_N": y0, "cruise_Fn_commanded_N": y1, "cruise_dT_isa_K": dT}
    finite = np.all([np.isfinite(np.asarray(out[k], float)) | (k == "cruise_rise_s") for k in CRUISE_FIGURES],
                    axis=0)
    failure = outcomes([
        (trimmed,
         lambda j: f"trim at the cruise lever did not converge (residual {float(start.residual_norm[j]):.2e})"),
        (np.asarray(target.converged),
         lambda j: f"trim at the stepped lever did not converge (residual {float(target.residual_norm[j]):.2e})")],
        rec, flown, finite)
    out = masked(out | {"cruise_limits_exceeded": np.array(exceeded, dtype=object), "cruise_failure": failure},
                 CRUISE_FIGURES, failure)
    return out
