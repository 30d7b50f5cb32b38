"""The report's page of the paper's first study: the dynamic model's steady state against
the steady-state truth model (Table 1, Table A.1, Fig. A.1), from the committed pyCycle
caches checked fresh (`validation.table1`), and optionally live pyCycle points.

What it can show: that our GTF and tail fan, handed the same inputs as pyCycle (fuel,
VBV, VAFN, extraction, health; the tail fan's speed and inlet recovery), give the same
flows, pressures and temperatures at every station, point by point over the envelope. What
it cannot: both are steady models built on the same maps and the same design inputs, so a
wrong map or a wrong design input is common to both and invisible here; and nothing
transient is compared (the takeoff and electrical studies do that).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.studies.summary_types import LiveValidation, ValidationSummary
from turboelectric.studies.tables import write_rows
from turboelectric.validation.compare import (
    PAPER_TABLE1,
    PAPER_TABLE_A1,
    QUANTITIES,
    CoreAndBypass,
    _figure_a1,
    run_validation,
)
from turboelectric.validation.pycycle_gtf import BYPASS_STATIONS, CORE_STATIONS, MODEL_DIFFERENCES
from turboelectric.validation.table1 import gtf_table1, tailfan_table_a1

TITLE = "Steady-state match against pyCycle (paper Table 1, Table A.1, Fig. A.1)"


def _station_means_figure(folder: Path, tables: dict) -> str:
    stations = [st for _, st in CORE_STATIONS + BYPASS_STATIONS]
    fresh = {h: t for h, t in tables.items() if t.fresh}
    fig, axes = subplots(1, max(len(fresh), 1), figsize=(6.5 * max(len(fresh), 1), 3.8), squeeze=False)
    for ax, (health, t) in zip(axes[0], fresh.items()):
        x = np.arange(len(stations))
        for j, q in enumerate(QUANTITIES):
            ax.bar(x + (j - 1) * 0.27, [np.mean([abs(r["stations"][st][q]) for r in t.rows]) for st in stations],
                   width=0.27, label=q)
        ax.set_xticks(x, [f"st {st}" for st in stations])
        ax.set_ylabel("mean |ours − pyCycle| [%]")
        ax.set_title(f"{'new' if health == 'new' else 'end-of-life'} engine, {t.points} points")
        ax.legend()
    fig.tight_layout()
    name = "station_means.png"
    save(fig, folder / name)
    return name


def _table_rows(ours: CoreAndBypass, paper: CoreAndBypass, label: str) -> list[dict]:
    return [{"path": path, "source": src, **dict(getattr(vals, path).items())}
            for path in ("core", "bypass") for src, vals in ((label, ours), ("T-MATS vs NPSS (paper)", paper))]


def run_table1(folder: Path, envelopes: dict, tailfan_design, *, live_points: int = 0, progress=None,
               system=None) -> ValidationSummary:
    """Write the page into `folder` (inside the report's atomic folder). `envelopes`:
    {"new", "eol": our 726-point steady envelope on the baseline rules}; live_points > 0
    adds that many live pyCycle points (needs turboelectric[validate])."""
    say = progress or (lambda s: None)
    folder.mkdir(parents=True, exist_ok=True)
    say("Table 1 from the pyCycle cache, inputs checked fresh")
    tables = {h: gtf_table1(envelopes[h], h) for h in ("new", "eol")}
    say("Table A.1: the tail fan at the cached points")
    tailfan = tailfan_table_a1(tailfan_design)
    sections, figs = [], []
    text = [t.check for t in tables.values()] + [tailfan.check]
    rows = []
    for h, t in tables.items():
        if t.fresh:
            rows += [{"health": h, **r} for r in _table_rows(t, t.paper, "turboelectric vs pyCycle (CEA), cached")]
    sections.append({"title": TITLE, "text": text + [
        "pyCycle (NASA's open steady-state cycle code, the role NPSS plays in the paper) is handed what our steady "
        "solution runs on — fuel flow, VBV, VAFN, extraction, health scalars — and each model computes its own flows, "
        "pressures and temperatures; a difference is 100·(ours − pyCycle)/pyCycle, averaged over the stations of a "
        "path and the points, Table 1's layout. What this can show: the same stations from the same inputs over the "
        "whole envelope. What it cannot: a map or design input common to both models, and anything transient."],
        "tables": [rows] if rows else []})
    if any(t.fresh for t in tables.values()):
        figs.append(_station_means_figure(folder, tables))
    new = tables["new"]
    if new.fresh and new.cruise_index is not None:
        figs.append(_figure_a1(folder, new.rows, new.cruise_index, "new"))
    if figs:
        sections.append({"title": "Station by station (Fig. A.1 at cruise)", "figures": figs})
    if tailfan.fresh:
        sections.append({"title": "Tail fan (Table A.1)",
                         "text": f"{tailfan.points} points: every flight condition at four corrected speeds, "
                                 "nozzle at its design area; pyCycle's inlet is handed our BLI recovery, so the fan, "
                                 "duct and nozzle are compared (stations 2, 13, 18).",
                         "tables": [[{"source": "turboelectric vs pyCycle (CEA), cached",
                                      **{f"{q}_pct": getattr(tailfan, f"{q}_pct") for q in QUANTITIES}},
                                     {"source": "T-MATS vs NPSS (paper)", **dict(PAPER_TABLE_A1.items())}]]})
    sections.append({"title": "Where the models differ by construction",
                     "tables": [[{"what": a, "difference": b} for a, b in MODEL_DIFFERENCES]]})
    per_point = [{"health": h, "index": r["index"], "alt_m": r["alt_m"], "mach": r["mach"], "Nfc_pct": r["nfc_pct"],
                  "station": st, **{f"{q}_diff_pct": d[q] for q in QUANTITIES}}
                 for h, t in tables.items() if t.fresh for r in t.rows for st, d in r["stations"].items()]
    if per_point:
        write_rows(folder / "table1_points.csv", per_point)
        sections[0]["links"] = [("every point and station, ours − pyCycle [%]", "table1_points.csv")]
    live_summary = None
    if live_points > 0:
        say(f"{live_points} live pyCycle points")
        live = run_validation(live_points, "new", "CEA", say, system=system)
        live_summary = LiveValidation(points=len(live.points), failed_points=len(live.failed_points),
                                      core=live.core, bypass=live.bypass, per_point_s=live.seconds_per_point)
        sections.append({"title": "Live pyCycle points (--validate-live)",
                         "text": f"{len(live.points)} envelope points run in pyCycle now "
                                 f"({len(live.failed_points)} it did not solve from our start).",
                         "tables": [_table_rows(live_summary, PAPER_TABLE1.new,
                                                "turboelectric vs pyCycle (CEA), live")]})
    write_report(folder, TITLE, sections)
    return ValidationSummary(new=dataclasses.replace(tables["new"], rows=None),
                             eol=dataclasses.replace(tables["eol"], rows=None), tailfan=tailfan, live=live_summary)
