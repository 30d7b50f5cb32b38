"""The electrical faults at cruise demand (studies.electrical_faults: the detailed model,
the GTFs and the fan's inlet held) with and without a pack on each rectifier link
(electrical.detailed_battery): how much of its power the tail fan keeps, and for how long
the packs could hold it there.

Without packs a string that opens, or a generator that trips, leaves the other generator
at its current limit carrying both motors, and the fan settles below its power. With a
pack on each link, the healthy link's pack (string open) or the tripped string's own
(generator trip) takes over what its generator cannot give, through its droop. How long:
the energy left above the pack's SOC floor at the run's end over its power then
(`electrical_faults.ride_through`): an extrapolation at constant power, since the run
lasts seconds. What this cannot show: the engines' response (held here), a pack's
thermal limit over those minutes, or the converter's switching ripple.
"""

from __future__ import annotations

import numpy as np

from turboelectric.electrical.battery import EMS_SOC_INITIAL, Pack
from turboelectric.electrical.detailed_battery import detailed_battery
from turboelectric.studies.electrical_compare import detailed_system
from turboelectric.studies.electrical_faults import run_fault
from turboelectric.studies.hybrid_summary import FaultsBothWays, FaultWithPacks

__all__ = ["FAULT_KINDS", "FAULT_AT_S", "fault_ride_through"]

FAULT_KINDS = ("string-open", "generator-trip")
FAULT_AT_S = 0.5
_KEPT = ("fan_power_kept_pct", "fan_speed_kept_pct", "healthy_bus_excursion_pct", "motor_torque_dip_pct",
         "recovery_s", "fan_power_before_W", "healthy_bus_final_V")


def fault_ride_through(system, ctrl, pack: Pack, P_rated_W: float, say, kinds=FAULT_KINDS,
                       duration_s: float | None = None, SOC_initial: float = EMS_SOC_INITIAL
                       ) -> dict[str, FaultsBothWays]:
    """Each event (by kind) without and with the packs: each event on
    string 1 at FAULT_AT_S with `pack` behind a converter of P_rated_W [W] on each link,
    at SOC_initial [-], flown duration_s (default the fault study's)."""
    dsys = detailed_system(system, ctrl)
    bat = detailed_battery(pack, float(dsys.strings.voltage.V_ref[0]), P_rated_W, SOC_initial=SOC_initial)
    out = {}
    for kind in kinds:
        one = {}
        for name, b in (("without_battery", None), ("with_battery", bat)):
            say(f"fault {kind} on the detailed model, {name.replace('_', ' ')}")
            s = run_fault(system, ctrl, kind, FAULT_AT_S, dsys=dsys, duration_s=duration_s, battery=b).summary
            kept = {k: getattr(s, k) for k in _KEPT}
            if b is not None:
                # the pack that carries the event: the one giving the more power
                k = int(np.argmax(s.battery_P_pack_end_W))
                kept |= {"battery_P_end_W": s.battery_P_end_W, "battery_P_pack_end_W": s.battery_P_pack_end_W,
                         "battery_SOC_end": s.battery_SOC_end, "ride_through_s": s.battery_ride_through_s[k],
                         "ride_through_limit": s.battery_ride_through_limit[k], "carrying_string": k + 1}
            one[name] = FaultWithPacks(**kept)
        out[kind] = FaultsBothWays(**one)
    return out
