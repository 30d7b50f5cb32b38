"""What the mission's records say, by name (the signals its summary and figures read, the
still-air range), and its figures (Fig. 15, 16 and the operability traces) and time series
CSV, resampled to a plot grid from the mixed-step flight of `studies.mission`."""

from __future__ import annotations

import csv
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
from turboelectric.gas.atmosphere import isa
from turboelectric.report.figures import save, subplots
from turboelectric.studies.mission_profile import Waypoints
from turboelectric.units import FT

__all__ = ["NMI", "PLOT_STEP_S", "mission_signals", "still_air_range_nmi", "write_figures", "write_timeseries"]

NMI = 1852.0


def still_air_range_nmi(t, h, alt_m, mach) -> float:
    """Distance flown in still air, ∫ Mach·a(alt) dt [nmi] (ISA speed of sound)."""
    return float(np.sum(np.asarray(mach) * np.asarray(isa(jnp.asarray(alt_m)).a) * h) / NMI)


def mission_signals(result) -> dict[str, np.ndarray]:
    """The flight's signals the summary and the figures read, by name (both GTFs' where (n, 2))."""
    g = np.asarray(result.records["gtf"])
    tf = np.asarray(result.records["tailfan"])
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    Wf = g[:, :, col["Wf"]].sum(axis=1)
    Fn = g[:, :, col["Fn"]].sum(axis=1) + tf[:, tcol["Fn"]]
    return {"SM_HPC_pct": g[:, :, col["SM_HPC"]], "SM_LPC_pct": g[:, :, col["SM_LPC"]], "EGT_K": g[:, :, col["EGT"]],
            "P_LP_ext_W": g[:, :, col["P_LP_ext"]].sum(axis=1), "Wf_kg_s": Wf, "Fn_N": Fn,
            "TSFC_kg_per_N_s": Wf / np.maximum(Fn, 1.0), "Nfc_pct": g[:, :, col["Nfc_pct"]],
            "tailfan_P_W": tf[:, tcol["P_motors"]], "tailfan_Fn_N": tf[:, tcol["Fn"]]}



PLOT_STEP_S = 1.0  # the figures' and the CSV's time grid


def _resampled(t, v, grid):
    v = np.asarray(v)
    if v.ndim == 1:
        return np.interp(grid, t, v)
    return np.stack([np.interp(grid, t, v[:, i]) for i in range(v.shape[1])], axis=1)


def write_figures(folder: Path, wp: Waypoints, t, results, paper_profile: bool = True) -> list[str]:
    grid = np.arange(0.0, t[-1], PLOT_STEP_S)
    minutes = grid / 60.0
    fig, axes = subplots(3, 1, figsize=(9.0, 6.4), sharex=True)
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

    sig = {c: {k: _resampled(t, v, grid) for k, v in mission_signals(r).items()} for c, r in results.items()}
    rows = (("SM_HPC_pct", "HPC SM [%]", lambda s: s[:, 0]), ("SM_LPC_pct", "LPC SM [%]", lambda s: s[:, 0]),
            ("EGT_K", "EGT [K]", lambda s: s[:, 0]), ("P_LP_ext_W", "power extracted [MW]", lambda s: s / 1e6),
            ("TSFC_kg_per_N_s", "TSFC [mg/(N·s)]", lambda s: s * 1e6))
    style = {"nominal": "k-", "deteriorated": "r-", "optimized": "b-"}
    fig, axes = subplots(len(rows), 2, figsize=(12.0, 11.0), sharex=True)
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


def write_timeseries(folder: Path, wp: Waypoints, t, results) -> None:
    grid = np.arange(0.0, t[-1], PLOT_STEP_S)
    cols = {"t_s": grid, "alt_ft": np.interp(grid, wp.t_s, wp.alt_m) / FT, "mach": np.interp(grid, wp.t_s, wp.mach),
            "PLA_deg": np.interp(grid, wp.t_s, wp.pla_deg)}
    for c, r in results.items():
        s = mission_signals(r)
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
