"""Energy management of a battery on each DC bus (issue 22): who supplies the tail fan's
power, the generators or the packs, sample by sample. Rule based; its parameters are
traced leaves, so a sweep of packs reuses one compiled loop and a gradient reaches them.

The rule, per string i at each sample (powers on the bus, W):

- The generators' share `P_gen_ref` follows what the motor draws, but rises no faster
  than `ramp_W_per_s` times `ramp_factor`, a factor scheduled on that GTF's sensed
  corrected fan speed (linear between the knots RAMP_NFC_PCT, idle to takeoff; all ones
  as designed, the split `studies.hybrid_split` optimizes by gradient): a GTF spooling up
  is not loaded with the whole rise of the tail fan's power at once, so its LP spool
  accelerates on less load. It follows a falling demand at once, and equals the demand
  in every steady state.
- The pack supplies what the motor draws beyond that share, within its converter's
  rating and the cells' current limits and above its SOC floor.
- With no demand on the pack and the lever at or below `pla_recharge_max_deg` (idle,
  descent, taxi), it recharges at up to `recharge_W` towards `SOC_target` within the
  cells' charge current; otherwise (cruise, every steady state above that lever) it idles.
- With a pack on the bus the tail fan's speed command follows the lever instead of the
  GTFs' measured speed (closed_loop_step.control_step), its motors held to the power the
  generators' extraction schedule at their measured speeds and the packs can give together
  (a dynamic P_max of the tail-fan controller, with its anti-windup): the tail fan leads,
  the packs carry the difference, and a pack too small for that hands the difference back
  to the generators.

What the motor draws is estimated at the inverter's input, from the torque command and the
measured tail-fan speed through the motor's and inverter's efficiencies; the generators
carry the cable's loss and whatever the estimate misses (the plant balances each bus
exactly). An open string's pack delivers nothing (the fault takes the bus off the motor)
and is not charged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.electrical import battery, dcdc
from turboelectric.electrical.battery import BatteryInputs, Pack, PackState
from turboelectric.electrical.dcdc import DCDCConverter
from turboelectric.errors import InputError

__all__ = ["RAMP_W_PER_S", "RAMP_NFC_PCT", "EMS", "EMSState", "BatteryRecord", "ems_from_inputs", "ems_init", "pack_limits",
           "generator_reference", "battery_power", "pack_step"]

RAMP_W_PER_S = battery.EMS_RAMP_W_PER_S  # *assumed* (electrical.battery: the file's defaults)
# The ramp factor's knots on the GTF's sensed corrected fan speed [%]: the power
# management's idle (60 %) to takeoff (100 %) at sea level, where a spool-up happens.
RAMP_NFC_PCT = (60.0, 70.0, 80.0, 90.0, 100.0)
# The pack's share is faded out over the last 2 % of SOC above its floor (and the charge
# below its ceiling), so a limit is approached smoothly rather than switched.
SOC_FADE = 0.02


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EMS:
    """The pack and converter on each bus (both buses alike), the rule's settings and the
    string's efficiencies it estimates with: ramp_W_per_s [W/s]; ramp_factor [-] on it at
    the knots RAMP_NFC_PCT (positive); SOC_initial, SOC_target
    [-]; recharge_W [W] bus side; pla_recharge_max_deg [deg]; T_coolant_K [K]; eta_supply
    [-] generator × rectifier (the schedule's shaft power to bus power), eta_demand [-]
    inverter × motor (the motor's shaft power from bus power)."""

    pack: Pack
    converter: DCDCConverter
    ramp_W_per_s: float = RAMP_W_PER_S
    ramp_factor: jax.Array = field(default_factory=lambda: np.ones(len(RAMP_NFC_PCT)))
    SOC_initial: float = battery.EMS_SOC_INITIAL
    SOC_target: float = battery.EMS_SOC_TARGET
    recharge_W: float = battery.EMS_RECHARGE_W
    pla_recharge_max_deg: float = battery.EMS_PLA_RECHARGE_MAX_DEG
    T_coolant_K: float = 298.15
    eta_supply: float = 0.96 * 0.98
    eta_demand: float = 0.96 * 0.98


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EMSState:
    """Per bus (leading axis 2): the packs' states and the generators' share P_gen_ref [W]
    of the motor's demand at its inverter's input."""

    pack: PackState
    P_gen_ref: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class BatteryRecord:
    """One sample of each bus's battery (each field (2,)): P_bus [W] the converter's power
    into the bus, P_pack [W] at the pack's terminals, I_pack [A], V_pack [V] terminal,
    OCV_pack [V] the pack's open-circuit voltage, SOC [-], v_rc [V] (2, n_RC) each cell's
    drop over its RC pairs and T_cell [K] at the sample's start, P_gen_ref [W]."""

    P_bus: jax.Array
    P_pack: jax.Array
    I_pack: jax.Array
    V_pack: jax.Array
    OCV_pack: jax.Array
    SOC: jax.Array
    v_rc: jax.Array
    T_cell: jax.Array
    P_gen_ref: jax.Array


def ems_from_inputs(inputs: BatteryInputs, string, **settings) -> EMS | None:
    """The EMS of the system file's [battery] section (its pack, converter and ems_
    settings) on the string parameters `string` (network.StringParams: their
    efficiencies), or None where the section has no pack. settings: EMS fields
    (ramp_W_per_s, ramp_factor, SOC_initial, ...), over the section's."""
    pack = inputs.pack()
    if pack is None:
        return None
    given = {"ramp_W_per_s": inputs.ems_ramp_W_per_s, "recharge_W": 1e3 * inputs.ems_recharge_kW,
             "SOC_initial": inputs.ems_SOC_initial, "SOC_target": inputs.ems_SOC_target,
             "pla_recharge_max_deg": inputs.ems_pla_recharge_max_deg}
    ems = EMS(pack=pack, converter=inputs.converter(pack),
              eta_supply=float(string.generator.eff) * float(string.rectifier.eff),
              eta_demand=float(string.inverter.eff) * float(string.motor.eff), **{**given, **settings})
    if not float(pack.SOC_min) < float(ems.SOC_initial) <= float(pack.SOC_max):
        raise InputError(f"SOC_initial {ems.SOC_initial!r} lies outside the pack's window "
                         f"({float(pack.SOC_min):g}, {float(pack.SOC_max):g}]")
    if not float(pack.SOC_min) < float(ems.SOC_target) <= float(pack.SOC_max):
        raise InputError(f"SOC_target {ems.SOC_target!r} lies outside the pack's window "
                         f"({float(pack.SOC_min):g}, {float(pack.SOC_max):g}]")
    if not float(ems.ramp_W_per_s) > 0.0:
        raise InputError(f"ramp_W_per_s {ems.ramp_W_per_s!r} must be positive")
    wanted = f"{len(RAMP_NFC_PCT)} positive numbers (one per knot Nfc {list(RAMP_NFC_PCT)} %)"
    try:
        factor = np.asarray(ems.ramp_factor, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"ramp_factor {ems.ramp_factor!r} must be {wanted}") from None
    if factor.shape != (len(RAMP_NFC_PCT),) or not np.all(np.isfinite(factor) & (factor > 0.0)):
        raise InputError(f"ramp_factor {factor.tolist()!r} must be {wanted}")
    # one array whatever was given (a list would be another pytree: another compiled loop)
    return dataclasses.replace(ems, ramp_factor=factor)


def ems_init(ems: EMS, P_gen_bus_W) -> EMSState:
    """Both packs at rest at SOC_initial and the coolant's temperature; P_gen_bus_W (2,) the
    motors' demand at the inverters' input in the trimmed state, the generators' share
    there (the packs idle)."""
    return EMSState(pack=battery.rested_on_both_buses(ems.pack, ems.SOC_initial, ems.T_coolant_K),
                    P_gen_ref=jnp.asarray(P_gen_bus_W, dtype=float))


def pack_limits(ems: EMS, state: PackState):
    """The bus power each pack may give (≥ 0) and take (≥ 0) now [W]: the converter's
    rating, and the terminal power at the converter's pack-side current limit (discharging)
    or the cells' charge current (charging) through the pack's series resistance, faded
    out near the SOC window's ends (SOC_FADE)."""
    pack, conv = ems.pack, ems.converter
    E = pack.n_series * (battery.ocv(pack.cell, state.SOC) - jnp.sum(state.v_rc, axis=-1))
    R = pack.R0_ohm
    I_out = conv.I_pack_max_A
    # charging is held to the cells' charge rating, below their discharge one
    I_in = jnp.minimum(conv.I_pack_max_A, pack.n_parallel * pack.cell.I_charge_max_A)
    give = jnp.minimum(conv.P_rated_W, conv.eff * I_out * (E - I_out * R))
    take = jnp.minimum(conv.P_rated_W, I_in * (E + I_in * R) / conv.eff)
    above = jnp.clip((state.SOC - pack.SOC_min) / SOC_FADE, 0.0, 1.0)
    below = jnp.clip((pack.SOC_max - state.SOC) / SOC_FADE, 0.0, 1.0)
    return jnp.maximum(give, 0.0) * above, take * below


def generator_reference(ems: EMS, P_gen_ref, P_demand_bus_W, dt, Nfc_pct):
    """The generators' new share: the demand, risen by at most the ramp (ramp_W_per_s
    times ramp_factor at each GTF's sensed corrected fan speed Nfc_pct [%], held beyond
    the end knots) over dt since the last sample, followed at once when it falls."""
    factor = jnp.interp(Nfc_pct, jnp.asarray(RAMP_NFC_PCT), jnp.asarray(ems.ramp_factor))
    return jnp.minimum(P_demand_bus_W, P_gen_ref + ems.ramp_W_per_s * factor * dt)


def battery_power(ems: EMS, state: EMSState, P_demand_bus_W, P_gen_ref, connected, pla_deg):
    """Each pack's bus power [W] (positive: to the bus): the demand beyond the generators'
    share within what the pack may give; else, at low power, a recharge towards SOC_target
    within what it may take; nothing on an open string. Not scaled by `connected`: the
    plant scales what it is handed (network.string_solution), and `pack_step` is handed
    what the plant delivered."""
    give, take = pack_limits(ems, state.pack)
    short = P_demand_bus_W - P_gen_ref
    discharge = jnp.clip(short, 0.0, give)
    low_power = jnp.where(jnp.asarray(pla_deg) <= ems.pla_recharge_max_deg, 1.0, 0.0)
    want = jnp.clip((ems.SOC_target - state.pack.SOC) / SOC_FADE, 0.0, 1.0) * ems.recharge_W
    recharge = low_power * jnp.minimum(want, take)
    return jnp.where(connected > 0.0, jnp.where(short > 0.0, discharge, -recharge), 0.0)


def pack_step(ems: EMS, state: EMSState, P_bus_W, P_gen_ref, dt):
    """Advance both packs one sample at bus power P_bus_W (2,) held over it (what the plant
    delivered: the command times each string's `connected`): (new EMSState, BatteryRecord
    of the sample)."""
    pack = ems.pack

    def one(s: PackState, P_bus):
        P_pack = dcdc.pack_power(ems.converter, P_bus)
        I = battery.current_for_power(pack, s, P_pack)
        V = battery.terminal_voltage(pack, s, I)
        E = pack.n_series * battery.ocv(pack.cell, s.SOC)
        return battery.step(pack, s, I, ems.T_coolant_K, dt), (P_pack, I, V, E)

    new, (P_pack, I, V, E) = jax.vmap(one)(state.pack, P_bus_W)
    rec = BatteryRecord(P_bus=P_bus_W, P_pack=P_pack, I_pack=I, V_pack=V, OCV_pack=E, SOC=state.pack.SOC,
                        v_rc=state.pack.v_rc, T_cell=state.pack.T_cell_K, P_gen_ref=P_gen_ref)
    return EMSState(pack=new, P_gen_ref=P_gen_ref), rec
