"""The controller design as a study (paper §IV, Fig. 6–8): what `control.design` built from
the plant, shown and checked, and saved as a file every other study can fly
(`--controller FILE`).

Shown: the power management (PLA → corrected-fan-speed demand with the altitude idle, and
the tail fan's speed command), the extraction and tail-fan power schedules (Fig. 7a, 7b),
the VBV and VAFN schedules, the set-point gains Kp, Ki over altitude × Mach × power, the
acceleration schedule with the stall-margin budget it spends, and every limit with the
rule it comes from.

Checked: the gain margin, phase margin and crossover of the set-point loop at every PWLM
node, read by python-control from the loop rebuilt in its own state-space algebra
(`gain_design.loop_report`) — independent of the design's own margin reading on its
frequency grid, not of the PWLM both use; so this checks the gains against the linear
models they were designed on (and the report's envelope and takeoff studies check them on
the nonlinear plant).

Saved: controller.toml and controller.npz (`control.tuning`, `control.controller_tables`):
the tables with the fingerprint of the system they were designed on.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.controller_tables import save_tables, system_fingerprint
from turboelectric.control.gain_design import loop_report
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, gtf_nfc_demand, tailfan_nc_command
from turboelectric.control.schedules import plot_schedules, schedule_table
from turboelectric.control.tuning import Tuning, write_controller_file
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.studies.runner import EGT_RAISE, study_setup
from turboelectric.studies.summary_types import (
    AccelerationSchedule,
    ControllerSummary,
    IdleToMax,
    MarginRequirement,
    Node,
    Range,
    Spread,
    TailfanLoops,
)
from turboelectric.studies.tables import write_rows
from turboelectric.systems.control_inputs import LimitMargins
from turboelectric.units import FT, RAD_S_TO_RPM, RPM

TABLES_FILE = "controller.npz"
CONTROLLER_FILE = "controller.toml"
GM_REQUIRED_DB = 6.0  # paper §IV.B
PM_REQUIRED_DEG = 60.0
POWER_LEVELS_SHOWN_PCT = (100.0, 80.0, 60.0)
MARGINS_TITLE = "Loop margins and crossover at every node"  # the report's findings link to it
CONDITIONS_SHOWN = ((0.0, 0.0), (0.0, 0.25), (20000.0, 0.6), (35000.0, 0.78), (40000.0, 0.85))

def _limit_rules(m: LimitMargins = LimitMargins()) -> dict:
    """{limit: (unit, the rule it comes from)}, the rule's numbers the margins `m` the
    controller was designed at (its system's, `STARCDesign.limits`)."""
    pct = lambda x: f"{100 * x:g} %"  # noqa: E731
    return {
        "N_L_max": ("rpm", f"{pct(m.speed_margin)} over the new engine's highest steady N_L in the 726-point "
                           "envelope"),
        "N_H_max": ("rpm", f"{pct(m.speed_margin)} over the highest steady N_H in the envelope"),
        "Ps3_max": ("Pa", f"{pct(m.Ps3_margin)} over the highest steady Ps3 in the envelope"),
        "Ps3_min": ("Pa", f"{pct(m.Ps3_min_fraction)} of the lowest steady Ps3 (combustor pressure floor)"),
        "EGT_max": ("K", f"{pct(m.EGT_margin)} over the new engine's EGT at sea-level static, maximum power, "
                         "times (1 + egt_raise)"),
        "RU_max": ("kg_s_per_Pa", f"{m.RU_band_high:g} × the envelope's highest steady Wf/Ps3 (rich blow-out side)"),
        "RU_min": ("kg_s_per_Pa", f"{m.RU_band_low:g} × the envelope's lowest steady Wf/Ps3 (lean flame-out side)"),
        "Ndot_max": ("rad_s2", f"fallback only: idle to maximum N_H at sea-level static in {m.t_accel_s:g} s; the "
                               "designed acceleration schedule replaces it (section below)"),
        "Ndot_min": ("rad_s2", f"maximum N_H back to idle at sea-level static in {m.t_decel_s:g} s (corrected, "
                               "Ndot/δ2)"),
        "Wf_min": ("kg_s", f"{m.Wf_min_fraction:g} × the envelope's lowest steady fuel flow (metering valve range)"),
        "Wf_max": ("kg_s", f"{m.Wf_max_factor:g} × the envelope's highest steady fuel flow"),
    }


TAILFAN_LIMIT_RULES = {
    "N_max": ("rpm", "the tail fan's mechanical speed limit (systems.tailfan_parameters)"),
    "torque_max": ("Nm", "rated motor power over the base speed, the fan's speed at sea-level static "
                         "maximum power"),
    "P_max": ("W", "the two motors' rating (electrical.network)"),
    "torque_min": ("Nm", "0: the motors only drive"),
}
SHOWN_UNIT = {"rpm": "rpm", "Pa": "Pa", "K": "K", "kg_s_per_Pa": "kg/(s·Pa)", "rad_s2": "rad/s²", "kg_s": "kg/s",
              "Nm": "N·m", "W": "W"}


def _node_rows(ctrl, report) -> list[dict]:
    pw = ctrl.pwlm
    alt, mach, power = (np.asarray(v) for v in (pw.alt_m, pw.mach, pw.power_pct))
    g = ctrl.gtf_gains
    Kp, Ki = np.asarray(g.Kp), np.asarray(g.Ki)
    rows = []
    for k, idx in enumerate(report.index):
        ia, im, ip = (int(i) for i in idx)
        rows.append({"alt_ft": float(alt[ia]) / FT, "mach": float(mach[ia, im]), "Nfc_pct": float(power[ip]),
                     "Kp_kg_s_per_pct": float(Kp[ia, im, ip]), "Ki_kg_s_per_pct_s": float(Ki[ia, im, ip]),
                     "GM_dB": float(report.gm_db[k]), "PM_deg": float(report.pm_deg[k]),
                     "crossover_rad_s": float(report.wc[k]), "phase_crossover_rad_s": float(report.w180[k]),
                     "design_GM_dB": float(np.asarray(g.gm_db)[ia, im, ip]),
                     "design_PM_deg": float(np.asarray(g.pm_deg)[ia, im, ip])})
    return rows


def _where(row) -> Node:
    return Node(alt_ft=row["alt_ft"], mach=row["mach"], Nfc_pct=row["Nfc_pct"])


def _shown(value, unit: str) -> float:
    """A limit in the unit the page and the JSON give it (speeds in rpm, the rest in SI)."""
    return value * (RAD_S_TO_RPM if unit == "rpm" else 1.0)


def _limit_rows(ctrl, margins: LimitMargins) -> list[dict]:
    rows = []
    lim = jax.tree_util.tree_map(lambda v: float(np.asarray(v)[0]), ctrl.gtf_limits)
    for name, (unit, rule) in _limit_rules(margins).items():
        v = _shown(getattr(lim, name), unit)
        rows.append({"what": f"GTF {name}", "value": f"{v:.6g} {SHOWN_UNIT[unit]}", "assumed": rule})
    tl = ctrl.tailfan_limits
    for name, (unit, rule) in TAILFAN_LIMIT_RULES.items():
        v = _shown(float(np.asarray(getattr(tl, name))), unit)
        rows.append({"what": f"tail fan {name}", "value": f"{v:.6g} {SHOWN_UNIT[unit]}", "assumed": rule})
    return rows


def _limits_json(ctrl) -> dict:
    lim = ctrl.gtf_limits
    out = {}
    for name, (unit, _) in _limit_rules().items():
        out[f"GTF_{name}_{unit}"] = _shown(float(np.asarray(getattr(lim, name))[0]), unit)
    for name, (unit, _) in TAILFAN_LIMIT_RULES.items():
        out[f"tailfan_{name}_{unit}"] = _shown(float(np.asarray(getattr(ctrl.tailfan_limits, name))), unit)
    return out


def _figures(folder: Path, ctrl, rows) -> list[str]:
    names = []
    plot_schedules(ctrl.schedules, folder / "fig7_extraction_and_tailfan_power.png")
    names.append("fig7_extraction_and_tailfan_power.png")

    pla = np.linspace(PLA_IDLE_DEG, PLA_MAX_DEG, 59)
    fig, (a1, a2) = subplots(1, 2, figsize=(10, 4))
    for alt_ft, mach in CONDITIONS_SHOWN:
        a, m = jnp.asarray(alt_ft * FT), jnp.asarray(mach)
        nfc = jax.vmap(lambda p, a=a, m=m: gtf_nfc_demand(ctrl.power, p, a, m))(jnp.asarray(pla))
        nc = jax.vmap(lambda p, a=a, m=m: tailfan_nc_command(ctrl.power, ctrl.schedules, p, a, m))(jnp.asarray(pla))
        label = f"{alt_ft:,.0f} ft, M {mach:.2f}"
        a1.plot(pla, np.asarray(nfc), label=label)
        a2.plot(pla, np.asarray(nc), label=label)
    a1.set_title("GTF: corrected fan speed demand (altitude idle included)")
    a1.set_ylabel("Nfc demand [%]")
    a2.set_title("tail fan: corrected speed command")
    a2.set_ylabel("Nc command [%]")
    for ax in (a1, a2):
        ax.set_xlabel("PLA [deg]")
        ax.grid(alpha=0.3)
    a1.legend(fontsize=7)
    fig.tight_layout()
    save(fig, folder / "power_management.png")
    names.append("power_management.png")

    sc = ctrl.schedules
    alts, machs, nfc = np.asarray(sc.alt_m) / FT, np.asarray(sc.mach), np.asarray(sc.nfc_pct)
    fig, axes = subplots(1, 3, figsize=(13, 4))
    for j, (name, label) in enumerate((("VBV", "VBV bleed fraction [-]"), ("VAFN", "GTF VAFN area ratio [-]"),
                                       ("tailfan_VAFN", "tail-fan VAFN area ratio [-]"))):
        table = np.asarray(getattr(sc, name))
        for alt_ft, mach in CONDITIONS_SHOWN:
            ia = int(np.argmin(np.abs(alts - alt_ft)))
            im = int(np.argmin(np.abs(machs[ia] - mach)))
            axes[j].plot(nfc, table[ia, im], marker="o", ms=3, label=f"{alts[ia]:,.0f} ft, M {machs[ia, im]:.2f}")
        axes[j].set_xlabel("Nfc [%]")
        axes[j].set_ylabel(label)
        axes[j].grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Variable geometry schedules (the stall-margin floors included)")
    fig.tight_layout()
    save(fig, folder / "vbv_vafn_schedules.png")
    names.append("vbv_vafn_schedules.png")

    r = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    fig, axes = subplots(2, len(POWER_LEVELS_SHOWN_PCT), figsize=(13, 7))
    for j, p in enumerate(POWER_LEVELS_SHOWN_PCT):
        sel = np.isclose(r["Nfc_pct"], p)
        for i, (key, label) in enumerate((("Kp_kg_s_per_pct", "Kp [kg/s per %]"),
                                          ("Ki_kg_s_per_pct_s", "Ki [kg/s per %·s]"))):
            s = axes[i, j].scatter(r["mach"][sel], r["alt_ft"][sel], c=r[key][sel], s=45, cmap="viridis")
            fig.colorbar(s, ax=axes[i, j], label=label)
            axes[i, j].set_title(f"{label.split(' ')[0]} at {p:.0f} % power")
            axes[i, j].set_xlabel("Mach [-]")
            axes[i, j].set_ylabel("altitude [ft]")
    fig.tight_layout()
    save(fig, folder / "gains.png")
    names.append("gains.png")

    fig, axes = subplots(2, 3, figsize=(13, 7))
    for j, (key, label, req) in enumerate((("GM_dB", "gain margin [dB]", GM_REQUIRED_DB),
                                           ("PM_deg", "phase margin [deg]", PM_REQUIRED_DEG),
                                           # the design places the gain crossover at one target wherever the
                                           # overshoot allows it, so the phase crossover is what varies
                                           ("phase_crossover_rad_s", "phase crossover [rad/s]", None))):
        # the map: the lowest margin (highest crossover) over the power settings of each condition
        conds = sorted({(a, m) for a, m in zip(r["alt_ft"], r["mach"], strict=True)})
        worst = [np.min(r[key][(r["alt_ft"] == a) & (r["mach"] == m)]) for a, m in conds]
        s = axes[0, j].scatter([m for _, m in conds], [a for a, _ in conds], c=worst, s=45, cmap="viridis")
        fig.colorbar(s, ax=axes[0, j], label=label)
        axes[0, j].set_title("lowest " + label.split(" [")[0] + " over power")
        axes[0, j].set_xlabel("Mach [-]")
        axes[0, j].set_ylabel("altitude [ft]")
        axes[1, j].hist(r[key], bins=30, color="C0")
        if req is not None:
            axes[1, j].axvline(req, color="tab:red", label=f"required {req:g}")
            axes[1, j].legend()
        axes[1, j].set_xlabel(label)
        axes[1, j].set_ylabel("PWLM nodes")
    fig.suptitle("Set-point loop at every PWLM node (python-control)")
    fig.tight_layout()
    save(fig, folder / "loop_margins.png")
    names.append("loop_margins.png")

    acc = ctrl.accel
    if acc is not None:
        knots, rates = np.asarray(acc.NHc_knots), np.asarray(acc.Ndot_corrected)
        frac = float(np.asarray(acc.budget_fraction))
        a_alts, a_machs = np.asarray(acc.alt_m) / FT, np.asarray(acc.mach)
        fig, ax = subplots(figsize=(7.5, 4.5))
        for c, (alt_ft, mach) in enumerate(CONDITIONS_SHOWN):
            ia = int(np.argmin(np.abs(a_alts - alt_ft)))
            im = int(np.argmin(np.abs(a_machs[ia] - mach)))
            label = f"{a_alts[ia]:,.0f} ft, M {a_machs[ia, im]:.2f}"
            ax.plot(knots[ia, im] / RPM, rates[ia, im] * float(np.asarray(acc.scale)), "-o", ms=3, color=f"C{c}",
                    label=label + " scheduled")
            ax.plot(knots[ia, im] / RPM, rates[ia, im] / frac, ":", color=f"C{c}")
        ax.set_xlabel("corrected HP spool speed N_H/√θ2 [rpm]")
        ax.set_ylabel("corrected acceleration Ndot/δ2 [rad/s²]")
        ax.set_title(f"Acceleration schedule (solid) and the HPC stall-margin budget to {float(acc.SM_floor_pct):g} % "
                     f"(dotted): {100 * frac:.0f} % spent", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        save(fig, folder / "acceleration_schedule.png")
        names.append("acceleration_schedule.png")
    return names



def controller_summary(ctrl, report, *, egt_raise=None, system=None) -> tuple[ControllerSummary, list[dict]]:
    """The summary of a designed controller and its per-node rows (python-control margins
    `report` of `gain_design.loop_report`); `egt_raise` and the `system` fingerprint it
    was designed with, where known."""
    rows = _node_rows(ctrl, report)
    gm = min(rows, key=lambda r: r["GM_dB"])
    pm = min(rows, key=lambda r: r["PM_deg"])
    wc = np.array([r["crossover_rad_s"] for r in rows])
    tf = ctrl.tailfan_gains.gains
    accel = None
    if ctrl.accel is not None:
        rates = np.asarray(ctrl.accel.Ndot_corrected) * float(np.asarray(ctrl.accel.scale))
        accel = AccelerationSchedule(
            Ndot_corrected_rad_s2=Range(min=float(rates.min()), max=float(rates.max())),
            sea_level_static_Ndot_corrected_rad_s2=IdleToMax(idle=float(rates[0, 0, 0]), max=float(rates[0, 0, -1])),
            SM_HPC_floor_pct=float(np.asarray(ctrl.accel.SM_floor_pct)),
            budget_fraction=float(np.asarray(ctrl.accel.budget_fraction)))
    summary = ControllerSummary(
        points=len(rows), GM_dB_min=gm["GM_dB"], GM_dB_min_at=_where(gm),
        PM_deg_min=pm["PM_deg"], PM_deg_min_at=_where(pm),
        crossover_rad_s=Spread(min=float(wc.min()), median=float(np.median(wc)), max=float(wc.max())),
        count_GM_below_6dB=int(sum(r["GM_dB"] < GM_REQUIRED_DB for r in rows)),
        count_PM_below_60deg=int(sum(r["PM_deg"] < PM_REQUIRED_DEG for r in rows)),
        requirement=MarginRequirement(GM_dB=GM_REQUIRED_DB, PM_deg=PM_REQUIRED_DEG),
        tailfan=TailfanLoops(nodes=int(np.size(tf.gm_db)), design_GM_dB_min=float(np.min(np.asarray(tf.gm_db))),
                             design_PM_deg_min=float(np.min(np.asarray(tf.pm_deg)))),
        limits=_limits_json(ctrl), acceleration_schedule=accel, egt_raise=egt_raise, system=system)
    return summary, rows


def run_controller(out: Path, *, system=None, ctrl=None, egt_raise=None, progress=None,
                   force: bool = False) -> ControllerSummary:
    """Design the controller (unless `ctrl` is given, designed with `egt_raise`), check
    its loops, and write the page, its tables (CSV) and the controller file into `out`
    (atomically). Returns the summary."""
    egt_raise = EGT_RAISE if egt_raise is None else egt_raise
    run = study_setup(out, system=system, ctrl=ctrl, egt_raise=egt_raise, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    say("loop margins at every PWLM node (python-control)")
    fingerprint = system_fingerprint(system)
    summary, rows = controller_summary(ctrl, loop_report(ctrl.gtf_gains, ctrl.pwlm), egt_raise=egt_raise,
                                       system=fingerprint)
    say("controller figures")
    with atomic_folder(out, force=force) as folder:
        figs = _figures(folder, ctrl, rows)
        write_rows(folder / "loop_margins.csv", rows)
        write_rows(folder / "schedules.csv", schedule_table(ctrl.schedules))
        save_tables(folder / TABLES_FILE, ctrl, fingerprint, egt_raise)
        write_controller_file(folder / CONTROLLER_FILE, Tuning(), egt_raise=egt_raise, tables=TABLES_FILE,
                              system=fingerprint, note="the designed controller (turboelectric controller); fly it "
                                                       "with --controller this-file")
        write_json(folder / "summary.json", summary)
        gm, pm, wc = summary.GM_dB_min_at, summary.PM_deg_min_at, summary.crossover_rad_s
        at = lambda w: f"{w.alt_ft:,.0f} ft, Mach {w.mach:.2f}, {w.Nfc_pct:.0f} % Nfc"  # noqa: E731
        sections = [
            {"title": "Power management (PLA to commands)",
             "text": "The lever maps linearly onto each flight condition's idle-to-maximum corrected fan speed; the "
                     "demand never falls below the altitude idle (the lowest setting from which every higher one "
                     "keeps the LPC, fan and HPC floors and the EGT limit in steady state). The tail fan's speed is "
                     "the schedule's at the GTFs' level.",
             "figures": ["power_management.png"]},
            {"title": "Extraction and tail-fan power schedules (Fig. 7a, 7b)",
             "text": "Each GTF's LP extraction and the tail fan's shaft power over corrected fan speed, at the lowest "
                     "(solid) and highest (dashed) Mach number of altitude rows. The full tables: schedules.csv.",
             "figures": ["fig7_extraction_and_tailfan_power.png", "vbv_vafn_schedules.png"]},
            {"title": "Set-point gains over altitude × Mach × power",
             "text": f"PI gains from fuel flow to corrected fan speed at the {summary.points} PWLM nodes, each "
                     "designed on its node's linear model for the crossover, margins and overshoot of the loop "
                     "specification (control.gain_design). Every node: loop_margins.csv.",
             "figures": ["gains.png"]},
            {"title": MARGINS_TITLE,
             "text": f"python-control, on the loop rebuilt in its own algebra (PI, fuel-valve lag, the sample "
                     f"delay as a Padé, the sensor lag): gain margin at least {summary.GM_dB_min:.1f} dB (at "
                     f"{at(gm)}), phase margin at least {summary.PM_deg_min:.1f}° (at {at(pm)}), against the "
                     f"paper's {GM_REQUIRED_DB:g} dB and {PM_REQUIRED_DEG:g}°; crossover {wc.min:.2f} / "
                     f"{wc.median:.2f} / {wc.max:.2f} rad/s (min / median / max). This checks the gains "
                     "against the linear models they were designed on, not against the nonlinear plant (the "
                     "takeoff and envelope studies do that). The tail fan's loops: gain margin at least "
                     f"{summary.tailfan.design_GM_dB_min:.1f} dB, phase margin at least "
                     f"{summary.tailfan.design_PM_deg_min:.1f}° at its {summary.tailfan.nodes} nodes "
                     "(the design's own reading).",
             "tables": [[{"quantity": k, "value": v} for k, v in (
                 ("GM_dB_min", summary.GM_dB_min), ("PM_deg_min", summary.PM_deg_min),
                 ("crossover_rad_s min", wc.min), ("crossover_rad_s median", wc.median),
                 ("crossover_rad_s max", wc.max), ("nodes below 6 dB", summary.count_GM_below_6dB),
                 ("nodes below 60°", summary.count_PM_below_60deg))]],
             "figures": ["loop_margins.png"]},
            {"title": "Limits and how each was derived",
             "text": "Every limit is derived from the new engine's steady envelope by the rule beside it "
                     "(control.limits); none is typed in.",
             "tables": [_limit_rows(ctrl, system.limits)]},
        ]
        if summary.acceleration_schedule is not None:
            a = summary.acceleration_schedule
            sections.append({
                "title": "Acceleration schedule and the stall-margin budget it spends",
                "text": f"The most corrected HP-spool acceleration the FADEC allows, on corrected HP speed and flight "
                        f"condition: {100 * a.budget_fraction:.0f} % of the smaller HPC stall-margin budget (to "
                        f"{a.SM_HPC_floor_pct:g} %) of the new and the end-of-life engine, read off the PWLM to "
                        f"first order (control.accel_design). At sea-level static it runs from "
                        f"{a.sea_level_static_Ndot_corrected_rad_s2.idle:.0f} rad/s² at idle to "
                        f"{a.sea_level_static_Ndot_corrected_rad_s2.max:.0f} rad/s² at maximum power.",
                "figures": ["acceleration_schedule.png"]})
        sections.append({
            "title": "The controller file",
            "text": f"{CONTROLLER_FILE} with its tables {TABLES_FILE}, designed on system {fingerprint}: any study "
                    f"flies it with --controller {CONTROLLER_FILE} (for example turboelectric takeoff --controller "
                    f"{out / CONTROLLER_FILE}), without designing again; the tables are refused for another "
                    "system."})
        assert all(f in figs for s in sections for f in s.get("figures", []))
        write_report(folder, "turboelectric: the designed controller (paper §IV, Fig. 6–8)", sections)
    return summary
