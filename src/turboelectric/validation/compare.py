"""Our GTF against the pyCycle truth model (paper Table 1's method): both designed at the
design point, then at each compared envelope point pyCycle is handed our solution's fuel
flow, VBV, VAFN, extraction and health, and W, Pt, Tt are compared at every station.

A difference is 100·(ours − pyCycle)/pyCycle [%]; Table 1's figure is the mean of its
absolute value over the stations of a path (core, bypass) and over the points.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from turboelectric.errors import InputError
from turboelectric.gas import thermo
from turboelectric.gas.station import P_STD, T_STD
from turboelectric.maps.library import load_map
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.summary import ByHealth, Record, optional
from turboelectric.report.writer import atomic_folder, check_output, write_json
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.steady import solve_steady
from turboelectric.systems.defaults import default_design
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.gtf import design_inputs_of
from turboelectric.systems.gtf_design import design_inputs_as_operating_point
from turboelectric.systems.parameters import GTFDesignInputs, HealthSets
from turboelectric.units import FT, RPM
from turboelectric.validation.pycycle_gtf import (
    BYPASS_STATIONS,
    CORE_STATIONS,
    MODEL_DIFFERENCES,
    OffDesignPoint,
    PycycleError,
    PycycleOffDesign,
    design_pycycle,
)
from turboelectric.validation.pycycle_tailfan import TailfanComparison, compare_tailfan

QUANTITIES = ("W", "Pt", "Tt")


def sample_points(n: int | None) -> np.ndarray:
    """Indices into `envelope_points()`: all 726 when n is None, else n spread over the
    envelope (every flight condition's power settings in turn, evenly strided)."""
    total = envelope_points()["alt_m"].size
    if n is None or n >= total:
        return np.arange(total)
    if n < 1:
        raise InputError(f"points {n} must be at least 1 (or all {total})")
    return np.unique(np.round(np.linspace(0, total - 1, n)).astype(int))


def our_envelope(health: str, design=None, sets: HealthSets = HealthSets()):
    """Our 726 steady envelope points (baseline rules) on `design` (default the embedded GTF)
    at the health `health` of `sets` (a system's `STARCDesign.health`)."""
    design = default_design() if design is None else design
    return design, solve_envelope(design, sets.named(health))


def _station_values(out, i) -> dict:
    st = out.stations
    return {k: (float(np.asarray(v.W)[i]), float(np.asarray(v.Pt)[i]), float(np.asarray(v.Tt)[i]))
            for k, v in st.items()}


def _point_inputs(res, i, fuel_scale=1.0, design_ram_recovery=0.998) -> OffDesignPoint:
    u, o = res.inputs, res.outputs
    g = lambda v: float(np.asarray(v)[i])  # noqa: E731
    hs = {m: (g(getattr(u.health, m).flow), g(getattr(u.health, m).eff)) for m in ("fan", "lpc", "hpc", "hpt", "lpt")}
    st4 = o.stations["4"]
    return OffDesignPoint(
        alt_m=g(u.alt_m), mach=g(u.mach), dT_isa=g(u.dT_isa), Wf_kg_s=g(u.Wf) * fuel_scale, VBV=g(u.VBV), VAFN=g(u.VAFN),
        P_LP_ext_W=g(o.P_LP_ext), P_HP_ext_W=g(o.P_HP_ext), health=hs,
        guess={"W": g(o.stations["2"].W), "BPR": g(o.BPR), "N_L_rpm": g(o.N_L) / RPM, "N_H_rpm": g(o.N_H) / RPM,
               "FAR": g(st4.FAR), "Tt_K": {k: g(v.Tt) for k, v in o.stations.items()},
               "Pt_Pa": {k: g(v.Pt) for k, v in o.stations.items()},
               "Rline": {"fan": g(o.Rline_fan), "lpc": g(o.Rline_LPC), "hpc": g(o.Rline_HPC)},
               "PR": {"hpt": g(o.PR_HPT), "lpt": g(o.PR_LPT)}, "Ps_amb_Pa": g(o.Ps_amb),
               "Tt0_K": g(o.stations["2"].Tt), "Pt0_Pa": g(o.stations["2"].Pt) / design_ram_recovery,
               "Ts0_K": g(o.stations["2"].Tt) / (1.0 + 0.2 * g(u.mach) ** 2)})


def station_differences(ours: dict, truth: dict) -> dict:
    """{station: {W, Pt, Tt: % difference}} for the compared stations."""
    out = {}
    for _, st in CORE_STATIONS + BYPASS_STATIONS:
        out[st] = {q: 100.0 * (ours[st][j] / truth[st][j] - 1.0) for j, q in enumerate(QUANTITIES)}
    return out


def table1(rows: list[dict]) -> dict:
    """Table 1's layout from per-point station differences: {core, bypass: {W_pct, Pt_pct,
    Tt_pct}}, each the mean absolute difference over the path's stations and the points."""
    out = {}
    for path, stations in (("core", CORE_STATIONS), ("bypass", BYPASS_STATIONS)):
        out[path] = {f"{q}_pct": float(np.mean([abs(r["stations"][st][q]) for r in rows for _, st in stations]))
                     for q in QUANTITIES}
    return out


def cruise_index() -> int:
    """The envelope point of Fig. A.1: the highest power setting at the condition nearest
    35,000 ft, Mach 0.78."""
    pts = envelope_points()
    d = np.abs(pts["alt_m"] - 35000.0 * FT) / 1000.0 + np.abs(pts["mach"] - 0.78) * 10.0 - pts["nfc_pct"] / 1e4
    return int(np.argmin(d))


def gas_property_differences(at_design, pd) -> GasDifferences:
    """Our polynomials against pyCycle's gas at the design point's stations, at pyCycle's
    temperature and our FAR (`at_design`: our GTFOutputs at the design point): {station:
    {cp_pct, gamma_pct}} and the means over the stations (a difference here is a property
    difference, not a modeling one)."""
    rows = {}
    for st, (T, cp, gam) in pd.properties.items():
        FAR = jnp.asarray(float(at_design.stations[st].FAR))
        rows[st] = {"Tt_K": T, "cp_pct": 100.0 * (float(thermo.cp(jnp.asarray(T), FAR)) / cp - 1.0),
                    "gamma_pct": 100.0 * (float(thermo.gamma(jnp.asarray(T), FAR)) / gam - 1.0)}
    return GasDifferences(stations=rows,
                          cp_mean_abs_pct=float(np.mean([abs(r["cp_pct"]) for r in rows.values()])),
                          gamma_mean_abs_pct=float(np.mean([abs(r["gamma_pct"]) for r in rows.values()])),
                          fuel_for_design_T4_pct=100.0 * (float(at_design.Wf) / pd.Wf_kg_s - 1.0))


# points.csv: one row per compared station of each point, differences ours vs pyCycle [%]
POINTS_CSV_COLUMNS = ("index", "alt_m", "mach", "Nfc_pct", "station", "W_diff_pct", "Pt_diff_pct", "Tt_diff_pct")


# Table 1 and Table A.1 of the paper: T-MATS against NPSS, average % differences.
@dataclass(frozen=True)
class PathMeans(Record):
    """Mean |difference| of W, Pt, Tt over a path's stations and the points [%]."""

    W_pct: float
    Pt_pct: float
    Tt_pct: float


@dataclass(frozen=True)
class CoreAndBypass(Record):
    core: PathMeans
    bypass: PathMeans


PAPER_TABLE1 = ByHealth(new=CoreAndBypass(core=PathMeans(W_pct=0.33, Pt_pct=0.26, Tt_pct=0.16),
                                          bypass=PathMeans(W_pct=0.58, Pt_pct=0.24, Tt_pct=0.09)),
                        eol=CoreAndBypass(core=PathMeans(W_pct=6.51, Pt_pct=2.91, Tt_pct=3.44),
                                          bypass=PathMeans(W_pct=2.53, Pt_pct=0.68, Tt_pct=0.29)))


@dataclass(frozen=True)
class GasDifferences(Record):
    """Our gas properties against pyCycle's at the design point's stations (`stations`: by
    station, Tt_K, cp_pct, gamma_pct) and the fuel each burner needs for the design T4 [%]."""

    stations: dict[str, dict]
    cp_mean_abs_pct: float
    gamma_mean_abs_pct: float
    fuel_for_design_T4_pct: float


@dataclass(frozen=True)
class DesignComparison(Record):
    pycycle_Wf_kg_s: float
    ours_Wf_kg_s: float
    pycycle_Fn_N: float
    pycycle_design_s: float


@dataclass(frozen=True)
class SecondsPerPoint(Record):
    ours: float
    pycycle: float | None


@dataclass(frozen=True)
class ValidationRun(Record):
    """Our GTF against pyCycle (`run_validation`): what pyCycle was handed and how, each
    point compared (`points`: per point its condition, what pyCycle was handed and gave,
    the station differences [%]; the rows of points.csv and of the cache), those pyCycle
    did not solve, Table 1's means, the gas properties alone, the design point's stations
    and what each point cost; the tail fan's comparison where it was run with it."""

    health: str
    thermo: str
    fuel: str
    fuel_scale: float
    points: list[dict]
    failed_points: list[dict]
    core: PathMeans
    bypass: PathMeans
    gas: GasDifferences
    cruise_index: int
    design_stations: dict[str, dict]
    design: DesignComparison
    seconds_per_point: SecondsPerPoint
    tailfan: TailfanComparison | None = optional()


def run_validation(points: int | None = 12, health: str = "new", thermo: str = "CEA", progress=None, *,
                   fuel: str = "heat", system=None) -> ValidationRun:
    """Design both models, compare at the design point and at the sampled envelope points.

    fuel: how our fuel flow is handed to pyCycle. "heat" (default) scales it by the two
    models' fuel flows for the same design T4: our burner releases LHV·η_b per kg, CEA's
    Jet-A(g) its own heat of reaction, and that fuel-chemistry difference (reported under
    `gas`) is a property difference like cp's, not a modeling one. "mass" hands the same kg/s.
    system: the STARCDesign whose GTF is compared (default the embedded one); pyCycle is
    built from the same design inputs, on its own copy of the NASA generic maps."""
    if fuel not in ("heat", "mass"):
        raise InputError(f"fuel {fuel!r} is not one of 'heat', 'mass'")

    say = progress or (lambda s: None)
    design = None if system is None else _on_shipped_maps(system).gtf
    p = GTFDesignInputs() if design is None else design_inputs_of(design)
    say("designing both models")
    t0 = time.perf_counter()
    design, res = our_envelope(health, design, HealthSets() if system is None else system.health)
    ours_s = time.perf_counter() - t0
    W_des = float(design.Wc2_des) * float(design.Pt2_des) / P_STD / np.sqrt(float(design.Tt2_des) / T_STD)
    pd = design_pycycle(p, W_des, float(design.BPR_des), thermo)
    od = PycycleOffDesign(p, pd)
    fuel_scale = pd.Wf_kg_s / float(design.Wf_des) if fuel == "heat" else 1.0
    idx = np.union1d(sample_points(points), [cruise_index()])
    rows, failed = [], []
    py_s = []
    for k, i in enumerate(idx):
        pt = _point_inputs(res, i, fuel_scale, float(design.ram_recovery))
        say(f"pyCycle point {k + 1}/{idx.size}: alt {pt.alt_m:.0f} m, Mach {pt.mach:.2f}")
        try:
            truth = od.run(pt)
        except PycycleError as err:
            # A point pyCycle's Newton cannot solve from ours is reported, not averaged
            # (nor silently dropped): the count is in the summary.
            failed.append({"index": int(i), "alt_m": pt.alt_m, "mach": pt.mach, "reason": str(err)})
            continue
        py_s.append(truth["seconds"])
        ours = _station_values(res.outputs, i)
        rows.append({"index": int(i), "alt_m": pt.alt_m, "mach": pt.mach,
                     "handed": {"dT_isa": pt.dT_isa, "Wf_kg_s": pt.Wf_kg_s, "Wf_ours_kg_s": pt.Wf_kg_s / fuel_scale, "VBV": pt.VBV, "VAFN": pt.VAFN,
                                "P_LP_ext_W": pt.P_LP_ext_W, "P_HP_ext_W": pt.P_HP_ext_W},
                     "pycycle": {"Fn_N": truth["Fn_N"], "stations": truth["stations"]},
                     "nfc_pct": float(np.asarray(res.outputs.Nfc_pct)[i]),
                     "Fn_pct": 100.0 * (float(np.asarray(res.outputs.Fn)[i]) / truth["Fn_N"] - 1.0),
                     "stations": station_differences(ours, truth["stations"])})
    summary = table1(rows)

    at_design = solve_steady(design, design_inputs_as_operating_point(p, design)).outputs
    ours_design = {k: (float(v.W), float(v.Pt), float(v.Tt)) for k, v in at_design.stations.items()}
    return ValidationRun(
        health=health, thermo=thermo, fuel=fuel, fuel_scale=fuel_scale, points=rows, failed_points=failed,
        core=PathMeans(**summary["core"]), bypass=PathMeans(**summary["bypass"]),
        gas=gas_property_differences(at_design, pd), cruise_index=cruise_index(),
        design_stations=station_differences(ours_design, pd.stations),
        design=DesignComparison(pycycle_Wf_kg_s=pd.Wf_kg_s, ours_Wf_kg_s=float(design.Wf_des), pycycle_Fn_N=pd.Fn_N,
                                pycycle_design_s=pd.seconds),
        seconds_per_point=SecondsPerPoint(ours=ours_s / 726.0, pycycle=float(np.mean(py_s)) if py_s else None))


def _figure_a1(folder, points: list[dict], at_index: int, health: str) -> str:
    """Fig. A.1's bars: each compared station's differences at the point `at_index` of
    `points` (run_validation's rows), `health`'s engine."""
    row = next(r for r in points if r["index"] == at_index)
    stations = [st for _, st in CORE_STATIONS + BYPASS_STATIONS]
    fig, ax = subplots(figsize=(8, 3.6))
    x = np.arange(len(stations))
    for j, q in enumerate(QUANTITIES):
        ax.bar(x + (j - 1) * 0.27, [row["stations"][st][q] for st in stations], width=0.27, label=q)
    ax.set_xticks(x, [f"st {st}" for st in stations])
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("ours − pyCycle [%]")
    ax.set_title(f"Station differences at cruise (alt {row['alt_m']:.0f} m, Mach {row['mach']:.2f}, "
                 f"Nfc {row['nfc_pct']:.0f} %), {health} engine (cf. Fig. A.1)")
    ax.legend()
    name = "fig_a1_stations_at_cruise.png"
    save(fig, folder / name)
    return name


EOL_NOTE = (" End of life: both models carry the same health scalars (pyCycle's design map scalars times "
            "ours), so the worn engine is compared like the new one, and what changes is where the machines now run "
            "on their maps: the core (turbine cooling treatment, the hot end's gas) more than the bypass. The "
            "paper's 6.5 % core-flow difference came from a T-MATS engine deteriorated apart from NPSS's, which "
            "is not the case here.")

PAPER_TABLE_A1 = PathMeans(W_pct=2.62, Pt_pct=0.67, Tt_pct=0.11)


def _on_shipped_maps(system):
    """The system, if its maps are pyCycle's: pyCycle runs on its own copy of the NASA
    generic maps, so a system on other maps would be compared map against map."""
    g = system.gtf
    for role, m, shipped in zip(("fan", "lpc", "hpc", "hpt", "lpt", "tailfan"),
                                (g.fan_map, g.lpc_map, g.hpc_map, g.hpt_map, g.lpt_map, system.tailfan.fan_map),
                                ("fan", "lpc", "hpc", "hpt", "lpt", "fan")):
        if m != load_map(shipped):
            raise InputError(f"validate compares against pyCycle on the shipped NASA generic maps, but the system "
                             f"file's maps.{role} names another map ({m.source}); pyCycle has nothing to compare it "
                             "with")
    return system


def run_validation_study(out, points: int | None = 12, health: str = "new", thermo: str = "CEA",
                         progress=None, *, tailfan_speeds: int = 2, force: bool = False,
                         system=None) -> ValidationRun:
    """`run_validation` written atomically into `out`: validation.json, the per-point and
    per-station differences (points.csv), Fig. A.1's bars at cruise and index.html with
    Table 1's layout beside the paper's; with tailfan_speeds > 0 also the tail fan against
    pyCycle at every flight condition and that many corrected speeds (Table A.1)."""
    out = check_output(out, force=force)
    result = run_validation(points, health, thermo, progress, system=system)
    if tailfan_speeds > 0:
        result = dataclasses.replace(result, tailfan=compare_tailfan(
            tailfan_speeds, thermo, progress, p=None if system is None else system.tailfan.inputs))
    with atomic_folder(out, force=force) as folder:
        write_json(folder / "validation.json", result)
        with open(folder / "points.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(POINTS_CSV_COLUMNS)
            for r in result.points:
                for st, d in r["stations"].items():
                    w.writerow([r["index"], r["alt_m"], r["mach"], r["nfc_pct"], st, d["W"], d["Pt"], d["Tt"]])
        fig = _figure_a1(folder, result.points, result.cruise_index, health)
        paper = getattr(PAPER_TABLE1, health)
        table = [{"path": path, "source": src, **{q: vals[f"{q}_pct"] for q in QUANTITIES}}
                 for path in ("core", "bypass")
                 for src, vals in ((f"turboelectric vs pyCycle ({thermo})", dict(getattr(result, path).items())),
                                   ("T-MATS vs NPSS (paper)", dict(getattr(paper, path).items())))]
        gas = result.gas
        write_report(folder, f"turboelectric GTF against pyCycle, {health} engine", [
            {"title": "Average % difference on core and bypass stations (Table 1's layout)",
             "text": f"{len(result.points)} envelope points ({len(result.failed_points)} more pyCycle did not "
                     "solve from our start, listed in validation.json); pyCycle handed our fuel flow, VBV, VAFN, "
                     "extraction and health scalars at each." + (EOL_NOTE if health == "eol" else ""),
             "tables": [table]},
            {"title": "Gas properties alone (ours against pyCycle's at the design point's stations)",
             "text": f"cp differs by {gas.cp_mean_abs_pct:.3f} % and gamma by {gas.gamma_mean_abs_pct:.3f} % "
                     f"on average; for the design T4 our burner needs {gas.fuel_for_design_T4_pct:+.2f} % "
                     "fuel against pyCycle's.",
             "tables": [[{"station": k, **v} for k, v in gas.stations.items()]]},
            {"title": "Where the models differ by construction",
             "tables": [[{"what": a, "difference": b} for a, b in MODEL_DIFFERENCES]]},
            {"title": "Stations at cruise (Fig. A.1)", "figures": [fig]},
        ] + ([{"title": "Tail fan: average % difference on its stations 2, 13, 18 (Table A.1's layout)",
               "text": f"{len(result.tailfan.points)} points ({len(result.tailfan.failed_points)} pyCycle "
                       "did not solve); pyCycle's inlet is handed our BLI recovery, so fan, duct and nozzle are compared.",
               "tables": [[{"source": f"turboelectric vs pyCycle ({thermo})",
                            **{q: getattr(result.tailfan, f"{q}_pct") for q in QUANTITIES}},
                           {"source": "T-MATS vs NPSS (paper)",
                            **{q: getattr(PAPER_TABLE_A1, f"{q}_pct") for q in QUANTITIES}}]]}]
             if result.tailfan is not None else []))
    return result
