"""A battery on each rectifier-side DC link of the detailed model (issue 22): the pack
(electrical.battery) behind a half-bridge (electrical.dcdc's switching average with its
current loop), SI units.

The converter's current reference comes from a droop on its link's voltage: nothing while
the rectifier holds the link above V_droop_V, the pack-side current limit at V_droop_V −
band_V and below, linear between; the limit is the cells' continuous discharge current or
the converter's power rating at the pack's voltage, whichever is less. The converter boosts
the pack to the link, so the pack's highest voltage must stay below the droop's bottom. The rectifier regulates the link at its reference
(1 kV), above the droop, so in normal operation the pack idles; when the link sags (its
generator tripped, or a healthy generator at its current limit carrying both strings'
motors after the other string opened) the pack takes over what the generator cannot give,
and the link settles inside the droop band instead of falling into the motor drive's
derating (detailed.DERATE_FULL_PU and below). The band's bottom lies above that derating,
so a pack with the power keeps the motor at full torque. The droop needs no
communication with the rectifier: each pack reads only its own link.

Both strings' packs are alike (the leaves carry no string axis); their states do (2,).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.electrical import battery, dcdc
from turboelectric.electrical.battery import Pack, PackState
from turboelectric.electrical.dcdc import HalfBridge, HalfBridgeState
from turboelectric.errors import InputError

__all__ = ["DROOP_PU", "BAND_PU", "DetailedBattery", "DetailedBatteryState", "detailed_battery", "battery_initial",
           "battery_signals", "battery_derivatives"]

# *Assumed*: the droop starts 1.5 % under the link's reference and is fully on 2 % lower,
# inside the 95 % where the motor drives start to derate (detailed.DERATE_FULL_PU) with
# room for the cable's drop; the converter: its current loop at 200 Hz, its inductor 0.5
# mH with 10 mΩ conduction resistance (the loop's zero sits on that pole, so the loop is
# first order at its bandwidth whatever these are; they set the ripple, not modelled).
DROOP_PU = 0.985
BAND_PU = 0.02
BRIDGE_L_H = 0.5e-3
BRIDGE_R_OHM = 0.01
BRIDGE_BANDWIDTH_RAD_S = 2.0 * jnp.pi * 200.0


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedBattery:
    """The pack and its converter on each link: P_rated_W [W] the converter's rating,
    V_droop_V [V] and band_V [V] of the droop, SOC_initial [-], T_coolant_K [K]."""

    pack: Pack
    bridge: HalfBridge
    P_rated_W: float
    V_droop_V: float
    band_V: float
    SOC_initial: float = battery.EMS_SOC_INITIAL
    T_coolant_K: float = 298.15


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedBatteryState:
    """Each link's pack (PackState, leaves (2, ...)) and converter (HalfBridgeState, (2,))."""

    pack: PackState
    bridge: HalfBridgeState


def detailed_battery(pack: Pack, V_dc: float, P_rated_W: float, *, SOC_initial: float = battery.EMS_SOC_INITIAL,
                     droop_pu: float = DROOP_PU, band_pu: float = BAND_PU) -> DetailedBattery:
    """The pack `pack` on each link of a V_dc [V] bus behind a converter of P_rated_W [W]
    (module notes: the droop's and the converter's values). Refused (InputError) where the
    full pack's voltage reaches the droop's bottom: the boost could not hold its current."""
    V_full = float(pack.n_series) * float(pack.cell.V_max)
    V_floor = (droop_pu - band_pu) * V_dc
    if not V_full < V_floor:
        raise InputError(f"the pack's full voltage {V_full:.0f} V (n_series {float(pack.n_series):g} x cell V_max "
                         f"{float(pack.cell.V_max):g} V; [battery] V_pack_nominal sets n_series) reaches the droop's "
                         f"bottom {V_floor:.0f} V on the {V_dc:g} V bus: the converter boosts the pack to the bus, "
                         "so the pack must stay below it")
    I_max = float(pack.n_parallel) * float(pack.cell.I_discharge_max_A)
    bridge = HalfBridge(L_H=BRIDGE_L_H, R_ohm=BRIDGE_R_OHM, bandwidth_rad_s=float(BRIDGE_BANDWIDTH_RAD_S),
                        I_max_A=I_max)
    return DetailedBattery(pack=pack, bridge=bridge, P_rated_W=float(P_rated_W), V_droop_V=droop_pu * V_dc,
                           band_V=band_pu * V_dc, SOC_initial=SOC_initial)


def battery_initial(bat: DetailedBattery) -> DetailedBatteryState:
    """Both packs at rest at SOC_initial and the coolant's temperature, no current."""
    return DetailedBatteryState(pack=battery.rested_on_both_buses(bat.pack, bat.SOC_initial, bat.T_coolant_K),
                                bridge=HalfBridgeState(i_L=jnp.zeros(2), integral=jnp.zeros(2)))


def battery_signals(bat: DetailedBattery, x: DetailedBatteryState, V_link):
    """At link voltages V_link (2,): the droop's current reference, the pack's terminal
    voltage and the current into each link [A, V, A]."""
    def one(ps, hs, v_link):
        v_pack = battery.terminal_voltage(bat.pack, ps, hs.i_L)
        # the rating as a pack-side current at the pack's voltage now
        limit = jnp.minimum(bat.bridge.I_max_A, bat.P_rated_W / jnp.maximum(v_pack, 1.0))
        i_ref = limit * jnp.clip((bat.V_droop_V - v_link) / bat.band_V, 0.0, 1.0)
        return i_ref, v_pack, dcdc.bus_current(bat.bridge, hs, i_ref, v_pack, v_link)

    return jax.vmap(one)(x.pack, x.bridge, V_link)


def battery_derivatives(bat: DetailedBattery, x: DetailedBatteryState, V_link):
    """(d state / dt, the current each converter puts into its link [A])."""
    i_ref, v_pack, i_bus = battery_signals(bat, x, V_link)

    def one(ps, hs, i_ref, v_pack, v_link):
        return (battery.derivatives(bat.pack, ps, hs.i_L, bat.T_coolant_K),
                dcdc.derivatives(bat.bridge, hs, i_ref, v_pack, v_link))

    dpack, dbridge = jax.vmap(one)(x.pack, x.bridge, i_ref, v_pack, V_link)
    return DetailedBatteryState(pack=dpack, bridge=dbridge), i_bus
