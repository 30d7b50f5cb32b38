"""The main job: the paper's studies on the embedded STARC-ABL, in order, into one report.

Stages (STAGES): the GTF layer's steady results (design point, the 726-point steady
envelope new and end of life, the LP-extraction trend of Fig. 4); the steady-state match
against pyCycle (Table 1, A.1, Fig. A.1, from the committed cache checked fresh); the
controller design (Fig. 6–8: schedules, gains, margins, limits, and the controller file);
the FAA takeoff (Fig. 12); the detailed electrical model against the power flow on it
(Fig. 13); the envelope study on the PWLM (Fig. 10, 11); the power split
at cruise (Fig. 14); the 900 nmi mission (Fig. 15, 16). The front page puts our figure
next to the paper's for every finding and lists what we assumed where the paper is
silent; each study keeps its own page and data in a subfolder. The folder is written
atomically: a stage that fails leaves the previous report untouched.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from turboelectric.control import design
from turboelectric.control.controller_tables import system_fingerprint
from turboelectric.errors import InputError
from turboelectric.report.html import anchor, broken_links, write_report
from turboelectric.report.progress import collect_notes
from turboelectric.report.writer import atomic_folder, check_output, release_memory, write_json
from turboelectric.studies.controller import MARGINS_TITLE, run_controller
from turboelectric.studies.electrical_compare import run_electrical_compare
from turboelectric.studies.envelope_response import run_envelope_study
from turboelectric.studies.mission import run_mission
from turboelectric.studies.powersplit import run_powersplit
from turboelectric.studies.steady_stage import envelope_study, steady_stage
from turboelectric.studies.summary_types import PaperSummary
from turboelectric.studies.takeoff import EGT_RAISE, run_takeoff
from turboelectric.studies.validation_page import TITLE as VALIDATION_TITLE
from turboelectric.studies.validation_page import run_table1
from turboelectric.systems.defaults import default_system
from turboelectric.units import HP

STAGES = ("steady", "validation", "controller", "takeoff", "electrical", "envelope", "powersplit", "mission")
TABLE1_FINDING = "mean |difference| vs the truth model: core W / Pt / Tt, bypass W / Pt / Tt [%]"
# What the report rests on that the paper does not give (each module's notes say more).
ASSUMPTIONS = [
    ("GTF cycle", "NASA N+3 geared turbofan scaled so each GTF gives 80 % of takeoff and 55 % of top-of-climb thrust; "
                  "bypass ratio derived so the LPT can give 33 % of its power to the generator (SPEC 1.1)"),
    ("maps", "NASA's generic HBTF fan, LPC, HPC, HPT, LPT maps (R-line form), scaled at the design point"),
    ("envelope", "66 flight conditions, sea level to 40,000 ft, Mach 0 to 0.85, × 11 power settings 60-100 % Nfc "
                 "(the paper's Fig. 5 is not in its text)"),
    ("end of life", "health scalars of the order of C-MAPSS40k's end-of-life profile: compressors lose flow and "
                    "efficiency (HPC 0.96 / 0.97), turbines lose efficiency and gain flow (HPT 1.02 / 0.975); "
                    "a worn compressor's surge line stays the new one's in corrected flow (T-MATS moves it with "
                    "the flow scalar)"),
    ("tail fan", "BLI inlet recovery as a function of flight condition; motors 2.6 MW in all"),
    ("electrical", "power flow with the paper's Table 2 efficiencies: machines 0.96, converters 0.98, cable 0.996; "
                   "the detailed model's machines, bridges, links and loop gains sized from the ratings by stated "
                   "rules (electrical.machines, converters, drive_control, detailed)"),
    ("controller", "gains designed on the PWLM at 0.015 s; limits from the envelope (EGT raised 5 % after the "
                   "end-of-life takeoff, as the paper); VBV opened 10 % at idle; altitude idle raised where the "
                   "envelope's 60 % Nfc is not operable (LPC margin, EGT)"),
    ("cruise lever", "PLA 72° at cruise (about 89 % Nfc at 35,000 ft, M 0.78); the paper gives no cruise PLA"),
    ("mission", "the waypoint table data/mission_900nmi.csv (the paper's Fig. 15 is not in its text): taxi, "
                "takeoff at 80°, climb at 77°, cruise at 72°, idle descent; flown on time, no aircraft drag model; "
                "the deteriorated and optimized cases' levers trimmed to the nominal's steady thrust off the stops"),
]


def findings_rows(summary: PaperSummary) -> list[dict]:
    """Our figure next to the paper's for each finding the report reproduces, with a verdict.

    Each row: study, finding, ours, paper, criterion (the test of ours against the paper's
    figure), verdict ("agrees" where ours meets the criterion, "differs" where not) and, for
    a difference, verdict_href: the section of the study's own page whose text explains it
    (report.html makes the verdict that link). Ours agrees with a figure the paper gives as
    "about", "approximately" or "nearly" within ±50 % of it (`about`), with one it quotes to
    two digits within ±25 % (`quoted`), both with the same sign. A value the study never
    reached (inf in the summary, null in its JSON) meets no bound."""
    about, quoted = 0.5, 0.25
    # where each study's page explains its differences: (subfolder, that section's title)
    why = {"Table 1": ("validation", VALIDATION_TITLE), "Table A.1": ("validation", VALIDATION_TITLE),
           "controller": ("controller", MARGINS_TITLE),
           "envelope": ("envelope", "10 % PLA step at every envelope point (paper Fig. 10, 11)"),
           "electrical": ("electrical", "FAA takeoff"),
           "takeoff": ("takeoff", "The paper's two findings (Fig. 12 case)"),
           "power split": ("powersplit", "Thrust-matched sweep of the tail-fan lever"),
           "mission": ("mission", "Operability of the three cases")}
    rows = []

    def finite(x):
        return x is not None and bool(np.isfinite(x))

    def near(ours, paper, rel):
        return finite(ours) and ours * paper > 0 and abs(ours - paper) <= rel * abs(paper)

    def add(study, finding, ours, paper, criterion, ok):
        row = {"study": study, "finding": finding, "ours": ours, "paper": paper, "criterion": criterion,
               "verdict": "agrees" if ok else "differs"}
        if not ok:
            sub, title = why[study.split(" (")[0]]
            row["verdict_href"] = f"{sub}/index.html#{anchor(title)}"
        rows.append(row)

    v = summary.validation
    if v:
        def entries(t, paths):  # W, Pt, Tt of each path, in Table 1's order
            return [x for p in paths for x in (getattr(t, p) if p else t).values()]

        for study, t, theirs_of, paths, finding in (
                ("Table 1 (new)", v.new, v.new.paper, ("core", "bypass"), TABLE1_FINDING),
                ("Table 1 (end of life)", v.eol, v.eol.paper, ("core", "bypass"), TABLE1_FINDING),
                ("Table A.1 (tail fan)", v.tailfan, v.tailfan.paper, (None,), "mean |difference| W / Pt / Tt [%]")):
            theirs = entries(theirs_of, paths)
            worst = max(theirs)
            ours = [getattr(t, f"{q}_pct") for q in ("W", "Pt", "Tt")] if paths == (None,) else (
                entries(t, paths) if t.fresh else [])
            add(study, finding,
                " / ".join(f"{x:.2f}" for x in ours) if t.fresh else "pyCycle cache stale: not compared",
                " / ".join(f"{x:g}" for x in theirs), f"fresh cache and every entry <= {worst:g} % (the paper's largest)",
                t.fresh and all(x <= worst for x in ours))
    c = summary.controller
    if c:
        add("controller (§IV.B)", f"lowest gain / phase margin over the {c.points} PWLM nodes (python-control)",
            f"{c.GM_dB_min:.1f} dB / {c.PM_deg_min:.1f}°", f">= {c.requirement.GM_dB:g} dB / "
            f">= {c.requirement.PM_deg:g}°", "both met at every node",
            c.GM_dB_min >= c.requirement.GM_dB and c.PM_deg_min >= c.requirement.PM_deg)
    e = summary.envelope_response
    if e:
        r, n = e.rise_time_s, e.points
        over3, over5, never, low_hpc = (e.count_rise_over_3s, e.count_rise_over_5s, e.count_never_rising,
                                        e.count_SM_HPC_below_10pct)
        add("envelope (Fig. 10)", "rise time median / p95 / max [s]", f"{r.median:.2f} / {r.p95:.2f} / "
            + (f"{r.max:.2f}" if finite(r.max) else f"never for {never} points"), "most <= 3 s, all <= 5 s",
            "median <= 3 s and max <= 5 s", r.median <= 3.0 and finite(r.max) and r.max <= 5.0)
        add("envelope (Fig. 10)", "responses over 3 s / over 5 s", f"{over3} / {over5}", "few / 0",
            "none over 5 s", over5 == 0)
        paper_low = 5.0 * n / 726
        add("envelope (Fig. 11)", "minimum HPC SM below 10 %", f"{low_hpc} of {n}", "about 5 of 726",
            f"within ±{100 * about:.0f} % of 5 per 726 points", near(low_hpc, paper_low, about))
    el = summary.electrical_compare
    if el:
        lim_t, lim_s = el.paper.max_transient_diff_pct, el.paper.steady_diff_pct
        for d, label in ((el.generator_power, "generator"), (el.tailfan_required_power, "tail-fan required"),
                         (el.motor_power, "motor")):
            d_t, d_s = d.max_transient_diff_pct, d.steady_diff_pct
            add("electrical (Fig. 13)", f"{label} power, detailed vs power flow: max transient / steady [%]",
                f"{d_t:.2f} / {d_s:+.2f}", f"within {lim_t:g} / {lim_s:g}",
                f"max transient <= {lim_t:g} % and |steady| <= {lim_s:g} %",
                finite(d_t) and d_t <= lim_t and finite(d_s) and abs(d_s) <= lim_s)
    t = summary.takeoff
    if t:
        m = t.cases["mixed"]
        t95, lpc = m.t95_s, m.SM_LPC_min_pct
        egt, vbv = (t.findings.EGT_designed_limit, t.findings.VBV_baseline_rule) if t.findings else (None, None)
        add("takeoff (Fig. 12)", "t95 new GTF1 / end-of-life GTF2 [s]", f"{t95.GTF1:.2f} / {t95.GTF2:.2f}",
            "< 3 (rule: 5)", "both < 3 s", all(finite(x) and x < 3.0 for x in (t95.GTF1, t95.GTF2)))
        add("takeoff (Fig. 12)", "minimum LPC SM after the step, VBV as scheduled, new / end of life [%]",
            f"{lpc.GTF1:.1f} / {lpc.GTF2:.1f}", "held after the 10 % idle VBV opening",
            "both >= 10 %", min(lpc.GTF1, lpc.GTF2) >= 10.0)
        cases = t.cases
        if {"new", "eol"} <= set(cases):
            tn, te = cases["new"].t95_s, cases["eol"].t95_s
            every = [x for c in cases.values() for x in c.t95_s.values()]
            add("takeoff (Fig. 12)", "t95 both new / both end of life, GTF and total [s]",
                f"{tn.GTF1:.2f}, {tn.total:.2f} / {te.GTF1:.2f}, {te.total:.2f}", "< 3",
                "new GTF <= 2.0 s and every case, machine and total < 3 s",
                finite(tn.GTF1) and tn.GTF1 <= 2.0 and all(finite(x) and x < 3.0 for x in every))
        margins = {q: min(x for c in cases.values() for x in getattr(c, q).values())
                   for q in ("SM_LPC_min_pct", "SM_HPC_min_pct", "SM_fan_min_pct")}
        add("takeoff (Fig. 12)", "lowest LPC / HPC / fan SM after the step, every case, both GTFs and the tail "
            "fan [%]", " / ".join(f"{x:.1f}" for x in margins.values()), "LPC kept above 10 by the VBV opening",
            "all >= 10 %", min(margins.values()) >= 10.0)
        if vbv:
            base = vbv.SM_LPC_min_pct
            add("takeoff (Fig. 12)", "minimum LPC SM after the step, VBV on the baseline rule, new / end of life [%]",
                f"{base.GTF1:.1f} / {base.GTF2:.1f}", "below 10 at first", "either < 10 %",
                min(base.GTF1, base.GTF2) < 10.0)
        if egt:
            slow, in_control = egt.t95_s.GTF2, egt.EGT_regulator_in_control.GTF2
            add("takeoff (Fig. 12)", "end-of-life t95 on the designed EGT limit [s]",
                slow if finite(slow) else "never: held by the EGT regulator",
                "slowed by the EGT limiter: limit raised 5 %",
                "EGT regulator in control of GTF2 and t95 longer than on the raised limit",
                bool(in_control) and (not finite(slow) or slow > t95.GTF2))
    p = summary.powersplit
    if p:
        paper_of = {"nominal": ("about -0.5 % with about 200 hp less per string",
                                f"optimum TSFC change and extraction change each within ±{100 * about:.0f} % "
                                "of -0.5 % and -200 hp"),
                    "machines_0.98": ("about 2 % better",
                                      f"baseline TSFC vs nominal within ±{100 * about:.0f} % of -2 %"),
                    "end_of_life": ("about 5 % worse",
                                    f"baseline TSFC vs nominal within ±{100 * about:.0f} % of +5 %")}
        for case, (paper, criterion) in paper_of.items():
            for key, v in p.cases.get(case, {}).items():
                if not key.endswith(("0.75", "0.80")):
                    continue
                o, g, vs_nominal = v.optimum, v.gradient_optimum, v.baseline_TSFC_vs_nominal_pct
                hp = o.extraction_change_per_string_hp
                ours = (f"optimum {o.TSFC_change_pct:+.2f} % at tail fan {o.tailfan_offset_deg:+.0f}°, "
                        f"{hp:+.0f} hp ({hp * HP / 1e3:+.0f} kW) per string; baseline vs nominal {vs_nominal:+.2f} %")
                if g:
                    ours += f"; gradient optimum at {g.tailfan_offset_deg:+.2f}° ({g.TSFC_change_pct:+.2f} %)"
                ok = {"nominal": near(o.TSFC_change_pct, -0.5, about) and near(hp, -200.0, about),
                      "machines_0.98": near(vs_nominal, -2.0, about),
                      "end_of_life": near(vs_nominal, 5.0, about)}[case]
                add("power split (Fig. 14)", f"{case}, {key}", ours, paper, criterion, ok)
    mi = summary.mission
    if mi:
        c, paper = mi.cases, mi.paper
        for case, key, finding in (("optimized", "cruise_TSFC_change_pct", "optimized: cruise TSFC change [%]"),
                                   ("optimized", "power_extracted_cruise_change_pct",
                                    "optimized: cruise extraction change [%]"),
                                   ("deteriorated", "SM_HPC_mean_change_pct", "deteriorated: mean HPC SM change [%]"),
                                   ("deteriorated", "power_extracted_mean_change_pct",
                                    "deteriorated: mean extraction change [%]")):
            ours, theirs = getattr(c[case], key), getattr(getattr(paper, case), key)
            add("mission (Fig. 16)", finding, ours, theirs, f"within ±{100 * quoted:.0f} % of {theirs:g}",
                near(ours, theirs, quoted))
        violations = [len(c[k].limit_violations) for k in ("nominal", "deteriorated", "optimized")]
        add("mission (Fig. 16)", "limit violations (nominal / deteriorated / optimized)",
            " / ".join(str(k) for k in violations), "none", "0 in every case", sum(violations) == 0)
        tight = min(c, key=lambda k: c[k].SM_LPC_min_pct)
        idle = ("taxi-out", "taxi-in", "descent", "landing")
        add("mission (Fig. 16)", "tightest LPC SM [%] (case, phase)",
            f"{c[tight].SM_LPC_min_pct:.1f} ({tight}, {c[tight].SM_LPC_min_phase})", "near idle",
            f"in an idle phase ({', '.join(idle)})", c[tight].SM_LPC_min_phase in idle)
        d = c["deteriorated"]
        add("mission (Fig. 16)", "deteriorated: peak EGT / limit [K] (phase)",
            f"{d.EGT_max_K:.0f} / {d.EGT_limit_K:.0f} ({d.EGT_max_phase})",
            "nearly reached in the takeoff acceleration",
            "peak within 3 % below the limit (the regulators' 0.5 % overshoot allowed), in the takeoff phase",
            0.97 <= d.EGT_max_K / d.EGT_limit_K <= 1.005 and d.EGT_max_phase == "takeoff")
    return rows


def _study_figures(folder: Path, sub: str) -> list[str]:
    return sorted(f"{sub}/{p.name}" for p in (folder / sub).glob("*.png"))


def run_paper(out: Path, health: str = "new", *, system=None, ctrl=None, stages=None, progress=None,
              force: bool = False, validate_live: int = 0) -> PaperSummary:
    """Every study of the paper, in order, into one report folder `out`, written
    atomically: index.html (figures inline, our findings next to the paper's, the
    assumptions), one subfolder per study with its data (CSV) and its own page, and
    summary.json (each study's summary and the wall time of each stage).
    `system`/`ctrl`: reuse a built system and a controller designed with the EGT limit
    raised 5 % (tests do); `stages`: a subset of STAGES (default all); `progress(str)` is
    told each stage (e.g. a report.progress.StageLog); `force` replaces a previous report
    (report.writer.check_output). The model's notes met on the way (report.progress.
    collect_notes) are the summary's notes and a section of the front page. validate_live > 0
    adds that many live pyCycle points to the validation stage (turboelectric[validate])."""
    stages = STAGES if stages is None else tuple(stages)
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise InputError(f"paper stages {', '.join(unknown)} are not among {', '.join(STAGES)}")
    out = check_output(out, force=force)
    timings = {}
    summary = {}  # PaperSummary's fields, stage by stage
    say = progress or (lambda s: None)
    with atomic_folder(out, force=force) as folder, collect_notes() as notes:

        def stage(name, fn):
            say(name)
            t0 = time.perf_counter()
            result = fn()
            # Each stage compiles its own programs (hundreds of MB of code and embedded
            # tables each); held all at once they took a cold run to 7.1 GiB. A stage
            # hands on only small summaries, so dropping the compiled programs between
            # stages costs only the few a later stage shares (the steady trim), except
            # after the takeoff: the electrical comparison flies the same takeoff.
            if not (name == "takeoff" and "electrical" in stages):
                release_memory()
            timings[name] = time.perf_counter() - t0
            return result

        sections, envelopes = [], None
        if "steady" in stages:
            summary["steady"], steady_sections, envelopes = stage("steady", lambda: steady_stage(folder, health, say, system))
            summary["headline"] = summary["steady"].headline
            sections += steady_sections
        needs_ctrl = any(s in stages for s in ("takeoff", "electrical", "envelope", "powersplit", "mission"))
        if system is None and (needs_ctrl or "validation" in stages or "controller" in stages):
            system = default_system()
        if "validation" in stages:
            if envelopes is None:
                envelopes = {h: envelope_study(h, system)[0] for h in ("new", "eol")}
            summary["validation"] = stage("validation", lambda: run_table1(
                folder / "validation", envelopes, system.tailfan, live_points=validate_live, progress=say,
                system=system))
            sections.append({"title": VALIDATION_TITLE, "links": [("the comparison's own page",
                                                                   "validation/index.html")],
                             "figures": _study_figures(folder, "validation")})
        envelopes = None  # the 726-point results are not needed past here

        if ctrl is None and (needs_ctrl or "controller" in stages):
            # through its module, as studies.runner does: whoever replaces the design (a test,
            # a user's own) replaces it here too
            ctrl = stage("design", lambda: design.design_controller(system, egt_raise=EGT_RAISE, progress=say))
        if "controller" in stages:
            summary["controller"] = stage("controller", lambda: run_controller(
                folder / "controller", system=system, ctrl=ctrl, egt_raise=EGT_RAISE, progress=say))
            sections.append({"title": "Controller design (Fig. 6–8)",
                             "links": [("the design's own page, with its tables and the controller file",
                                        "controller/index.html")],
                             "figures": _study_figures(folder, "controller")})
        studies = (("takeoff", "FAA takeoff transient (Fig. 12)",
                    lambda: run_takeoff(folder / "takeoff", system=system, ctrl=ctrl, progress=say)),
                   ("electrical", "Detailed electrical model against the power flow (Fig. 13)",
                    lambda: run_electrical_compare(folder / "electrical", system=system, ctrl=ctrl, progress=say)),
                   ("envelope", "Envelope study on the PWLM (Fig. 10, 11)",
                    lambda: run_envelope_study(folder / "envelope", system=system, ctrl=ctrl, progress=say)),
                   ("powersplit", "Power split at cruise (Fig. 14)",
                    lambda: run_powersplit(folder / "powersplit", system=system, ctrl=ctrl, progress=say)),
                   ("mission", "900 nmi mission (Fig. 15, 16)",
                    lambda: run_mission(folder / "mission", system=system, ctrl=ctrl, progress=say)))
        keys = {"takeoff": "takeoff", "electrical": "electrical_compare", "envelope": "envelope_response", "powersplit": "powersplit", "mission": "mission"}
        for name, title, fn in studies:
            if name not in stages:
                continue
            summary[keys[name]] = stage(name, fn)
            sections.append({"title": title, "links": [("the study's own page, with its tables and data",
                                                         f"{name}/index.html")],
                             "figures": _study_figures(folder, name)})
        say("report")
        t0 = time.perf_counter()
        found = findings_rows(PaperSummary(**summary))
        assumptions = [{"what": k, "assumed": v} for k, v in ASSUMPTIONS]
        if system is not None and system_fingerprint(system) != system_fingerprint(default_system()):
            assumptions.append({"what": "system", "assumed": (
                "not the embedded STARC-ABL (a system file's): where a line above gives a value of the embedded "
                f"system, this run's system ({system_fingerprint(system)}) may give another")})
        agree = sum(r["verdict"] == "agrees" for r in found)
        front = [{"title": "Our figures next to the paper's", "id": "findings",
                  "text": f"{agree} of {len(found)} findings agree with the paper. A finding agrees "
                          "where ours meets the criterion beside it and differs where not; each difference links "
                          "to the paragraph of the study's page that explains it.",
                  "tables": [found]}] if found else []
        front.append({"title": "Assumptions (where the paper is silent)", "tables": [assumptions]})
        if notes:
            front.append({"title": "Model notes (limitations met in this run)",
                          "tables": [[{"note": n} for n in notes]]})
        index = write_report(folder, "turboelectric: the STARC-ABL studies of Chapman et al.", front + sections)

        broken = broken_links(index)
        if broken:
            raise ValueError(f"the front page links to what the study pages lack: {', '.join(broken)}")
        timings["report"] = time.perf_counter() - t0
        summary = PaperSummary(**summary, findings=found, assumptions=assumptions, notes=list(notes),
                               stage_wall_s=timings)
        write_json(folder / "summary.json", summary)
    return summary
