"""Load levelling (issue 22): a battery on each DC bus under the EMS of control.ems, and
what it buys the FAA takeoff (paper §V.B.1's transient, PLA 51° → 80° at sea-level static).

Cases: both GTFs new and both at end of life, each flown without packs (the STARC-ABL as
published, its tail fan following the GTFs' measured speed), with the given pack on each
bus, and under the EMS's control law with no pack to give (its converter rated at zero:
the tail fan leading on its lever, held to the generators' schedule), which separates
what the control law changes from what the packs do. Reported per case: t95 of the total thrust, the lowest LPC and HPC stall margin
of either GTF after the step, the peak EGT, and the packs' peak power, SOC swing and
throughput. A sweep over the packs' power (at the given energy; the pack is sized by
whichever needs more cells, `electrical.battery.size_pack`) finds the smallest that gets
every case to 95 % thrust within REQUIRED_T95_S with both margins at REQUIRED_SM_PCT or
more; the sweep starts at no pack, so a system that needs none says so. Every run's
energy balance (studies.hybrid_energy) closes or the study says by how much.

The mass penalty of a pack is its cells' mass over the cells' share of the pack
(`size_pack`); beside it, the mass at the specific energies aviation studies assume for
a whole pack (ASSUMED_WH_PER_KG) for comparison: a power-sized pack of energy cells
weighs more than its energy alone suggests.

With `split`, the EMS's ramp factors optimized by gradient through the differentiable
loop (studies.hybrid_split) are flown as a fourth case beside the rule as designed.

Beside the takeoff: the cruise's string open and generator trip on the detailed model
with and without a pack on each rectifier link (studies.hybrid_faults), and the mission's
nominal case with and without the packs (studies.hybrid_mission).

What this can show: how the EMS rule trades the GTFs' load in a transient against the
packs, on this model's GTF dynamics and controller. What it cannot: the cells' ageing, a
pack's own thermal limits beyond the lumped model, a rule other than this one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from turboelectric.control.closed_loop import DT, RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, simulate_cases
from turboelectric.control.design import strongly_typed
from turboelectric.control.ems import EMS, ems_from_inputs
from turboelectric.electrical.battery import BatteryInputs
from turboelectric.errors import InputError
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.summary import Record
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.studies.hybrid_energy import energy_balance
from turboelectric.studies.hybrid_faults import fault_ride_through
from turboelectric.studies.hybrid_mission import fly_both, mission_figure, mission_summary
from turboelectric.studies.hybrid_split import (
    SPLIT_ITERATIONS,
    check_iterations,
    optimize_split,
    split_section,
    with_split,
)
from turboelectric.studies.hybrid_summary import (
    CaseMetrics,
    EMSSettings,
    HybridMission,
    HybridRequirements,
    HybridSummary,
    HybridTakeoff,
    HybridTakeoffs,
    PackSummary,
    PackSweepPoint,
    SmallestPack,
)
from turboelectric.studies.mission_profile import PROFILE_FILE, read_waypoints
from turboelectric.studies.runner import EGT_RAISE, study_setup
from turboelectric.studies.takeoff import rated_args, rated_thrust, summarize, takeoff_profile
from turboelectric.studies.takeoff_metrics import TakeoffMetrics
from turboelectric.studies.tune import pack_throughput_kWh

__all__ = ["TAKEOFF_CASES", "SWEEP_KW", "REQUIRED_T95_S", "REQUIRED_SM_PCT", "ASSUMED_WH_PER_KG",
           "with_packs", "case_metrics", "meets", "run_hybrid"]

TAKEOFF_CASES = ("new", "eol")
SWEEP_KW = (0.0, 100.0, 250.0, 500.0, 1000.0)  # each bus's pack power [kW]; 0: no pack
REQUIRED_T95_S = 3.0  # the paper's own result (under 3 s) as the requirement, inside the FAA's 5 s
REQUIRED_SM_PCT = 10.0  # [P §V.B.1] the stall margin the paper holds its LPC above
ASSUMED_WH_PER_KG = (150.0, 250.0)  # *assumed* whole-pack specific energies of aviation studies
SPLIT_BACKTRACKS = 6  # halvings of the optimized split toward the rule before the rule is kept


def with_packs(system, ctrl, inputs: BatteryInputs, **settings):
    """The controller with the EMS of `inputs`' packs (control.ems; None: no packs), its
    leaves strong so that every pack of a sweep flies one compiled loop."""
    ems = ems_from_inputs(inputs, system.string, **settings)
    return strongly_typed(ctrl if ems is None else dataclasses.replace(ctrl, ems=ems))


def case_metrics(metrics: TakeoffMetrics, result, ems: EMS | None) -> CaseMetrics:
    """One takeoff's figures: the total thrust's t95, the lower of the GTFs' margins, the
    higher peak EGT, and the packs' use."""
    m = {"t95_s": metrics.t95_s.total, "t95_tailfan_s": metrics.t95_s.tailfan,
         "t95_gtf_s": max(metrics.t95_s.GTF1, metrics.t95_s.GTF2),
         "SM_LPC_min_pct": min(metrics.SM_LPC_min_pct.values()),
         "SM_HPC_min_pct": min(metrics.SM_HPC_min_pct.values()),
         "EGT_max_K": max(metrics.EGT_max_K.values())}
    if ems is not None:
        b = result.records["battery"]
        P_bus, soc = np.asarray(b.P_bus), np.asarray(b.SOC)
        m.update({"pack_P_bus_max_kW": float(P_bus.max() / 1e3), "pack_P_bus_min_kW": float(P_bus.min() / 1e3),
                  "pack_SOC_min": float(soc.min()), "pack_SOC_last": float(soc[-1].min()),
                  "pack_I_max_A": float(np.asarray(b.I_pack).max()),
                  "pack_T_cell_max_K": float(np.asarray(b.T_cell).max()),
                  "pack_throughput_kWh": float(pack_throughput_kWh(result.records))})
    return CaseMetrics(**m)


def meets(m: CaseMetrics) -> bool:
    return m.t95_s < REQUIRED_T95_S and m.SM_LPC_min_pct >= REQUIRED_SM_PCT and m.SM_HPC_min_pct >= REQUIRED_SM_PCT


def _lowest_margin(cases: dict) -> float:
    """The lowest LPC or HPC stall margin of the cases' `case_metrics` [%]."""
    return min(min(m.SM_LPC_min_pct, m.SM_HPC_min_pct) for m in cases.values())


def _pack_summary(ems: EMS | None, inputs: BatteryInputs) -> PackSummary:
    if ems is None:
        return PackSummary(energy_kWh=0.0, power_kW=0.0, mass_kg_per_bus=0.0)
    p = ems.pack
    return PackSummary(
        energy_kWh=inputs.energy_kWh, power_kW=inputs.power_kW, n_series=float(p.n_series),
        n_parallel=float(p.n_parallel), nominal_energy_kWh=float(p.energy_Wh) / 1e3,
        usable_energy_kWh=float(p.usable_energy_Wh) / 1e3, mass_kg_per_bus=float(p.mass_kg),
        mass_kg_total=2 * float(p.mass_kg),
        mass_kg_total_at_assumed_Wh_per_kg={f"{w:g}": 2 * float(p.energy_Wh) / w for w in ASSUMED_WH_PER_KG})


def _fly(system, ctrl, say, label):
    say(f"takeoff {label}: cases {', '.join(TAKEOFF_CASES)}, side by side")
    return simulate_cases(system, ctrl, [takeoff_profile()] * len(TAKEOFF_CASES),
                          [system.health.pair(c) for c in TAKEOFF_CASES])


def _figures(folder: Path, without: dict, with_: dict, sweep: list, rated, optimized: dict | None = None) -> list[str]:
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    fig, axes = subplots(2, 2, figsize=(11.0, 7.6))
    for c, ls in zip(TAKEOFF_CASES, ("-", "--"), strict=True):
        for name, runs, color in (("without packs", without, "tab:blue"), ("with packs", with_, "tab:orange")):
            r = runs[c]
            t, g, tf = np.asarray(r.t), np.asarray(r.records["gtf"]), np.asarray(r.records["tailfan"])
            total = g[:, :, col["Fn"]].sum(1) + tf[:, tcol["Fn"]]
            axes[0, 0].plot(t, total / rated[2] * 100.0, ls=ls, color=color, label=f"{c}, {name}")
            axes[0, 1].plot(t, g[:, :, col["SM_LPC"]].min(1), ls=ls, color=color, label=f"{c}, {name}")
            if "battery" in r.records:
                b = r.records["battery"]
                axes[1, 0].plot(t, np.asarray(b.P_bus)[:, 0] / 1e3, ls=ls, color="tab:green", label=f"{c}: pack")
                axes[1, 0].plot(t, np.asarray(b.P_gen_ref)[:, 0] / 1e3, ls=ls, color="tab:gray",
                                label=f"{c}: generators' share")
        if optimized is not None:
            r = optimized[c]
            axes[1, 0].plot(np.asarray(r.t), np.asarray(r.records["battery"].P_bus)[:, 0] / 1e3, ls=ls,
                            color="tab:purple", label=f"{c}: pack, optimized split")
    axes[0, 0].axhline(95.0, color="0.4", ls=":", lw=1)
    axes[0, 0].set_ylabel("total thrust [% of rated]")
    axes[0, 1].axhline(REQUIRED_SM_PCT, color="tab:red", ls=":", lw=1)
    axes[0, 1].set_ylabel("lower GTF LPC stall margin [%]")
    axes[1, 0].set_ylabel("bus 1 power [kW]")
    for a in axes.flat[:3]:
        a.set_xlabel("time [s]")
    kw = [s.power_kW for s in sweep]
    ax2 = axes[1, 1].twinx()
    for c, ls in zip(TAKEOFF_CASES, ("-", "--"), strict=True):
        axes[1, 1].plot(kw, [s.cases[c].t95_s for s in sweep], "o" + ls, color="tab:blue", label=f"{c}: t95")
        ax2.plot(kw, [s.cases[c].SM_LPC_min_pct for s in sweep], "s" + ls, color="tab:orange",
                 label=f"{c}: LPC SM")
    axes[1, 1].axhline(REQUIRED_T95_S, color="tab:blue", ls=":", lw=1)
    ax2.axhline(REQUIRED_SM_PCT, color="tab:orange", ls=":", lw=1)
    axes[1, 1].set_xlabel("pack power per bus [kW]")
    axes[1, 1].set_ylabel("t95 of total thrust [s]")
    ax2.set_ylabel("lower LPC stall margin [%]")
    for a in axes.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax2.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save(fig, folder / "hybrid_takeoff.png")
    return ["hybrid_takeoff.png"]


def run_hybrid(out: Path, *, battery_kwh: float, battery_kw: float, cell_inputs: BatteryInputs | None = None,
               sweep_kw=SWEEP_KW, mission: bool = True, mission_profile=None, faults: bool = True,
               fault_duration_s: float | None = None, system=None, ctrl=None, egt_raise: float = EGT_RAISE,
               pybamm: bool = True, split: bool = True, split_iterations: int = SPLIT_ITERATIONS, progress=None,
               force: bool = False) -> HybridSummary:
    """The takeoff with and without the packs of battery_kwh [kW·h] and battery_kw [kW] on
    each bus (the rest of the packs' inputs, the cell among them, cell_inputs': default
    the embedded cell), the sweep over sweep_kw at battery_kwh (each power once, in
    ascending order), with `mission` the mission's nominal case both ways (studies.hybrid_mission; mission_profile a waypoint table, default the
    900 nmi one), with `faults` the cruise's string open and generator trip on the
    detailed model both ways (studies.hybrid_faults, each flown fault_duration_s, default
    the fault study's), every run's energy balance and (with pybamm, where PyBaMM is
    installed) the cell model against PyBaMM's, with `split` the split between packs and
    generators optimized by gradient (studies.hybrid_split, split_iterations of L-BFGS-B)
    and flown; figures, tables and summary.json into `out` (atomically). Returns the summary."""
    for name, v in (("battery_kwh", battery_kwh), ("battery_kw", battery_kw)):
        if not (np.isfinite(v) and v > 0.0):
            raise InputError(f"{name} = {v!r}: the packs need a positive, finite size (the run without them is "
                             "flown beside)")
    sweep_kw = tuple(sorted({float(k) for k in sweep_kw}))
    if any(not (np.isfinite(k) and k >= 0.0) for k in sweep_kw):
        raise InputError(f"sweep_kw {sweep_kw!r}: each pack power must be finite and 0 or more (0: no pack)")
    if split:
        check_iterations(split_iterations)
    wp = read_waypoints(PROFILE_FILE if mission_profile is None else mission_profile) if mission else None
    run = study_setup(out, system=system, ctrl=ctrl, egt_raise=egt_raise, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    rated = rated_thrust(system, ctrl)
    base = BatteryInputs() if cell_inputs is None else cell_inputs
    inputs = dataclasses.replace(base, energy_kWh=float(battery_kwh), power_kW=float(battery_kw))
    published = strongly_typed(ctrl)
    hybrid = with_packs(system, ctrl, inputs)

    def fly(c, label):
        runs = dict(zip(TAKEOFF_CASES, _fly(system, c, say, label), strict=True))
        metrics = {k: case_metrics(summarize(r, *rated_args(rated)), r, c.ems) for k, r in runs.items()}
        balance = {k: energy_balance(r, DT, c.ems) for k, r in runs.items()}
        return runs, metrics, balance

    without_runs, without, balance_without = fly(published, "without packs")
    with_runs, with_, balance_with = fly(hybrid, f"with {battery_kwh:g} kWh / {battery_kw:g} kW packs")
    # the EMS's control law with nothing to give: what the law alone changes
    unrated = dataclasses.replace(hybrid.ems, converter=dataclasses.replace(hybrid.ems.converter, P_rated_W=0.0))
    _, law_only, balance_law = fly(strongly_typed(dataclasses.replace(hybrid, ems=unrated)),
                                   "under the EMS's law with no pack to give")
    balances = {f"without_battery.{k}": v for k, v in balance_without.items()}
    balances.update({f"with_battery.{k}": v for k, v in balance_with.items()})
    balances.update({f"ems_law_without_pack.{k}": v for k, v in balance_law.items()})
    opt_runs, optimized, split_record = None, None, None
    if split:
        factors, split_record = optimize_split(system, hybrid, iterations=split_iterations, rated=rated, say=say)
        # The objective's penalty only approximates the stall-margin floor (a quadratic one
        # lets the optimum sit a hair below it): flown, the factors are pulled back toward
        # the rule's, their logarithms halved, until every case holds the floor, or the
        # rule's own worst margin where that is lower (the tuning does the same).
        start = np.asarray(hybrid.ems.ramp_factor, dtype=float)
        floor = min(REQUIRED_SM_PCT, _lowest_margin(with_))
        z, kept_rule = np.log(factors / start), False
        for backtracks in range(SPLIT_BACKTRACKS + 1):
            candidate = start * np.exp(z)
            opt_runs, optimized, bal = fly(strongly_typed(with_split(hybrid, candidate)), "with the optimized split")
            if _lowest_margin(optimized) >= floor:
                break
            z = 0.5 * z
        else:
            candidate, opt_runs, optimized, bal, kept_rule = start, with_runs, with_, balance_with, True
        balances.update({f"optimized_split.{k}": v for k, v in bal.items()})
        split_record = dataclasses.replace(split_record, ramp_factor=tuple(candidate.tolist()), backtracks=backtracks,
                                           kept_rule=kept_rule, SM_floor_flown_pct=floor)
    sweep = []
    for kw in sweep_kw:
        if kw == 0.0:
            metrics = without
        elif kw == float(battery_kw):
            metrics = with_
        else:
            c = with_packs(system, ctrl, dataclasses.replace(inputs, power_kW=kw))
            _, metrics, bal = fly(c, f"sweep {battery_kwh:g} kWh / {kw:g} kW")
            balances.update({f"sweep_{kw:g}kW.{k}": v for k, v in bal.items()})
        sweep.append(PackSweepPoint(energy_kWh=float(battery_kwh) if kw else 0.0, power_kW=kw, cases=metrics,
                                    meets=all(meets(m) for m in metrics.values())))
    flight = None
    if wp is not None:
        t, h, m_without, m_with = fly_both(system, published, hybrid, wp, say)
        flight = mission_summary(t, h, m_without, m_with, hybrid.ems,
                                 profile=str(PROFILE_FILE.name if mission_profile is None else mission_profile))
        balances.update({f"mission.{k}": v for k, v in flight.energy_balance.items()})
    ride = (fault_ride_through(system, ctrl, hybrid.ems.pack, float(hybrid.ems.converter.P_rated_W), say,
                               duration_s=fault_duration_s, SOC_initial=float(hybrid.ems.SOC_initial))
            if faults else None)
    sufficient = [s for s in sorted(sweep, key=lambda s: s.power_kW) if s.meets]
    worst = lambda cases, k, f: f(getattr(m, k) for m in cases.values())  # noqa: E731

    def takeoff(cases):
        return None if cases is None else HybridTakeoff(
            t95_s=worst(cases, "t95_s", max), SM_LPC_min_pct=worst(cases, "SM_LPC_min_pct", min),
            SM_HPC_min_pct=worst(cases, "SM_HPC_min_pct", min), EGT_max_K=worst(cases, "EGT_max_K", max), cases=cases)

    pybamm_err, pybamm_record = _pybamm(pybamm, say)
    summary = HybridSummary(
        pack=_pack_summary(hybrid.ems, inputs),
        takeoff=HybridTakeoffs(with_battery=takeoff(with_), without_battery=takeoff(without),
                               ems_law_without_pack=takeoff(law_only), optimized_split=takeoff(optimized)),
        requirements=HybridRequirements(t95_s_below=REQUIRED_T95_S, SM_min_pct=REQUIRED_SM_PCT),
        sweep=tuple(sweep),
        smallest_pack=SmallestPack(kWh=sufficient[0].energy_kWh if sufficient else None,
                                   kW=sufficient[0].power_kW if sufficient else None,
                                   without_battery_meets=all(meets(m) for m in without.values())),
        energy_balance=balances, energy_balance_rel_err=max(b.rel_err for b in balances.values()),
        mission=flight, faults=ride,
        ems=EMSSettings(**{k: float(getattr(hybrid.ems, k)) for k in ("ramp_W_per_s", "recharge_W", "SOC_initial",
                                                                       "SOC_target", "pla_recharge_max_deg")}),
        split=split_record, egt_raise=egt_raise, pybamm_voltage_max_err_pct=pybamm_err, pybamm=pybamm_record)
    with atomic_folder(out, force=force) as tmp:
        figs = _figures(tmp, without_runs, with_runs, sweep, rated, opt_runs)
        mission_section = []
        if flight is not None:
            m = flight
            mission_section = [{"title": f"Mission ({m.profile}), nominal case", "text": [_mission_text(m)],
                                "figures": [mission_figure(tmp, t, m_without, m_with)],
                                "tables": [[{"quantity": k, "value": v} for k, v in _flat(m).items()]]}]
        rows = [{"case": c, "packs": name, **{k: v for k, v in m.items() if not k.startswith("pack_")}}
                for name, cases in (("none", without), (f"{battery_kwh:g} kWh / {battery_kw:g} kW", with_),
                                    ("EMS law, none", law_only), ("optimized split", optimized or {}))
                for c, m in cases.items()]
        sweep_rows = [{"pack power per bus [kW]": s.power_kW,
                       **{f"{c} t95 [s]": s.cases[c].t95_s for c in TAKEOFF_CASES},
                       **{f"{c} min LPC SM [%]": s.cases[c].SM_LPC_min_pct for c in TAKEOFF_CASES},
                       "meets": s.meets} for s in sweep]
        if ride is not None:
            mission_section.append({"title": "Electrical faults at cruise demand (detailed model)",
                                    "text": [_fault_text(ride)], "tables": [[
                                        {"event": k, "packs": name.replace("_", " "),
                                         **{q: v for q, v in r.items() if not isinstance(v, tuple)}}
                                        for k, both in ride.items() for name, r in both.items()]]})
        if split_record is not None:
            mission_section.insert(0, split_section(summary))
        write_report(tmp, "Load levelling: a battery on each DC bus", [
            {"title": "FAA takeoff with and without packs", "text": [_text(summary)], "figures": figs,
             "tables": [rows, sweep_rows]}, *mission_section])
        write_json(tmp / "summary.json", summary)
    return summary


def _text(s: HybridSummary) -> str:
    w, wo, law = s.takeoff.with_battery, s.takeoff.without_battery, s.takeoff.ems_law_without_pack
    sp = s.smallest_pack
    found = ("no pack in the sweep meets them" if sp.kW is None else
             "the system without packs already meets them" if sp.kW == 0.0 else
             f"the smallest pack in the sweep that meets them is {sp.kWh:g} kWh / {sp.kW:g} kW per bus")
    return (f"Worst case of new and end-of-life engines: t95 of total thrust {wo.t95_s:.3f} s without packs, "
            f"{w.t95_s:.3f} s with them, {law.t95_s:.3f} s under the EMS's law with no pack to give (the "
            f"control law's share of the difference); lowest LPC stall margin {wo.SM_LPC_min_pct:.1f} %, "
            f"{w.SM_LPC_min_pct:.1f} % and {law.SM_LPC_min_pct:.1f} %. Requirements: t95 below "
            f"{REQUIRED_T95_S:g} s and both stall margins at {REQUIRED_SM_PCT:g} % or more; {found}. Energy balance "
            f"of every run (studies.hybrid_energy: what each balance can show): largest relative residual "
            f"{s.energy_balance_rel_err:.1e}.")


def _flat(m: HybridMission) -> dict:
    """The mission summary's numbers, one row each (its balances left to summary.json)."""
    rows = {}
    for k, v in m.items():
        if k in ("energy_balance", "profile"):
            continue
        if isinstance(v, Record):
            rows.update({f"{k} {kk}": vv for kk, vv in v.items()})
        else:
            rows[k] = v
    return rows


def _mission_text(m: HybridMission) -> str:
    f = m.fuel_burned_kg
    return (f"Fuel burned in the loop: {f.without_battery:.1f} kg without packs, {f.with_battery:.1f} kg with "
            f"them; the packs' {m.pack_mass_kg_total:.0f} kg cost about {m.pack_mass_fuel_kg:.1f} kg more at "
            f"an assumed {m.aircraft_mass_kg_assumed:.0f} kg take-off mass (Breguet, module notes of "
            f"studies.hybrid_mission): net {m.net_fuel_effect_kg:+.1f} kg ({m.net_fuel_effect_pct:+.2f} %). "
            f"SOC {m.SOC.start:.3f} at the start, {m.SOC.min:.3f} at its lowest, {m.SOC.end:.3f} at "
            f"the end ({m.SOC_deficit_kWh:.3f} kWh short of the start, not counted in the net effect); "
            f"{m.throughput_kWh:.2f} kWh through the packs.")


def _fault_text(ride: dict) -> str:
    parts = []
    for kind, r in ride.items():
        w, wo = r.with_battery, r.without_battery
        held = ("with no limit reached within the extrapolation's horizon" if not np.isfinite(w.ride_through_s)
                else f"for about {w.ride_through_s / 60:.1f} min at that power, until the "
                     f"{w.ride_through_limit} limit (an extrapolation from the run's end)")
        parts.append(f"{kind}: the fan keeps {wo.fan_power_kept_pct:.1f} % of its power without packs, "
                     f"{w.fan_power_kept_pct:.1f} % with them, string {w.carrying_string}'s pack carrying it "
                     + held)
    return "; ".join(parts) + ". The GTFs are held: the first seconds of the electrical system's response."


def _pybamm(wanted: bool, say):
    """PyBaMM's comparison where asked for and installed: (voltage max error [%] or None, details)."""
    if not wanted:
        return None, {"skipped": "not asked for"}
    try:
        from turboelectric.validation.battery_pybamm import compare_with_pybamm  # noqa: PLC0415 (optional PyBaMM)
    except ImportError as e:
        return None, {"skipped": f"PyBaMM is not installed ({e})"}
    say("the cell model against PyBaMM's Thevenin model")
    c = compare_with_pybamm()
    return c["voltage_max_err_pct"], c
