"""FAA takeoff transient (paper §V.B.1, Fig. 12): sea-level static, PLA 51° → 80° at t = 1 s.

The FAA rule (14 CFR 33.73): from flight idle to 95 % of rated takeoff thrust within 5 s.
Rated takeoff thrust here is the steady thrust of the all-new system at PLA 80° at sea-level
static: the requirement an end-of-life engine must still meet.

Cases: GTF1 new + GTF2 end of life (the paper's Fig. 12), both new, both end of life.
Reported per case: t95_s of each GTF and of the total thrust (the tail fan's too), the
minimum LPC, HPC and fan stall margins after the step (both GTFs and the tail fan), the
peak EGT, the peak of each FADEC maximum as a share of its limit, and which regulators
took control, with their time spans.

The paper's two findings, each run on the Fig. 12 case beside the cases above (`findings`
in the summary):
- EGT. With the EGT limit as designed, the end-of-life engine runs into it during the
  acceleration and its thrust stays short of 95 % of rated; the paper then raises the
  limit 5 % for its later studies. The cases above run on the raised limit
  (`egt_raise`, default 0.05); the finding reruns the Fig. 12 case on the designed one.
- LPC stall margin. The paper's LPC margin dips below 10 % right after the step, and it
  opens the VBV 10 % at idle. The cases above run on the designed schedule (that opening
  and the stall-margin floor of `control.schedules`); the finding reruns the Fig. 12 case
  with the VBV on its baseline rule alone (`baseline_vbv`), everything else the same
  (gains designed on the scheduled bleed); the summary's `findings` give its minimum LPC
  and HPC margins, the report's findings figure where in the run they fall (right after
  the step, as in the paper, or near full power, where the baseline rule has the valve
  shut). The schedule's floor, not the idle opening, is what holds ours above 10 % near
  full power (module notes of `control.schedules`).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import (
    ACTIVE_NAMES,
    DT,
    RECORDED,
    RECORDED_COLUMN,
    TAILFAN_RECORDED,
    TAILFAN_RECORDED_COLUMN,
    constant_profile,
    simulate_cases,
    simulate_closed_loop,
    trim,
)
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG
from turboelectric.errors import InputError
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.names import GTF_SIGNALS, TAILFAN_SIGNALS
from turboelectric.report.summary import PerGTF
from turboelectric.report.writer import atomic_folder, jsonable, write_json  # noqa: F401  (the studies' JSON writers)
from turboelectric.studies.runner import EGT_RAISE, study_setup
from turboelectric.studies.takeoff_metrics import (
    STEP_TIME_S,
    EGTDesignedLimit,
    TakeoffFindings,
    TakeoffSummary,
    VBVBaselineRule,
    summarize,
)
from turboelectric.systems.operating import baseline_VBV
from turboelectric.systems.parameters import HEALTH_PAIRS

DURATION_S = 10.0
CASES = tuple(HEALTH_PAIRS)  # each flies the system's healths: STARCDesign.health.pair(case)


def takeoff_profile(duration_s=DURATION_S, step_time_s=STEP_TIME_S, pla_from=PLA_IDLE_DEG, pla_to=PLA_MAX_DEG,
                    alt_m=0.0, mach=0.0, dT_isa=0.0):
    n = int(round(duration_s / DT))
    p = constant_profile(n, alt_m=alt_m, mach=mach, dT_isa=dT_isa, pla_deg=pla_from)
    t = DT * np.arange(n)
    return p.__class__(**{**p.__dict__, "pla_deg": jnp.where(jnp.asarray(t) >= step_time_s, pla_to, pla_from)})


def rated_thrust(system, ctrl):
    """Steady thrust of the all-new system at PLA 80° at sea-level static: (per GTF, tail
    fan, total) [N]."""
    _, _, ss = trim(system, ctrl, takeoff_profile(duration_s=2 * DT, step_time_s=0.0, pla_from=PLA_MAX_DEG))
    o = ss.outputs
    return float(o.gtf1.Fn), float(o.tailfan.Fn), float(o.Fn_total)


def baseline_vbv(ctrl):
    """The controller with its VBV table replaced by the baseline rule alone (no idle
    opening, no LPC stall-margin floor); everything else unchanged."""
    sc = ctrl.schedules
    rule = baseline_VBV(sc.nfc_pct[None, None, :], sc.mach[:, :, None])
    return dataclasses.replace(ctrl, schedules=dataclasses.replace(sc, VBV=jnp.broadcast_to(rule, sc.VBV.shape)))


def designed_egt_limit(ctrl, egt_raise):
    """The controller with its EGT limit back at the designed value (the raise undone)."""
    lim = ctrl.gtf_limits
    return dataclasses.replace(ctrl, gtf_limits=dataclasses.replace(lim, EGT_max=lim.EGT_max / (1.0 + egt_raise)))


def findings(system, ctrl, rated, egt_raise, *, say=lambda s: None):
    """The paper's two takeoff findings on the Fig. 12 case (module notes): (summary, results)."""
    health = system.health.pair("mixed")
    say("finding: EGT limit as designed")
    egt = simulate_closed_loop(system, designed_egt_limit(ctrl, egt_raise), takeoff_profile(), health=health)
    say("finding: VBV on the baseline rule")
    vbv = simulate_closed_loop(system, baseline_vbv(ctrl), takeoff_profile(), health=health)
    se, sv = summarize(egt, *rated_args(rated)), summarize(vbv, *rated_args(rated))
    egt_max = float(np.asarray(designed_egt_limit(ctrl, egt_raise).gtf_limits.EGT_max)[1])
    last = np.asarray(egt.records["active"])[-1]
    summary = TakeoffFindings(
        EGT_designed_limit=EGTDesignedLimit(
            EGT_limit_K=egt_max, egt_raise_undone_fraction=egt_raise,
            EGT_regulator_in_control=PerGTF(*(any(sp.regulator == "EGT_max" for sp in spans)
                                              for spans in se.limits_active.values())),
            # in control at the end: holding the engine below its commanded speed (an EGT
            # loop that only paces the fuel on the way up lets go once the engine settles)
            EGT_regulator_holds_at_end=PerGTF(*(int(last[i]) == ACTIVE_NAMES.index("EGT_max") for i in range(2))),
            t95_s=se.t95_s, EGT_max_K=se.EGT_max_K, limits_active=se.limits_active),
        VBV_baseline_rule=VBVBaselineRule(SM_LPC_min_pct=sv.SM_LPC_min_pct, SM_HPC_min_pct=sv.SM_HPC_min_pct,
                                          t95_s=sv.t95_s))
    return summary, {"egt_designed": egt, "vbv_baseline": vbv}


def _findings_figure(folder: Path, results, reference, rated):
    col = RECORDED_COLUMN
    fig, (a1, a2) = subplots(1, 2, figsize=(11.0, 4.2))
    for name, res, ls in (("EGT limit raised 5 %", reference, "-"), ("EGT limit as designed", results["egt_designed"], "--")):
        t, g = np.asarray(res.t), np.asarray(res.records["gtf"])
        a1.plot(t, g[:, 1, col["Fn"]] / rated[0] * 100.0, ls=ls, label=f"GTF2 (end of life), {name}")
    a1.axhline(95.0, color="0.4", ls=":", lw=1)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("net thrust [% of rated]")
    a1.set_title("end-of-life engine on its EGT limit")
    for name, res, ls in (("VBV as scheduled", reference, "-"), ("VBV baseline rule", results["vbv_baseline"], "--")):
        t, g = np.asarray(res.t), np.asarray(res.records["gtf"])
        for i in range(2):
            a2.plot(t, g[:, i, col["SM_LPC"]], ls=ls, label=f"GTF{i + 1}, {name}")
    a2.axhline(10.0, color="tab:red", ls=":", lw=1)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("LPC stall margin [%]")
    a2.set_title("LPC stall margin: VBV schedule vs baseline rule")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    save(fig, folder / "takeoff_findings.png")
    return ["takeoff_findings.png"]


def _figures(folder: Path, name: str, result, rated, step_time_s=STEP_TIME_S):
    t = np.asarray(result.t)
    rec = {k: np.asarray(v) for k, v in result.records.items()}
    gtf = rec["gtf"]
    col = RECORDED_COLUMN
    fig, ax = subplots(figsize=(6.4, 4.4))
    ax.plot(t, gtf[:, 0, col["Fn"]] / 1e3, label="GTF1 Fn")
    ax.plot(t, gtf[:, 1, col["Fn"]] / 1e3, label="GTF2 Fn")
    ax.plot(t, rec["tailfan"][:, TAILFAN_RECORDED_COLUMN["Fn"]] / 1e3, label="tail fan Fn")
    ax.axhline(0.95 * rated[0] / 1e3, color="0.4", ls=":", lw=1, label="95 % rated (GTF)")
    ax.axvspan(step_time_s, step_time_s + 5.0, color="tab:green", alpha=0.08, label="FAA 5 s")
    ax2 = ax.twinx()
    ax2.plot(t, rec["Nfc_cmd"], color="tab:red", ls="--", lw=1, label="Nfc cmd (GTF)")
    ax2.plot(t, rec["Nc_cmd"], color="tab:purple", ls="--", lw=1, label="Nc cmd (tail fan)")
    ax2.set_ylabel("command [% of design speed]")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("net thrust [kN]")
    ax.set_title(f"FAA takeoff ({name}): thrust")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower right")
    fig.tight_layout()
    save(fig, folder / f"takeoff_{name}_thrust.png")
    fig, ax = subplots(figsize=(6.4, 4.4))
    for i in range(2):
        ax.plot(t, gtf[:, i, col["SM_LPC"]], label=f"GTF{i + 1} LPC SM")
        ax.plot(t, gtf[:, i, col["SM_HPC"]], ls="--", label=f"GTF{i + 1} HPC SM")
    ax.axhline(10.0, color="tab:red", lw=1, ls=":", label="10 % limit")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("stall margin [%]")
    ax.set_title(f"FAA takeoff ({name}): stall margins")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, folder / f"takeoff_{name}_stall_margin.png")
    return [f"takeoff_{name}_thrust.png", f"takeoff_{name}_stall_margin.png"]


def _timeseries_rows(result):
    t = np.asarray(result.t)
    rec = {k: np.asarray(v) for k, v in result.records.items()}
    rows = []
    for k in range(t.size):
        row = {"t_s": float(t[k]), "GTF_Nfc_cmd_pct": float(rec["Nfc_cmd"][k]),
               "tailfan_Nc_cmd_pct": float(rec["Nc_cmd"][k])}
        for i in range(2):
            for j, name in enumerate(RECORDED):
                out_name, scale = GTF_SIGNALS[name]
                row[f"GTF{i + 1}_{out_name}"] = float(rec["gtf"][k, i, j]) * scale
            row[f"GTF{i + 1}_regulator"] = ACTIVE_NAMES[int(rec["active"][k, i])]
        for j, name in enumerate(TAILFAN_RECORDED):
            out_name, scale = TAILFAN_SIGNALS[name]
            row[f"tailfan_{out_name}"] = float(rec["tailfan"][k, j]) * scale
        rows.append(row)
    return rows


def run_takeoff(out: Path, cases=("mixed", "new", "eol"), *, system=None, ctrl=None, egt_raise=EGT_RAISE,
                with_findings=True, progress=None, force: bool = False) -> TakeoffSummary:
    """Run the takeoff cases (and the paper's two findings) and write figures, time series
    and summary.json into `out` (atomically). Returns the summary. `ctrl`, a controller
    designed with the same `egt_raise`, skips the design."""
    for c in cases:
        if c not in CASES:
            raise InputError(f"takeoff case {c!r} is not one of {', '.join(CASES)}")
    run = study_setup(out, system=system, ctrl=ctrl, egt_raise=egt_raise, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    rated = rated_thrust(system, ctrl)
    say(f"takeoff cases {', '.join(cases)}, side by side")
    flown = simulate_cases(system, ctrl, [takeoff_profile()] * len(cases), [system.health.pair(c) for c in cases])
    results = dict(zip(cases, flown, strict=True))
    metrics = {c: summarize(res, *rated_args(rated), limits=ctrl.gtf_limits) for c, res in results.items()}
    extra, found = {}, None
    if with_findings:
        found, extra = findings(system, ctrl, rated, egt_raise, say=say)
        if "mixed" in results:
            reference, ref = results["mixed"], metrics["mixed"]
        else:
            reference = simulate_closed_loop(system, ctrl, takeoff_profile(), health=system.health.pair("mixed"))
            ref = summarize(reference, *rated_args(rated))
    with atomic_folder(out, force=force) as tmp:
        sections = []
        if with_findings:
            e, v = found.EGT_designed_limit, found.VBV_baseline_rule
            rows = [{"finding": "EoL GTF2 EGT regulator in control, designed limit",
                     "value": e.EGT_regulator_in_control.GTF2},
                    {"finding": "new GTF1 EGT regulator in control, designed limit",
                     "value": e.EGT_regulator_in_control.GTF1},
                    {"finding": "EGT regulator holding the engine at the end, designed limit: GTF1 / GTF2",
                     "value": " / ".join(str(h) for h in e.EGT_regulator_holds_at_end.values())},
                    {"finding": "EoL GTF2 t95, designed limit [s]", "value": e.t95_s.GTF2},
                    {"finding": "EoL GTF2 t95, limit raised 5 % [s]",
                     "value": ref.t95_s.GTF2}]
            rows += [{"finding": f"min LPC SM {g}, VBV baseline rule [%]", "value": x}
                     for g, x in v.SM_LPC_min_pct.items()]
            rows += [{"finding": f"min LPC SM {g}, VBV as scheduled [%]", "value": x}
                     for g, x in ref.SM_LPC_min_pct.items()]
            slow = e.t95_s.GTF2
            held = "; ".join(f"{g}: " + (", ".join(f"{sp.regulator} {sp.t_start_s:.2f}-{sp.t_end_s:.2f} s"
                                                   for sp in spans) or "the Nfc loop throughout")
                             for g, spans in ref.limits_active.items())
            pace = (f"Thrust: 95 % of rated thrust in {ref.t95_s.GTF1:.2f} s (new GTF1) and "
                    f"{ref.t95_s.GTF2:.2f} s (end-of-life GTF2) after the step, against the paper's under 3 s "
                    "and the FAA rule's 5 s. The regulators that took the fuel from the Nfc loop on the way up ("
                    f"{held}) set the pace: where it is the acceleration limiter (accel), t95 follows from our "
                    "assumed HP-spool acceleration limit (control.limits; the paper publishes no acceleration "
                    "schedule), not from the set-point gains.")
            text = ("EGT: with the limit as designed the end-of-life GTF2 "
                    + (f"reaches 95 % of rated thrust {slow:.2f} s after the step" if np.isfinite(slow)
                       else "never reaches 95 % of rated thrust: its EGT regulator holds it below")
                    + f", against {ref.t95_s.GTF2:.2f} s on the limit raised 5 % (the paper's handling, "
                    "which every other case here flies). LPC stall margin: on the VBV's baseline rule the margin of "
                    "this model does not dip right after the step as the paper's does; it rises at first and falls "
                    "as the engine nears full power, where the baseline rule has the valve shut, to "
                    f"{v.SM_LPC_min_pct.GTF1:.1f} % (new) and {v.SM_LPC_min_pct.GTF2:.1f} % (end of "
                    "life). What holds it above 10 % as scheduled "
                    f"({ref.SM_LPC_min_pct.GTF1:.1f} / {ref.SM_LPC_min_pct.GTF2:.1f} %) is the "
                    "schedule's stall-margin floor (control.schedules) more than the paper's 10 % idle opening, "
                    "which raises the margin at idle.")
            sections.append({"title": "The paper's two findings (Fig. 12 case)", "text": [pace, text],
                             "figures": _findings_figure(tmp, extra, reference, rated), "tables": [rows]})
        for c, res in results.items():
            figs = _figures(tmp, c, res, rated)
            rows = _timeseries_rows(res)
            with open(tmp / f"takeoff_{c}_timeseries.csv", "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
            s = metrics[c]
            sections.append({"title": f"Case {c}", "figures": figs,
                             "tables": [[{"quantity": f"t95 {k} [s]", "value": v} for k, v in s.t95_s.items()]
                                        + [{"quantity": f"min LPC SM {k} [%]", "value": v}
                                           for k, v in s.SM_LPC_min_pct.items()]
                                        + [{"quantity": f"min HPC SM {k} [%]", "value": v}
                                           for k, v in s.SM_HPC_min_pct.items()]
                                        + [{"quantity": f"min fan SM {k} [%]", "value": v}
                                           for k, v in s.SM_fan_min_pct.items()]
                                        + [{"quantity": f"max EGT {k} [K]", "value": v}
                                           for k, v in s.EGT_max_K.items()]
                                        + [{"quantity": f"peak {q} {k} [% of its limit]", "value": v}
                                           for k, use in s.limit_use_pct.items() for q, v in use.items()]]})
        summary = TakeoffSummary(cases=metrics, step_time_s=STEP_TIME_S, pla_deg=(PLA_IDLE_DEG, PLA_MAX_DEG),
                                 egt_raise=egt_raise, findings=found)
        write_report(tmp, "FAA takeoff transient (paper Fig. 12)", sections)
        write_json(tmp / "summary.json", summary)
    return summary


def rated_args(rated):
    gtf, tail, total = rated
    return gtf, total, tail
