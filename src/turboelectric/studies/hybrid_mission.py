"""The mission with a battery on each DC bus (issue 22): the nominal case of the 900 nmi
mission (studies.mission: both GTFs new, the table's lever) flown without packs and with
them under the EMS rule (control.ems), side by side in the closed loop, and what the
packs cost and buy: fuel burned each way, the packs' SOC over the flight, their energy
throughput, and the fuel their mass costs.

The mass's fuel: the model flies the table's lever, not a thrust the aircraft's weight
asks for, so a heavier aircraft burns the same fuel here. Its cost is estimated outside
the loop by the Breguet range equation: at the same range, lift-to-drag ratio and TSFC the
fuel burned goes with the aircraft's mass at landing, so the packs' mass m_p adds
fuel · m_p / (m_landing) with m_landing = AIRCRAFT_MASS_KG − fuel (*assumed* take-off
mass: the paper gives none; a single-aisle of the STARC-ABL's 154 seats). The net effect
is the loop's fuel difference plus that estimate. A pack that ends the flight below its
starting SOC has lent the flight energy the fuel did not pay for: the summary gives the
SOC at landing and that energy (`SOC_deficit_kWh`, both packs, at their nominal voltage),
which the net effect does not convert to fuel (the EMS recharges at low power, in descent
and taxi, so it is small where the flight ends at idle).
"""

from __future__ import annotations

import numpy as np

from turboelectric.report.figures import save, subplots
from turboelectric.studies.hybrid_energy import energy_balance
from turboelectric.studies.hybrid_summary import HybridMission, MissionBalances, SOCRange, WithAndWithout
from turboelectric.studies.mission import fly_mission
from turboelectric.studies.mission_figures import mission_signals

__all__ = ["AIRCRAFT_MASS_KG", "fly_both", "mission_summary", "mission_figure"]

AIRCRAFT_MASS_KG = 65000.0  # *assumed* take-off mass (module notes)


def fly_both(system, published, hybrid, wp, say):
    """The nominal case without packs (on `published`) and with them (on `hybrid`): (t, h,
    without, with), each a ClosedLoopResult with its strings' flows."""
    runs = {}
    for name, c in (("without", published), ("with", hybrid)):
        say(f"mission, nominal case, {name} packs")
        t, h, results, _ = fly_mission(system, c, wp, cases=("nominal",),
                                       progress=lambda k, n, name=name: say(
                                           f"mission {name} packs: {100 * k / n:.0f} % of the flight flown"))
        runs[name] = results["nominal"]
    return t, h, runs["without"], runs["with"]


def mission_summary(t, h, without, with_, ems, profile: str | None = None) -> HybridMission:
    """Fuel each way, the packs' use and mass, the net fuel effect, both runs' energy
    balance (module notes)."""
    fuel = {name: float(np.sum(mission_signals(r)["Wf_kg_s"] * h)) for name, r in (("without", without),
                                                                                      ("with", with_))}
    b = with_.records["battery"]
    soc, P_pack = np.asarray(b.SOC), np.asarray(b.P_pack)
    mass = 2.0 * float(ems.pack.mass_kg)
    landing = AIRCRAFT_MASS_KG - fuel["with"]
    mass_fuel = fuel["with"] * mass / landing
    return HybridMission(
        fuel_burned_kg=WithAndWithout(without_battery=fuel["without"], with_battery=fuel["with"]),
        fuel_change_in_loop_kg=fuel["with"] - fuel["without"],
        pack_mass_kg_total=mass,
        aircraft_mass_kg_assumed=AIRCRAFT_MASS_KG,
        pack_mass_fuel_kg=mass_fuel,
        net_fuel_effect_kg=fuel["with"] - fuel["without"] + mass_fuel,
        net_fuel_effect_pct=100.0 * (fuel["with"] - fuel["without"] + mass_fuel) / fuel["without"],
        SOC=SOCRange(start=float(soc[0].min()), min=float(soc.min()), max=float(soc.max()), end=float(soc[-1].min())),
        SOC_deficit_kWh=float(np.sum(soc[0] - soc[-1]) * float(ems.pack.energy_Wh) / 1e3),
        throughput_kWh=float(np.sum(np.abs(P_pack) * h[:, None]) / 3.6e6),
        discharged_kWh=float(np.sum(np.maximum(P_pack, 0.0) * h[:, None]) / 3.6e6),
        charged_kWh=float(np.sum(np.maximum(-P_pack, 0.0) * h[:, None]) / 3.6e6),
        energy_balance=MissionBalances(without_battery=energy_balance(without, h),
                                       with_battery=energy_balance(with_, h, ems)),
        profile=profile)


def mission_figure(folder, t, without, with_) -> str:
    b = with_.records["battery"]
    fig, (a1, a2, a3) = subplots(3, 1, figsize=(9.0, 8.0), sharex=True)
    minutes = np.asarray(t) / 60.0
    a1.plot(minutes, np.asarray(b.SOC)[:, 0], label="bus 1")
    a1.set_ylabel("pack SOC [-]")
    a2.plot(minutes, np.asarray(b.P_bus)[:, 0] / 1e3, label="pack into bus 1")
    a2.set_ylabel("power [kW]")
    for name, r in (("without packs", without), ("with packs", with_)):
        a3.plot(minutes, mission_signals(r)["Wf_kg_s"], label=name, lw=1)
    a3.set_ylabel("fuel flow, both GTFs [kg/s]")
    a3.set_xlabel("time [min]")
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    save(fig, folder / "hybrid_mission.png")
    return "hybrid_mission.png"
