"""The 900 nmi mission (paper §V.E, Fig. 15, 16): the whole flight, closed loop, on the
nonlinear model, for three cases flown side by side.

Cases:
- nominal: both GTFs new, flying the table's lever with its offsets zeroed;
- deteriorated: both GTFs at end of life, on an autothrottle: one lever offset on both
  levers (GTFs and tail fan) that gives the nominal propulsion system's steady total net
  thrust at each waypoint, since the aircraft needs that thrust to fly the same profile;
- optimized: both GTFs new, the power split changed at the cruise point: the table's
  tail-fan offset (paper: −2° from about 50 min), the GTF lever trimmed to the nominal's
  thrust (the paper's "+2°" is the table's starting guess), the power-split study's
  constraint.
The trims (`lever_trims`) are steady solves at the waypoints, interpolated in time like
the table; they are made only where the table's lever is off its stops, so idle descents,
taxi and the takeoff at maximum fly the lever as written (a worn engine at maximum gives
less thrust, as it would). All three run on the controller designed with the EGT limit
raised 5 % (the paper's handling after the end-of-life takeoff). The three fly side by
side in the package's one compiled closed loop (control.closed_loop.run_cases, which the
takeoff has already compiled in a paper run): the cases are vmapped under one axis name,
so the chord solver refreshes one Jacobian for all of them whenever any needs it
(solvers.chord), and the mission costs about what one case costs.

The profile is a waypoint table (`data/mission_900nmi.csv`, or the user's with the same
columns): time, altitude, Mach, PLA, the GTF and tail-fan lever offsets, the phase name;
linear in time between waypoints. It is sampled at DT_COARSE = 0.05 s, and at the
controller's own 0.015 s for FINE_WINDOW_S after every waypoint where the lever starts to
move faster than FAST_LEVER_DEG_S (a takeoff slam). Why 0.05 s: on the FAA takeoff the
coarse step changes t95, peak EGT and the LPC margin by less than the fine step's own
quantization (tests/test_mission.py), while twice that step destabilizes the acceleration
regulator's integration. The controller's discrete filters are exact at any step; its
gains were designed at 0.015 s, and the long step costs phase only where nothing moves
fast.

Reported per case (`summary`):
- cruise_TSFC_change_pct: system TSFC (fuel of both GTFs / total net thrust, the tail
  fan's included) averaged over the cruise window against nominal. The cruise window is
  the cruise-phase samples where the table's offsets are on (the whole cruise phase if it
  has none), so each case is compared where the optimized one differs. The trims hold
  the window's thrust to the nominal's (cruise_Fn_change_pct shows how closely the loop
  meets the steady trims); the lever offsets flown are reported.
- SM_HPC_mean_change_pct, power_extracted_mean_change_pct: the flight-mean of the HPC
  stall margin (both GTFs) and of the total LP extraction (the energy extracted) against
  nominal; the cruise window's extraction change too (paper: −8.5 % optimized).
- limit_violations (`control.closed_loop.limit_violations`), SM_LPC_min_pct,
  SM_HPC_min_pct, EGT_max_K with where they occur, the time the LPC spends below the
  10 % design floor, fuel burned, still-air range.

Where ours differs from the paper, and why, is DIFFERENCES (also on the report's page,
with the figures of the default table beside the paper's): the deteriorated case's
autothrottle and the worn compressor's surge line held at the new one's
(components.compressor) set the signs of its margin and extraction changes, and our
assumed health scalars (which the paper does not publish) their size; the optimized
case's GTF lever is the thrust-matched trim, not the paper's +2°; the altitude idle
(control.power_management) keeps the end-of-life LPC off its surge line after the
top-of-descent chop.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from turboelectric.control.closed_loop import ClosedLoopError, check_closed_loop, limit_violations, run_cases, trim
from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, gtf_nfc_demand, tailfan_nc_command
from turboelectric.errors import ConvergenceError, InputError
from turboelectric.report.html import write_report
from turboelectric.report.writer import atomic_folder, release_memory, write_json
from turboelectric.studies.mission_figures import mission_signals, still_air_range_nmi, write_figures, write_timeseries
from turboelectric.studies.mission_profile import (  # noqa: F401
    COLUMNS,
    DT_COARSE,
    FAST_LEVER_DEG_S,
    FINE_WINDOW_S,
    PROFILE_FILE,
    ProfileError,
    Waypoints,
    mission_profile,
    phase_at,
    read_waypoints,  # (re-exported: the mission's table)
    sample_times,
)
from turboelectric.studies.powersplit import ScheduledPoint
from turboelectric.studies.runner import study_setup
from turboelectric.studies.summary_types_cruise import (
    DeterioratedPaper,
    LeverOffsets,
    MissionCase,
    MissionPaper,
    MissionSummary,
    OptimizedPaper,
    Record,
)

DIFFERENCES = (
    "Deteriorated case: it flies an autothrottle (one lever offset giving the nominal's steady thrust off the "
    "lever's stops), so it takes more power from its GTFs, as the paper's does; its HPC margin is measured "
    "against the new compressor's surge line (T-MATS moves the line with the flow scalar, which makes the worn "
    "HPC gain margin), and it loses less than the paper's 8.2 %: our assumed health gives the HPT 2 % more "
    "flow capacity, which lowers the HPC operating line. Optimized case: the table's -2 degree tail fan with the "
    "GTF lever trimmed to the nominal's thrust, the power-split study's constraint, rather than the paper's "
    "+2 degrees. Flight idle is raised at altitude where the envelope's 60 % Nfc has no LPC margin or too high "
    "an EGT.")

# case → (health of GTF1, GTF2 as the names of STARCDesign.health), lever rule (module notes)
CASES = {"nominal": (("new", "new"), "table"),
         "deteriorated": (("eol", "eol"), "autothrottle"),
         "optimized": (("new", "new"), "split")}
THRUST_MATCH_RTOL = 1e-6
_TRIM_ITERATIONS = 12

def _steady_thrust(point, ctrl, wp, i, pla_gtf, pla_tf):
    alt, mach = float(wp.alt_m[i]), float(wp.mach[i])
    nfc = float(gtf_nfc_demand(ctrl.power, pla_gtf, alt, mach))
    nc = float(tailfan_nc_command(ctrl.power, ctrl.schedules, pla_tf, alt, mach))
    return float(point(nfc, nc).outputs.Fn_total)


def lever_trims(system, ctrl, wp: Waypoints, rule: str, health) -> dict:
    """The lever offsets [deg] a case flies at each waypoint, by its rule (module notes):
    "table" none; "autothrottle" one offset on both levers that gives the nominal
    propulsion system's steady total net thrust; "split" the table's tail-fan offset with
    the GTF lever trimmed to that thrust, where the table has offsets. Trimmed only where
    the table's lever is off its stops (idle and maximum are not thrust targets); a trim
    the lever's maximum cuts short leaves the shortfall reported.
    Returns {"gtf_deg", "tailfan_deg", "thrust_shortfall_pct"} (arrays over waypoints)."""
    n = wp.t_s.size
    gtf, tf, short = np.zeros(n), np.zeros(n), np.zeros(n)
    if rule == "split":
        tf = wp.offset_tailfan_deg.copy()
    inside = (wp.pla_deg > PLA_IDLE_DEG + 1e-9) & (wp.pla_deg < PLA_MAX_DEG - 1e-9)
    if rule == "split":
        inside &= (np.abs(wp.offset_gtf_deg) + np.abs(wp.offset_tailfan_deg)) > 0
    if rule == "table" or not inside.any():
        return {"gtf_deg": gtf, "tailfan_deg": tf, "thrust_shortfall_pct": short}
    memo = {}
    for i in np.flatnonzero(inside):
        key = (wp.alt_m[i], wp.mach[i], wp.pla_deg[i], tf[i], wp.offset_gtf_deg[i])
        if key not in memo:
            memo[key] = _trim_one(system, ctrl, wp, i, rule, health, tf[i])
        gtf[i], short[i] = memo[key]
        if rule == "autothrottle":
            tf[i] = gtf[i]
    return {"gtf_deg": gtf, "tailfan_deg": tf, "thrust_shortfall_pct": short}


def _trim_one(system, ctrl, wp, i, rule, health, tf_offset):
    """(offset, shortfall %) at waypoint i: a secant on the offset, the lever clipped to its
    range."""
    pla = float(wp.pla_deg[i])
    alt, mach = float(wp.alt_m[i]), float(wp.mach[i])
    target = _steady_thrust(ScheduledPoint(system, ctrl, alt, mach, system.health.new), ctrl, wp, i, pla, pla)
    point = ScheduledPoint(system, ctrl, alt, mach, health)
    lo, hi = PLA_IDLE_DEG - pla, PLA_MAX_DEG - pla

    def miss(d):
        tf_lever = pla + (d if rule == "autothrottle" else tf_offset)
        return _steady_thrust(point, ctrl, wp, i, pla + d, tf_lever) / target - 1.0

    a = float(np.clip(wp.offset_gtf_deg[i] if rule == "split" else 0.0, lo, hi))
    fa = miss(a)
    b = float(np.clip(a + (0.5 if fa < 0.0 else -0.5), lo, hi))
    fb = miss(b)
    for _ in range(_TRIM_ITERATIONS):
        if abs(fb) <= THRUST_MATCH_RTOL or fb == fa:
            break
        a, fa, b = b, fb, float(np.clip(b - fb * (b - a) / (fb - fa), lo, hi))
        fb = miss(b)
        if b == hi and fb < 0.0:
            return b, -100.0 * fb  # short of thrust at the lever's maximum
    if abs(fb) > THRUST_MATCH_RTOL:
        raise ConvergenceError(f"mission waypoint {i + 1} (t {wp.t_s[i]:g} s): no lever offset within "
                               f"{lo:+.1f}..{hi:+.1f} deg matches the nominal thrust (off by {100 * fb:+.3g} %)")
    return b, 0.0


def fly_mission(system, ctrl, wp: Waypoints, cases=tuple(CASES), progress=None):
    """Find each case's lever offsets (`lever_trims`), trim it at the table's first row and
    fly them side by side in the package's closed loop (control.closed_loop.run_cases;
    progress(steps done, steps) after each call of it). Returns (t, h, {case: ClosedLoopResult},
    {case: lever_trims}); raises ClosedLoopError naming the case, the time and the
    residual if any case's flow balance fails."""
    for c in cases:
        if c not in CASES:
            raise InputError(f"mission case {c!r} is not one of {', '.join(CASES)}")
    t, h = sample_times(wp)
    levers = {c: lever_trims(system, ctrl, wp, CASES[c][1], system.health.named(CASES[c][0][0])) for c in cases}
    profiles = [mission_profile(wp, (levers[c]["gtf_deg"], levers[c]["tailfan_deg"]), t, h) for c in cases]
    trims = [trim(system, ctrl, p, tuple(system.health.named(k) for k in CASES[c][0]))[:2] for c, p in zip(cases, profiles)]
    # The trims' compiled steady solver is not needed again, and the loop's compilation is
    # the run's memory peak: 0.55 GB less with it dropped first (3.8 GB in all).
    release_memory()
    flown = run_cases(system, ctrl, [s for s, _ in trims], [b for _, b in trims], profiles, progress=progress)
    results = dict(zip(cases, flown, strict=True))
    for c, r in results.items():
        try:
            check_closed_loop(r)
        except ClosedLoopError as e:
            raise ClosedLoopError(f"mission case {c}: {e}") from None
    return t, h, results, levers


def cruise_window(wp: Waypoints, t) -> np.ndarray:
    """Cruise-phase samples where the table's offsets are on (all of cruise if none are)."""
    cruise = phase_at(wp, t) == "cruise"
    on = (np.abs(np.interp(t, wp.t_s, wp.offset_gtf_deg)) + np.abs(np.interp(t, wp.t_s, wp.offset_tailfan_deg))) > 0
    return cruise & on if np.any(cruise & on) else cruise


def summarize(wp: Waypoints, t, h, results: dict, ctrl, levers: dict | None = None) -> dict[str, MissionCase]:
    """The per-case figures of the module notes; `levers` the cases' `lever_trims`."""
    sig = {c: mission_signals(r) for c, r in results.items()}
    win = cruise_window(wp, t)
    mean = lambda v, m=slice(None): float(np.sum(v[m] * h[m]) / np.sum(h[m]))  # noqa: E731
    phases = phase_at(wp, t)
    nom = sig.get("nominal")
    out = {}
    for c, s in sig.items():
        hpc = s["SM_HPC_pct"].mean(axis=1)
        lpc = s["SM_LPC_pct"]
        egt = s["EGT_K"]
        k_egt = np.unravel_index(np.argmax(egt), egt.shape)
        k_lpc = np.unravel_index(np.argmin(lpc), lpc.shape)
        rec = {
            "health": tuple(CASES[c][0]),
            "lever_rule": CASES[c][1],
            "cruise_TSFC_kg_per_N_s": mean(s["TSFC_kg_per_N_s"], win),
            "cruise_Fn_N": mean(s["Fn_N"], win),
            "SM_HPC_mean_pct": mean(hpc),
            "power_extracted_mean_W": mean(s["P_LP_ext_W"]),
            "fuel_burned_kg": float(np.sum(s["Wf_kg_s"] * h)),
            "SM_LPC_min_pct": float(lpc.min()), "SM_LPC_min_at_s": float(t[k_lpc[0]]),
            "SM_LPC_min_phase": str(phases[k_lpc[0]]),
            "SM_LPC_below_10pct_s": float(np.sum(h[(lpc < SM_FLOOR_PCT).any(axis=1)])),
            "SM_HPC_min_pct": float(s["SM_HPC_pct"].min()),
            "EGT_max_K": float(egt.max()), "EGT_max_at_s": float(t[k_egt[0]]), "EGT_max_phase": str(phases[k_egt[0]]),
            "EGT_limit_K": float(np.asarray(ctrl.gtf_limits.EGT_max)[0]),
            "limit_violations": tuple(limit_violations(results[c], ctrl)),
            "chord_iterations_per_step": float(np.mean(np.asarray(results[c].records["iterations"]))),
        }
        if levers is not None and c in levers:
            lv = levers[c]
            on = (wp.t_s >= t[win][0]) & (wp.t_s <= t[win][-1] + h[win][-1]) if win.any() else np.zeros(wp.t_s.size, bool)
            largest = lambda v: float(v[on][np.argmax(np.abs(v[on]))]) if on.any() else 0.0  # noqa: E731
            rec.update({
                "GTF_lever_offset_cruise_deg": largest(lv["gtf_deg"]),
                "tailfan_lever_offset_cruise_deg": largest(lv["tailfan_deg"]),
                "lever_offsets_deg": LeverOffsets(t_s=tuple(wp.t_s.tolist()), GTF=tuple(lv["gtf_deg"].tolist()),
                                                  tailfan=tuple(lv["tailfan_deg"].tolist())),
                "thrust_shortfall_max_pct": float(np.max(lv["thrust_shortfall_pct"])),
            })
        if nom is not None:
            pct = lambda a, b: 100.0 * (a / b - 1.0)  # noqa: E731
            rec.update({
                "cruise_TSFC_change_pct": pct(rec["cruise_TSFC_kg_per_N_s"], mean(nom["TSFC_kg_per_N_s"], win)),
                "cruise_Fn_change_pct": pct(rec["cruise_Fn_N"], mean(nom["Fn_N"], win)),
                "SM_HPC_mean_change_pct": pct(rec["SM_HPC_mean_pct"], mean(nom["SM_HPC_pct"].mean(axis=1))),
                "power_extracted_mean_change_pct": pct(rec["power_extracted_mean_W"], mean(nom["P_LP_ext_W"])),
                "power_extracted_cruise_change_pct": pct(mean(s["P_LP_ext_W"], win), mean(nom["P_LP_ext_W"], win)),
                "fuel_burned_change_pct": pct(rec["fuel_burned_kg"], float(np.sum(nom["Wf_kg_s"] * h))),
            })
        out[c] = MissionCase(**rec)
    return out


PAPER = MissionPaper(optimized=OptimizedPaper(cruise_TSFC_change_pct=-0.58, power_extracted_cruise_change_pct=-8.5),
                     deteriorated=DeterioratedPaper(SM_HPC_mean_change_pct=-8.2, power_extracted_mean_change_pct=2.6))


def report_rows(summary: MissionSummary) -> list[dict]:
    """Our figure next to the paper's for each of its mission findings."""
    rows = []
    for c, by in PAPER.items():
        for k, v in by.items():
            ours = summary.cases.get(c)
            rows.append({"case": c, "quantity": k, "ours": None if ours is None else getattr(ours, k), "paper": v})
    for c, s in summary.cases.items():
        rows.append({"case": c, "quantity": "limit violations", "ours": len(s.limit_violations), "paper": 0})
    return rows


def run_mission(out: Path, profile: Path | str | None = None, *, system=None, ctrl=None, progress=None,
                force: bool = False) -> MissionSummary:
    """The study into `out` (atomically): both figures, the 1 s time series of every case,
    summary.json, index.html. `ctrl`, a controller designed with the EGT limit raised 5 %,
    skips the design."""
    wp = read_waypoints(PROFILE_FILE if profile is None else profile)
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    say("mission: three cases side by side in the closed loop")
    t0 = time.perf_counter()
    t, h, results, levers = fly_mission(system, ctrl, wp,
                                        progress=lambda k, n: say(f"mission: {100 * k / n:.0f} % of the flight flown"))
    wall = time.perf_counter() - t0
    win = cruise_window(wp, t)
    summary = MissionSummary(
        range_nmi=still_air_range_nmi(t, h, np.interp(t, wp.t_s, wp.alt_m), np.interp(t, wp.t_s, wp.mach)),
        duration_s=float(t[-1] + h[-1]), samples=int(t.size),
        cruise_window_s=(float(t[win][0]), float(t[win][-1] + h[win][-1])) if win.any() else None,
        cases=summarize(wp, t, h, results, ctrl, levers), profile=str(PROFILE_FILE.name if profile is None else profile),
        wall_s=wall, paper=PAPER, differences=DIFFERENCES)
    say("mission: figures and report")
    with atomic_folder(out, force=force) as tmp:
        figs = write_figures(tmp, wp, t, results, paper_profile=profile is None)
        write_timeseries(tmp, wp, t, results)
        (tmp / "mission_profile.csv").write_text((PROFILE_FILE if profile is None else Path(profile)).read_text())
        cases = [{"case": c, **{k: v for k, v in s.items() if not isinstance(v, (tuple, Record))},
                  "limit violations": len(s.limit_violations)} for c, s in summary.cases.items()]
        title = ("900 nmi mission (paper Fig. 15, 16)" if profile is None else
                 f"Mission {Path(profile).name}: {summary.range_nmi:.0f} nmi still-air range, "
                 f"{summary.duration_s / 60:.0f} min")
        write_report(tmp, title, [
            {"title": "Profile", "figures": figs[:1]},
            {"title": "Operability of the three cases", "text": DIFFERENCES, "figures": figs[1:],
             "tables": [report_rows(summary), cases]}])
        write_json(tmp / "summary.json", summary)
    return summary
