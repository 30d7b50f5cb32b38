"""The FADEC's acceleration schedule: the most HP-spool acceleration it allows, corrected,
Ndot/δ2 [rad/s²], as a function of corrected HP speed N_H/√θ2 [rad/s] and the flight
condition (the TTECTrA form: a corrected N-dot schedule on corrected speed).

The table lives on the envelope's flight conditions (altitude rows × their Mach numbers):
each condition has its own corrected-speed knots (the steady N_H/√θ2 of the envelope's
power settings there) and the rate allowed at each. A query interpolates in corrected speed
along each of the four surrounding conditions' knots (edges held) and blends the four by
the flight-condition weights, so it is smooth in everything and traceable (jit, vmap,
grad: `scale` is what gradient tuning moves).

How the rates are found (from the model's stall-margin budget): `control.accel_design`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.control.fadec import GTFLimits
from turboelectric.gas.atmosphere import T0, isa
from turboelectric.systems.envelope import flight_condition_weights


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class AccelSchedule:
    """alt_m (n_alt,) [m]; mach (n_alt, n_mach) [-]; NHc_knots (n_alt, n_mach, n_knots)
    corrected HP speed N_H/√θ2, ascending along the last axis [rad/s]; Ndot_corrected the
    allowed acceleration at each knot, Ndot/δ2 [rad/s²]; scale a factor on the whole
    table (1 as designed) [-]; SM_floor_pct the HPC stall margin the budget was taken to
    [%]; budget_fraction the share of that budget the table allows [-]."""

    alt_m: jax.Array
    mach: jax.Array
    NHc_knots: jax.Array
    Ndot_corrected: jax.Array
    scale: jax.Array
    SM_floor_pct: jax.Array
    budget_fraction: jax.Array


def air_data_theta(alt_m, mach, dT_isa=0.0):
    """θ = free-stream total temperature / 288.15 K, as the air-data computer gives it
    (adiabatic ram, γ = 1.4); corrects the HP speed for the schedule."""
    return isa(alt_m, dT_isa).Ts * (1.0 + 0.2 * mach**2) / T0


def accel_limit(schedule: AccelSchedule, alt_m, mach, NHc):
    """The allowed corrected acceleration Ndot/δ2 [rad/s²] at corrected HP speed NHc
    [rad/s] and (alt [m], Mach [-]) (module notes). Traceable."""
    idx, w = flight_condition_weights(schedule.alt_m, schedule.mach, alt_m, mach)
    # jnp first: a controller read from a file holds numpy tables, which a traced index
    # cannot index
    knots = jnp.asarray(schedule.NHc_knots)[idx[:, 0], idx[:, 1]]
    rates = jnp.asarray(schedule.Ndot_corrected)[idx[:, 0], idx[:, 1]]
    per_corner = jax.vmap(lambda k, r: jnp.interp(NHc, k, r))(knots, rates)
    return schedule.scale * jnp.dot(w, per_corner)


def scheduled_limits(schedule: AccelSchedule | None, limits: GTFLimits, alt_m, mach, dT_isa, N_H) -> GTFLimits:
    """The GTF limits of this sample: the acceleration limit read off the schedule at the
    sensed N_H [rad/s] and the flight condition; `limits` as they are without a schedule.
    Traceable."""
    if schedule is None:
        return limits
    NHc = N_H / jnp.sqrt(air_data_theta(alt_m, mach, dT_isa))
    return dataclasses.replace(limits, Ndot_max=accel_limit(schedule, alt_m, mach, NHc))
