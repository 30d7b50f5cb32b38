"""The GTF layer's part of the paper's report: the design point, the 726-point steady
envelope of the new and the end-of-life engine, and the LP-extraction trend (Fig. 4), with
their CSVs and figures. `studies.paper` runs it as its first stage."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.report import figures
from turboelectric.solvers.batches import stack
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.steady import solve_steady
from turboelectric.studies.design_point import design_point
from turboelectric.studies.summary_types import (
    ByHealth,
    ExtractionSweep,
    FlightPoint,
    Headline,
    SteadyEnvelope,
    SteadySummary,
)
from turboelectric.studies.tables import write_rows
from turboelectric.systems.defaults import default_system
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.gtf import design_inputs_of
from turboelectric.systems.operating import baseline_inputs
from turboelectric.units import FT

__all__ = ["EXTRACTION_SWEEP", "envelope_study", "extraction_sweep", "steady_stage"]

EXTRACTION_SWEEP = FlightPoint(alt_m=35000 * FT, mach=0.78, Nfc_pct=90.0)


def envelope_study(health: str, system=None):
    """Solve the envelope of the GTF of `system` (default the embedded one) at its health
    `health` ('new' or 'eol': `STARCDesign.health`); returns (result, seconds of the solve
    after compilation)."""
    system = default_system() if system is None else system
    design, h = system.gtf, system.health.named(health)
    solve_envelope(design, h, check=False)  # compile
    t0 = time.perf_counter()
    res = jax.block_until_ready(solve_envelope(design, h))
    return res, time.perf_counter() - t0


def extraction_sweep(n=9, system=None):
    """LP extraction from 0 to the design value at fixed corrected fan speed at
    cruise (Fig. 4 trend). Point by point, each from the last: the single-point solve is
    compiled for the trims anyway, and a batch of nine would be a program of its own.
    system: its GTF (default the embedded one), new, swept up to its own design extraction."""
    c = EXTRACTION_SWEEP
    system = default_system() if system is None else system
    design = system.gtf
    p_design = design_inputs_of(design)
    p_ext = np.linspace(0.0, p_design.LP_extraction_W, n)
    base = baseline_inputs(jnp.asarray(c.alt_m, float), jnp.asarray(c.mach, float),
                           jnp.asarray(c.Nfc_pct, float), health=system.health.new, p=p_design)
    x, points = None, []
    for p in p_ext:
        inputs = dataclasses.replace(base, P_LP_ext=jnp.asarray(p, float), LP_ext_max_fraction=jnp.asarray(1.0))
        res = solve_steady(design, inputs, nfc_target=float(c.Nfc_pct), x0=x)
        x = res.newton.x
        points.append(res)
    return p_ext, stack(points)


def _envelope_rows(res, pts) -> list[dict]:
    o = res.outputs
    cols = {"alt_ft": pts["alt_m"] / FT, "mach": pts["mach"], "Nfc_target_pct": pts["nfc_pct"],
            "Fn_N": o.Fn, "Wf_kg_s": o.Wf, "TSFC_kg_per_N_s": o.TSFC, "W_kg_s": o.stations["2"].W,
            "BPR": o.BPR, "T4_K": o.T4, "EGT_K": o.EGT, "Ps3_Pa": o.Ps3, "SM_fan_pct": o.SM_fan,
            "SM_LPC_pct": o.SM_LPC, "SM_HPC_pct": o.SM_HPC, "LP_extraction_W": o.P_LP_ext,
            "VBV": res.inputs.VBV, "VAFN": res.inputs.VAFN, "residual_norm": res.newton.residual_norm,
            "iterations": res.newton.iterations}
    arrays = {k: np.asarray(v, float) for k, v in cols.items()}
    return [{k: float(v[i]) for k, v in arrays.items()} for i in range(pts["alt_m"].size)]



def _envelope_summary(res, seconds) -> SteadyEnvelope:
    o = res.outputs
    return SteadyEnvelope(
        points=int(np.size(res.newton.status)), converged_count=int(np.sum(np.asarray(res.newton.status) == 0)),
        max_residual_norm=float(np.max(np.asarray(res.newton.residual_norm))),
        solve_s=seconds, solve_per_point_s=seconds / np.size(res.newton.status),
        SM_LPC_min_pct=float(np.min(np.asarray(o.SM_LPC))), SM_HPC_min_pct=float(np.min(np.asarray(o.SM_HPC))),
        SM_fan_min_pct=float(np.min(np.asarray(o.SM_fan))), T4_max_K=float(np.max(np.asarray(o.T4))),
        EGT_max_K=float(np.max(np.asarray(o.EGT))), Fn_max_N=float(np.max(np.asarray(o.Fn))))


def steady_stage(folder: Path, health: str, say, system=None) -> tuple[SteadySummary, list[dict], dict]:
    """The GTF layer's part of the report for the GTF of `system` (default the embedded
    one): design point, 726-point steady envelopes (new and end of life), the
    LP-extraction trend. Writes its CSVs and figures into `folder`; returns (summary,
    report sections, {"new", "eol": the envelopes})."""
    pts = envelope_points()
    say("design point")
    system = default_system() if system is None else system
    design = system.gtf
    dp = design_point(system)
    say("steady envelope, new engine (compiles once)")
    env_new, t_new = envelope_study("new", system)
    say("steady envelope, end of life")
    env_eol, t_eol = envelope_study("eol", system)
    say("LP extraction sweep")
    p_ext, sweep = extraction_sweep(system=system)
    say("steady figures")

    rows_new = _envelope_rows(env_new, pts)
    write_rows(folder / "envelope_new.csv", rows_new)
    write_rows(folder / "envelope_eol.csv", _envelope_rows(env_eol, pts))
    sweep_rows = [{"LP_extraction_W": float(p_ext[i]), "SM_HPC_pct": float(sweep.outputs.SM_HPC[i]),
                   "SM_LPC_pct": float(sweep.outputs.SM_LPC[i]), "SM_fan_pct": float(sweep.outputs.SM_fan[i]),
                   "Fn_N": float(sweep.outputs.Fn[i]), "T4_K": float(sweep.outputs.T4[i])} for i in range(p_ext.size)]
    write_rows(folder / "extraction_sweep.csv", sweep_rows)

    o = env_sel = env_new if health == "new" else env_eol
    st = o.outputs.stations
    ext_mw = np.asarray(o.outputs.P_LP_ext) / 1e6
    figs = {
        "map_fan.png": figures.compressor_map_with_points(
            design.fan_map, design.fan_s, np.asarray(st["2"].Wc()), np.asarray(o.outputs.PR_fan), ext_mw,
            "LP extraction [MW]", "Fan map, 726 envelope points"),
        "map_lpc.png": figures.compressor_map_with_points(
            design.lpc_map, design.lpc_s, np.asarray(st["23"].Wc()), np.asarray(o.outputs.PR_LPC),
            np.asarray(env_sel.inputs.VBV), "VBV bleed fraction [-]", "LPC map, 726 envelope points"),
        "map_hpc.png": figures.compressor_map_with_points(
            design.hpc_map, design.hpc_s, np.asarray(st["25"].Wc()), np.asarray(o.outputs.PR_HPC), ext_mw,
            "LP extraction [MW]", "HPC map, 726 envelope points"),
        "extraction_sweep.png": figures.lines(
            p_ext / 1e6, {"HPC SM": [r["SM_HPC_pct"] for r in sweep_rows], "LPC SM": [r["SM_LPC_pct"] for r in sweep_rows],
                          "fan SM": [r["SM_fan_pct"] for r in sweep_rows]},
            "LP extraction [MW]", "stall margin [%]",
            "Stall margin vs LP extraction, 35 kft M 0.78 Nfc 90 %"),
    }
    top = np.asarray(pts["nfc_pct"]) == 100.0
    figs["envelope_tsfc.png"] = figures.envelope_conditions(
        pts["alt_m"][top] / FT, pts["mach"][top], np.asarray(o.outputs.TSFC)[top] * 1e6,
        "TSFC [mg/(N·s)]", "TSFC at 100 % Nfc over the 66 flight conditions")
    for name, fig in figs.items():
        figures.save(fig, folder / name)

    envelope = ByHealth(new=_envelope_summary(env_new, t_new), eol=_envelope_summary(env_eol, t_eol))
    summary = SteadySummary(
        design_point=dp, envelope=envelope,
        extraction_sweep=ExtractionSweep(condition=EXTRACTION_SWEEP, rows=sweep_rows),
        headline=Headline(design_Fn_N=dp["Fn_N"], design_TSFC_kg_per_N_s=dp["TSFC_kg_per_N_s"], design_BPR=dp["BPR"],
                          design_LP_extraction_W=dp["LP_extraction_W"],
                          envelope_points_converged=f"{envelope.new.converged_count}/{envelope.new.points}",
                          envelope_solve_s=t_new))
    p_des = design_inputs_of(design)
    design_rows = [{"quantity": k, "value": v} for k, v in dp.items() if not isinstance(v, dict)]
    station_rows = [{"station": k, **v} for k, v in dp["stations"].items()]
    env_rows = [{"health": h, **dict(s.items())} for h, s in summary.envelope.items()]
    sections = [
        {"title": f"GTF design point ({p_des.alt_m / FT:,.0f} ft, M {p_des.mach:.2f})",
         "text": "The designed engine solved off-design at its own inputs. The bypass ratio is derived: the N+3 "
                 f"cycle cannot hand {100 * p_des.LP_extraction_ratio:.0f} % of its LPT power to a generator at "
                 f"BPR {p_des.BPR:g}.",
         "tables": [design_rows, station_rows]},
        {"title": "Steady envelope: 66 flight conditions × 11 corrected-fan-speed settings",
         "text": "One batched, compiled call per health state; baseline VBV/VAFN/extraction rules.",
         "tables": [env_rows], "figures": ["map_fan.png", "map_lpc.png", "map_hpc.png", "envelope_tsfc.png"]},
        {"title": "LP extraction and stall margins (the paper's Fig. 4 trend)",
         "tables": [sweep_rows], "figures": ["extraction_sweep.png"]},
    ]
    return summary, sections, {"new": env_new, "eol": env_eol}
