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
move faster than FAST_LEVER_DEG_S (a takeoff slam). Why 0.05 s: on the FAA takeoff, the
loop at 0.05 s gives t95 within 0.075 s of the 0.015 s run (the step quantizes it), peak
EGT within 0.003 K and LPC margin within 0.03 points; at 0.1 s the loop goes unstable
(the acceleration regulator's integration, ω·dt = 0.8). The controller's discrete
filters are exact at any step; its gains were designed at 0.015 s, and the long step
costs phase only where nothing moves fast.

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

Where ours differs from the paper (DIFFERENCES, also on the report's page); the figures
are those of the default table on the default controller:
- The deteriorated case loses 2.0 % of its mean HPC margin (paper: −8.2 %) and extracts
  1.4 % more over the flight, 2.4 % more at cruise (paper: +2.6 %). Two model decisions
  give both signs: the autothrottle (a worn GTF gives 2.9 % less thrust at the same
  Nfc, so it needs about 0.35° more lever at cruise, which raises the tail-fan command
  and so the extraction), and a worn compressor's surge line held at the new one's
  (components.compressor). T-MATS, and our model before that decision, move the line
  with the flow scalar, and the worn HPC then gains margin (23.8 → 29.1 % at cruise).
  The rest of the gap is the HPT's 2 % more flow capacity in our assumed health, which
  lowers the HPC operating line; the paper does not publish its scalars.
- The optimized case: −0.62 % cruise TSFC (paper −0.58 %) with the GTF lever +1.06°
  (not the paper's +2°: that is more than the thrust-matched trim) and 12.9 % less
  cruise extraction (paper −8.5 %).
- Before the altitude idle (control.power_management) the end-of-life LPC went 5 % past
  its surge line for a minute after the top-of-descent chop: the envelope's 60 % Nfc at
  35,000 ft, M 0.78 has no margin with the VBV fully open.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import DT, RECORDED, TAILFAN_RECORDED, Profile, limit_violations
from turboelectric.control.closed_loop import run_cases, trim
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, check_pla, gtf_nfc_demand, tailfan_nc_command
from turboelectric.errors import ConvergenceError, InputError
from turboelectric.gas.atmosphere import isa
from turboelectric.report.writer import release_memory
from turboelectric.studies.powersplit import ScheduledPoint
from turboelectric.studies.tables import TableError, read_table
from turboelectric.systems.envelope import flight_conditions
from turboelectric.systems.parameters import HEALTH, NEW_ENGINE
from turboelectric.units import FT

PROFILE_FILE = Path(__file__).parent / "data" / "mission_900nmi.csv"
COLUMNS = ("t_s", "alt_ft", "mach", "PLA_deg", "GTF_PLA_offset_deg", "tailfan_PLA_offset_deg", "phase")
DT_COARSE = 0.05
FINE_WINDOW_S = 30.0
FAST_LEVER_DEG_S = 1.0
NMI = 1852.0
SM_FLOOR_PCT = 10.0  # the stall-margin design floor [P §V.B.1]

DIFFERENCES = (
    "Deteriorated case: it flies an autothrottle (one lever offset giving the nominal's steady thrust off the "
    "lever's stops), so it takes more power from its GTFs, as the paper's does; its HPC margin is measured "
    "against the new compressor's surge line (T-MATS moves the line with the flow scalar, which makes the worn "
    "HPC gain margin), and it loses less than the paper's 8.2 %: our assumed health gives the HPT 2 % more "
    "flow capacity, which lowers the HPC operating line. Optimized case: the table's -2 degree tail fan with the "
    "GTF lever trimmed to the nominal's thrust, the power-split study's constraint, rather than the paper's "
    "+2 degrees. Flight idle is raised at altitude where the envelope's 60 % Nfc has no LPC margin or too high "
    "an EGT.")

# case → (health of GTF1, GTF2 as systems.parameters.HEALTH names), lever rule (module notes)
CASES = {"nominal": (("new", "new"), "table"),
         "deteriorated": (("eol", "eol"), "autothrottle"),
         "optimized": (("new", "new"), "split")}
THRUST_MATCH_RTOL = 1e-6
_TRIM_ITERATIONS = 12


@dataclass(frozen=True)
class Waypoints:
    """The mission table in SI: t_s [s], alt_m [m], mach [-], pla_deg, offset_gtf_deg,
    offset_tailfan_deg [deg] (the optimized case's), phase (name of the segment starting
    at each row)."""

    t_s: np.ndarray
    alt_m: np.ndarray
    mach: np.ndarray
    pla_deg: np.ndarray
    offset_gtf_deg: np.ndarray
    offset_tailfan_deg: np.ndarray
    phase: tuple[str, ...]


class ProfileError(InputError):
    """A mission table that cannot be flown as written (the message names row and column)."""


def read_waypoints(path: Path | str = PROFILE_FILE) -> Waypoints:
    """Read and check a mission table (CSV; lines starting with '#' are comments).

    Read as studies.tables reads (a byte-order mark and spaces after commas are fine).
    Checked, each error naming the file, the line in it, the column and the text written
    there: the header holds exactly COLUMNS; numbers parse and are finite; times start at
    0 and increase strictly; altitude within 0..40,000 ft and Mach within 0..0.85 (the
    envelope the controller is scheduled on); PLA and PLA + offset within the lever's
    51..80°."""
    try:
        table = read_table(path, "mission profile")
    except TableError as err:
        raise ProfileError(str(err)) from None
    path = table.path
    missing = [c for c in COLUMNS if c not in table.columns]
    extra = [c for c in table.columns if c not in COLUMNS]
    if missing or extra:
        raise ProfileError(f"mission profile {path}: header must be {','.join(COLUMNS)}"
                           + (f"; missing {', '.join(missing)}" if missing else "")
                           + (f"; unknown {', '.join(extra)}" if extra else ""))
    data = {c: [] for c in COLUMNS}
    for row in table.rows:
        for c in COLUMNS:
            if c == "phase":
                data[c].append(row.fields[c])
                continue
            try:
                data[c].append(table.number(row, c))
            except TableError as err:
                raise ProfileError(f"mission profile {err}") from None
    if len(data["t_s"]) < 2:
        raise ProfileError(f"mission profile {path}: needs at least two rows, has {len(data['t_s'])}")
    a = {c: np.asarray(v, float) for c, v in data.items() if c != "phase"}
    alt_max_ft = float(flight_conditions()[0].max() / FT)
    mach_max = float(flight_conditions()[1].max())

    def bad(column, mask, limit):
        if mask.any():
            row = table.rows[int(np.flatnonzero(mask)[0])]
            raise ProfileError(f"mission profile {table.where(row, column)}: {row.fields[column]} {limit}")

    bad("t_s", (np.arange(a["t_s"].size) == 0) & (a["t_s"][0] != 0.0), "must be 0 (the mission starts at its first row)")
    bad("t_s", np.concatenate([[False], np.diff(a["t_s"]) <= 0.0]), "does not increase on the row before")
    bad("alt_ft", (a["alt_ft"] < 0.0) | (a["alt_ft"] > alt_max_ft),
        f"ft is outside the envelope's 0..{alt_max_ft:,.0f} ft")
    bad("mach", (a["mach"] < 0.0) | (a["mach"] > mach_max), f"is outside the envelope's Mach 0..{mach_max:g}")
    lever = f"deg is outside the power lever's {PLA_IDLE_DEG:g}..{PLA_MAX_DEG:g}°"
    bad("PLA_deg", (a["PLA_deg"] < PLA_IDLE_DEG) | (a["PLA_deg"] > PLA_MAX_DEG), lever)
    for off in ("GTF_PLA_offset_deg", "tailfan_PLA_offset_deg"):
        total = a["PLA_deg"] + a[off]
        bad(off, (total < PLA_IDLE_DEG - 1e-9) | (total > PLA_MAX_DEG + 1e-9),
            f"deg puts PLA + offset outside the power lever's {PLA_IDLE_DEG:g}..{PLA_MAX_DEG:g}°")
    return Waypoints(t_s=a["t_s"], alt_m=a["alt_ft"] * FT, mach=a["mach"], pla_deg=a["PLA_deg"],
                     offset_gtf_deg=a["GTF_PLA_offset_deg"], offset_tailfan_deg=a["tailfan_PLA_offset_deg"],
                     phase=tuple(data["phase"]))


def sample_times(wp: Waypoints, dt_fine: float = DT, dt_coarse: float = DT_COARSE) -> tuple[np.ndarray, np.ndarray]:
    """(t, h): the start time and length [s] of every sample of the mission; h = dt_fine
    within FINE_WINDOW_S after each waypoint where the lever starts moving faster than
    FAST_LEVER_DEG_S, dt_coarse elsewhere (each interval's step evened out to fit it)."""
    rate = np.abs(np.diff(wp.pla_deg)) / np.diff(wp.t_s)
    starts = wp.t_s[:-1][rate > FAST_LEVER_DEG_S]
    end = float(wp.t_s[-1])
    edges = np.unique(np.concatenate([[0.0, end], starts, np.minimum(starts + FINE_WINDOW_S, end)]))
    fine = np.zeros(edges.size - 1, bool)
    for s in starts:
        fine |= (edges[:-1] >= s) & (edges[:-1] < s + FINE_WINDOW_S)
    t, h = [], []
    for a, b, f in zip(edges[:-1], edges[1:], fine):
        n = max(1, int(np.ceil((b - a) / (dt_fine if f else dt_coarse) - 1e-9)))
        t.append(a + (b - a) * np.arange(n) / n)
        h.append(np.full(n, (b - a) / n))
    return np.concatenate(t), np.concatenate(h)


def phase_at(wp: Waypoints, t) -> np.ndarray:
    """The phase name at each time (the segment of the last waypoint at or before it)."""
    k = np.clip(np.searchsorted(wp.t_s, t, side="right") - 1, 0, len(wp.phase) - 1)
    return np.asarray(wp.phase)[k]


def mission_profile(wp: Waypoints, offsets=None, t=None, h=None) -> Profile:
    """The closed loop's Profile of the table at its samples (sample_times unless given).
    offsets: (GTF, tail-fan) lever offsets [deg] at each waypoint, interpolated like the
    table (`lever_trims`); None flies the lever alone."""
    if t is None:
        t, h = sample_times(wp)
    f = lambda v: jnp.asarray(np.interp(t, wp.t_s, v))  # noqa: E731
    zero = jnp.zeros(t.size)
    p = Profile(pla_deg=f(wp.pla_deg), alt_m=f(wp.alt_m), mach=f(wp.mach), dT_isa=zero,
                pla_offset_gtf_deg=zero if offsets is None else f(offsets[0]),
                pla_offset_tailfan_deg=zero if offsets is None else f(offsets[1]),
                connected=jnp.ones((t.size, 2)), dt_s=jnp.asarray(h))
    check_pla(p.pla_deg + p.pla_offset_gtf_deg)
    check_pla(p.pla_deg + p.pla_offset_tailfan_deg)
    return p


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
    target = _steady_thrust(ScheduledPoint(system, ctrl, alt, mach, NEW_ENGINE), ctrl, wp, i, pla, pla)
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


def still_air_range_nmi(t, h, alt_m, mach) -> float:
    """Distance flown in still air, ∫ Mach·a(alt) dt [nmi] (ISA speed of sound)."""
    return float(np.sum(np.asarray(mach) * np.asarray(isa(jnp.asarray(alt_m)).a) * h) / NMI)


def fly_mission(system, ctrl, wp: Waypoints, cases=tuple(CASES), progress=None):
    """Find each case's lever offsets (`lever_trims`), trim it at the table's first row and
    fly them side by side in the package's closed loop (control.closed_loop.run_cases;
    progress(steps done, steps) after each call of it). Returns (t, h, {case: ClosedLoopResult},
    {case: lever_trims}); raises ClosedLoopError naming the case, the time and the
    residual if any case's flow balance fails."""
    from turboelectric.control.closed_loop import ClosedLoopError, check_closed_loop  # noqa: PLC0415

    for c in cases:
        if c not in CASES:
            raise InputError(f"mission case {c!r} is not one of {', '.join(CASES)}")
    t, h = sample_times(wp)
    levers = {c: lever_trims(system, ctrl, wp, CASES[c][1], HEALTH[CASES[c][0][0]]) for c in cases}
    profiles = [mission_profile(wp, (levers[c]["gtf_deg"], levers[c]["tailfan_deg"]), t, h) for c in cases]
    trims = [trim(system, ctrl, p, tuple(HEALTH[k] for k in CASES[c][0]))[:2] for c, p in zip(cases, profiles)]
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


def _signals(result) -> dict[str, np.ndarray]:
    g = np.asarray(result.records["gtf"])
    tf = np.asarray(result.records["tailfan"])
    col = {k: i for i, k in enumerate(RECORDED)}
    tcol = {k: i for i, k in enumerate(TAILFAN_RECORDED)}
    Wf = g[:, :, col["Wf"]].sum(axis=1)
    Fn = g[:, :, col["Fn"]].sum(axis=1) + tf[:, tcol["Fn"]]
    return {"SM_HPC_pct": g[:, :, col["SM_HPC"]], "SM_LPC_pct": g[:, :, col["SM_LPC"]], "EGT_K": g[:, :, col["EGT"]],
            "P_LP_ext_W": g[:, :, col["P_LP_ext"]].sum(axis=1), "Wf_kg_s": Wf, "Fn_N": Fn,
            "TSFC_kg_per_N_s": Wf / np.maximum(Fn, 1.0), "Nfc_pct": g[:, :, col["Nfc_pct"]],
            "tailfan_P_W": tf[:, tcol["P_motors"]], "tailfan_Fn_N": tf[:, tcol["Fn"]]}


def cruise_window(wp: Waypoints, t) -> np.ndarray:
    """Cruise-phase samples where the table's offsets are on (all of cruise if none are)."""
    cruise = phase_at(wp, t) == "cruise"
    on = (np.abs(np.interp(t, wp.t_s, wp.offset_gtf_deg)) + np.abs(np.interp(t, wp.t_s, wp.offset_tailfan_deg))) > 0
    return cruise & on if np.any(cruise & on) else cruise


def summarize(wp: Waypoints, t, h, results: dict, ctrl, levers: dict | None = None) -> dict:
    """The per-case figures of the module notes; `levers` the cases' `lever_trims`."""
    sig = {c: _signals(r) for c, r in results.items()}
    win = cruise_window(wp, t)
    mean = lambda v, m=slice(None): float(np.sum(v[m] * h[m]) / np.sum(h[m]))  # noqa: E731
    phases = phase_at(wp, t)
    nom = sig.get("nominal")
    out = {"range_nmi": still_air_range_nmi(t, h, np.interp(t, wp.t_s, wp.alt_m), np.interp(t, wp.t_s, wp.mach)),
           "duration_s": float(t[-1] + h[-1]), "samples": int(t.size),
           "cruise_window_s": [float(t[win][0]), float(t[win][-1] + h[win][-1])] if win.any() else None,
           "cases": {}}
    for c, s in sig.items():
        hpc = s["SM_HPC_pct"].mean(axis=1)
        lpc = s["SM_LPC_pct"]
        egt = s["EGT_K"]
        k_egt = np.unravel_index(np.argmax(egt), egt.shape)
        k_lpc = np.unravel_index(np.argmin(lpc), lpc.shape)
        rec = {
            "health": list(CASES[c][0]),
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
            "limit_violations": limit_violations(results[c], ctrl),
            "chord_iterations_per_step": float(np.mean(np.asarray(results[c].records["iterations"]))),
        }
        if levers is not None and c in levers:
            lv = levers[c]
            on = (wp.t_s >= t[win][0]) & (wp.t_s <= t[win][-1] + h[win][-1]) if win.any() else np.zeros(wp.t_s.size, bool)
            largest = lambda v: float(v[on][np.argmax(np.abs(v[on]))]) if on.any() else 0.0  # noqa: E731
            rec.update({
                "GTF_lever_offset_cruise_deg": largest(lv["gtf_deg"]),
                "tailfan_lever_offset_cruise_deg": largest(lv["tailfan_deg"]),
                "lever_offsets_deg": {"t_s": wp.t_s.tolist(), "GTF": lv["gtf_deg"].tolist(),
                                      "tailfan": lv["tailfan_deg"].tolist()},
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
        out["cases"][c] = rec
    return out


PLOT_STEP_S = 1.0  # the figures' and the CSV's time grid


def _resampled(t, v, grid):
    v = np.asarray(v)
    if v.ndim == 1:
        return np.interp(grid, t, v)
    return np.stack([np.interp(grid, t, v[:, i]) for i in range(v.shape[1])], axis=1)


def _figures(folder: Path, wp: Waypoints, t, results, paper_profile: bool = True) -> list[str]:
    from turboelectric.report.figures import plt, save  # noqa: PLC0415

    grid = np.arange(0.0, t[-1], PLOT_STEP_S)
    minutes = grid / 60.0
    fig, axes = plt.subplots(3, 1, figsize=(9.0, 6.4), sharex=True)
    for ax, (v, label) in zip(axes, ((wp.alt_m / FT, "altitude [ft]"), (wp.mach, "Mach [-]"),
                                     (wp.pla_deg, "PLA [deg]")), strict=True):
        ax.plot(minutes, np.interp(grid, wp.t_s, v), color="k")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if np.any(wp.offset_tailfan_deg) or np.any(wp.offset_gtf_deg):
        axes[2].plot(minutes, np.interp(grid, wp.t_s, wp.pla_deg + wp.offset_gtf_deg), "b--", lw=0.9,
                     label="optimized: GTF lever")
        axes[2].plot(minutes, np.interp(grid, wp.t_s, wp.pla_deg + wp.offset_tailfan_deg), "m--", lw=0.9,
                     label="optimized: tail-fan lever")
        axes[2].legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    fig.suptitle(f"Mission profile{' (Fig. 15)' if paper_profile else ''}, still-air range "
                 f"{still_air_range_nmi(grid, np.full(grid.size, PLOT_STEP_S), np.interp(grid, wp.t_s, wp.alt_m), np.interp(grid, wp.t_s, wp.mach)):.0f} nmi")
    fig.tight_layout()
    save(fig, folder / "mission_profile.png")

    sig = {c: {k: _resampled(t, v, grid) for k, v in _signals(r).items()} for c, r in results.items()}
    rows = (("SM_HPC_pct", "HPC SM [%]", lambda s: s[:, 0]), ("SM_LPC_pct", "LPC SM [%]", lambda s: s[:, 0]),
            ("EGT_K", "EGT [K]", lambda s: s[:, 0]), ("P_LP_ext_W", "power extracted [MW]", lambda s: s / 1e6),
            ("TSFC_kg_per_N_s", "TSFC [mg/(N·s)]", lambda s: s * 1e6))
    style = {"nominal": "k-", "deteriorated": "r-", "optimized": "b-"}
    fig, axes = plt.subplots(len(rows), 2, figsize=(12.0, 11.0), sharex=True)
    for i, (k, label, pick) in enumerate(rows):
        for c, s in sig.items():
            # nominal drawn wider so the optimized case, on top of it outside cruise, leaves it visible
            axes[i, 0].plot(minutes, pick(s[k]), style.get(c, "-"), lw=2.0 if c == "nominal" else 0.8, label=c)
            if c != "nominal" and "nominal" in sig:
                ref = pick(sig["nominal"][k])
                axes[i, 1].plot(minutes, 100.0 * (pick(s[k]) - ref) / np.where(np.abs(ref) > 1e-12, ref, np.nan),
                                style.get(c, "-"), lw=0.8, label=c)
        axes[i, 0].set_ylabel(label)
        axes[i, 1].set_ylabel("difference to nominal [%]")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 1].legend(fontsize=8)
    axes[len(rows) - 1, 1].set_ylim(-5, 10)
    if "nominal" in sig:  # idle descent at near-zero thrust sends TSFC off the scale: show cruise's
        cruise_tsfc = np.median(sig["nominal"]["TSFC_kg_per_N_s"]) * 1e6
        axes[len(rows) - 1, 0].set_ylim(0.0, 3.0 * cruise_tsfc)
    for ax in axes[-1]:
        ax.set_xlabel("time [min]")
    fig.suptitle("Operability over the mission (Fig. 16); GTF1 shown, both GTFs of a case have the same health")
    fig.tight_layout()
    save(fig, folder / "mission_operability.png")
    return ["mission_profile.png", "mission_operability.png"]


def _write_timeseries(folder: Path, wp: Waypoints, t, results) -> None:
    grid = np.arange(0.0, t[-1], PLOT_STEP_S)
    cols = {"t_s": grid, "alt_ft": np.interp(grid, wp.t_s, wp.alt_m) / FT, "mach": np.interp(grid, wp.t_s, wp.mach),
            "PLA_deg": np.interp(grid, wp.t_s, wp.pla_deg)}
    for c, r in results.items():
        s = _signals(r)
        for k in ("SM_HPC_pct", "SM_LPC_pct", "EGT_K", "Nfc_pct"):
            v = _resampled(t, s[k], grid)
            cols[f"{c}_GTF1_{k}"] = v[:, 0]
            cols[f"{c}_GTF2_{k}"] = v[:, 1]
        for k, name in (("P_LP_ext_W", "P_LP_ext_total_W"), ("Wf_kg_s", "Wf_total_kg_s"), ("Fn_N", "Fn_total_N"),
                        ("TSFC_kg_per_N_s", "TSFC_kg_per_N_s"), ("tailfan_P_W", "tailfan_P_shaft_W")):
            cols[f"{c}_{name}"] = _resampled(t, s[k], grid)
    with open(folder / "mission_timeseries.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(cols))
        w.writerows(np.column_stack(list(cols.values())).tolist())


PAPER = {"optimized": {"cruise_TSFC_change_pct": -0.58, "power_extracted_cruise_change_pct": -8.5},
         "deteriorated": {"SM_HPC_mean_change_pct": -8.2, "power_extracted_mean_change_pct": 2.6}}


def report_rows(summary: dict) -> list[dict]:
    """Our figure next to the paper's for each of its mission findings."""
    rows = []
    for c, by in PAPER.items():
        for k, v in by.items():
            rows.append({"case": c, "quantity": k, "ours": summary["cases"].get(c, {}).get(k), "paper": v})
    for c, s in summary["cases"].items():
        rows.append({"case": c, "quantity": "limit violations", "ours": len(s["limit_violations"]), "paper": 0})
    return rows


def run_mission(out: Path, profile: Path | str | None = None, *, system=None, ctrl=None, progress=None,
                force: bool = False) -> dict:
    """The study into `out` (atomically): both figures, the 1 s time series of every case,
    summary.json, index.html. `ctrl`, a controller designed with the EGT limit raised 5 %,
    skips the design."""
    import time  # noqa: PLC0415

    from turboelectric.systems.defaults import default_system  # noqa: PLC0415
    from turboelectric.control.design import design_controller  # noqa: PLC0415
    from turboelectric.report.html import write_report  # noqa: PLC0415
    from turboelectric.report.writer import atomic_folder, check_output, write_json  # noqa: PLC0415
    from turboelectric.studies.takeoff import EGT_RAISE  # noqa: PLC0415

    out = check_output(out, force=force)
    say = progress or (lambda s: None)
    wp = read_waypoints(PROFILE_FILE if profile is None else profile)
    system = default_system() if system is None else system
    if ctrl is None:
        ctrl = design_controller(system, egt_raise=EGT_RAISE, progress=say)
    say("mission: three cases side by side in the closed loop")
    t0 = time.perf_counter()
    t, h, results, levers = fly_mission(system, ctrl, wp,
                                        progress=lambda k, n: say(f"mission: {100 * k / n:.0f} % of the flight flown"))
    wall = time.perf_counter() - t0
    summary = summarize(wp, t, h, results, ctrl, levers)
    summary["profile"] = str(PROFILE_FILE.name if profile is None else profile)
    summary["wall_s"] = wall
    summary["paper"] = PAPER
    summary["differences"] = DIFFERENCES
    say("mission: figures and report")
    with atomic_folder(out, force=force) as tmp:
        figs = _figures(tmp, wp, t, results, paper_profile=profile is None)
        _write_timeseries(tmp, wp, t, results)
        (tmp / "mission_profile.csv").write_text((PROFILE_FILE if profile is None else Path(profile)).read_text())
        cases = [{"case": c, **{k: v for k, v in s.items() if not isinstance(v, (list, dict))},
                  "limit violations": len(s["limit_violations"])} for c, s in summary["cases"].items()]
        title = ("900 nmi mission (paper Fig. 15, 16)" if profile is None else
                 f"Mission {Path(profile).name}: {summary['range_nmi']:.0f} nmi still-air range, "
                 f"{summary['duration_s'] / 60:.0f} min")
        write_report(tmp, title, [
            {"title": "Profile", "figures": figs[:1]},
            {"title": "Operability of the three cases", "text": DIFFERENCES, "figures": figs[1:],
             "tables": [report_rows(summary), cases]}])
        write_json(tmp / "summary.json", summary)
    return summary
