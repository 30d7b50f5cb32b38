"""The paper's Table 1, Table A.1 and Fig. A.1 for the report, from the committed pyCycle
caches (`validation.cache`), checked fresh: no pyCycle needed.

A cached point holds what pyCycle was handed (our own steady solution's fuel flow, VBV,
VAFN and extraction for the GTF; our fan-face recovery and shaft speed for the tail fan)
and pyCycle's stations. The comparison means something only while the current model still
produces those inputs: so the inputs are recomputed here from the current model (its
envelope solution) and compared first. If any moved, the cache is stale: the result says
which input, by how much, and the command that rebuilds the cache, and carries no table —
an old table next to a changed model would compare pyCycle with a model that no longer
exists.

Where the inputs match, our stations at those points are the model's answer to pyCycle's
inputs, so each difference is a modeling difference (what `pycycle_gtf.MODEL_DIFFERENCES`
names), never one model handed the other's answer: pyCycle is handed only inputs (fuel,
geometry, extraction, speed), and the flows, pressures and temperatures are each model's
own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from turboelectric.report.summary import Record, optional
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.tailfan import TailFanInputs
from turboelectric.validation.cache import HANDED, TAILFAN_HANDED, read_cache, read_tailfan_cache
from turboelectric.validation.compare import (
    PAPER_TABLE1,
    PAPER_TABLE_A1,
    QUANTITIES,
    CoreAndBypass,
    PathMeans,
    cruise_index,
)
from turboelectric.validation.pycycle_gtf import BYPASS_STATIONS, CORE_STATIONS
from turboelectric.validation.pycycle_tailfan import TAILFAN_STATIONS, tailfan_design_record

# How far a recomputed input may sit from the cached one and still be the same input:
# the cache stores repr() floats of a Newton solution converged far below this, so an
# unchanged model reproduces them to round-off; a changed parameter moves them by orders more.
INPUT_RTOL = 1e-8
INPUT_ATOL = {"dT_isa": 1e-9, "Wf_ours_kg_s": 1e-10, "VBV": 1e-10, "VAFN": 1e-10, "P_LP_ext_W": 1e-4,
              "P_HP_ext_W": 1e-4, "alt_m": 1e-6, "mach": 1e-10, "recovery": 1e-10, "N_rad_s": 1e-7,
              "Wf_kg_s": 1e-10}
REBUILD = {"new": ".venv/bin/python tools/make_pycycle_cache.py --health new",
           "eol": ".venv/bin/python tools/make_pycycle_cache.py --health eol --points 120",
           "tailfan": ".venv/bin/python tools/make_pycycle_cache.py --tailfan-speeds 4"}


@dataclass(frozen=True)
class CacheCheck:
    """Whether a cache's handed inputs are the current model's.

    fresh      every input of every compared point within tolerance
    points     points compared
    moved      {input: (largest relative change, at which point)} for those that moved
    rebuild    the command that makes the cache anew
    """

    fresh: bool
    points: int
    moved: dict
    rebuild: str

    def message(self, what: str) -> str:
        if self.fresh:
            return f"{what}: the cache's inputs are the current model's at all {self.points} points"
        worst = "; ".join(f"{k} by up to {100 * rel:.3g} % (at {'point ' if isinstance(where, int) else ''}{where})"
                          for k, (rel, where) in self.moved.items())
        return (f"{what}: the pyCycle cache is stale, the current model no longer gives the inputs it was "
                f"handed ({worst}); rebuild it with `{self.rebuild}` (needs turboelectric[validate])")


def check_inputs(ours: dict, cached: list[dict], labels: list, rebuild: str) -> CacheCheck:
    """Compare recomputed inputs `ours` {input: array over the cached points} with the
    cached ones (module notes)."""
    moved = {}
    for k, v in ours.items():
        a = np.asarray(v, float)
        b = np.array([r[k] for r in cached], float)
        bad = ~np.isfinite(a) | ~np.isfinite(b) | (np.abs(a - b) > INPUT_ATOL[k] + INPUT_RTOL * np.abs(b))
        if bad.any():
            rel = np.abs(a - b) / np.maximum(np.abs(b), INPUT_ATOL[k])
            rel = np.where(bad, np.where(np.isfinite(rel), rel, np.inf), -1.0)  # the worst of those that moved
            j = int(np.argmax(rel))
            moved[k] = (float(rel[j]), labels[j])
    return CacheCheck(fresh=not moved, points=len(cached), moved=moved, rebuild=rebuild)


def _differences(ours_stations, cached, k, station_names) -> dict:
    return {st: {q: 100.0 * (float(np.asarray(getattr(ours_stations[st], q))[k]) / cached["stations"][st][j] - 1.0)
                 for j, q in enumerate(QUANTITIES)} for st in station_names}


@dataclass(frozen=True)
class GTFTable1(Record):
    """Table 1 for one health state. Where the cache is fresh: the core and bypass means,
    `rows` (per point: index, alt_m, mach, nfc_pct, stations {station: {W, Pt, Tt}}) and
    the cruise point's index among them (None where cruise is not among the cached)."""

    health: str
    fresh: bool
    check: str
    points: int
    failed_points: int
    paper: CoreAndBypass
    core: PathMeans | None = optional()
    bypass: PathMeans | None = optional()
    rows: list[dict] | None = optional()
    cruise_index: int | None = optional()


@dataclass(frozen=True)
class TailfanTableA1(Record):
    """Table A.1: the tail fan's means over its stations, where the cache is fresh."""

    fresh: bool
    check: str
    points: int
    failed_points: int
    paper: PathMeans
    W_pct: float | None = optional()
    Pt_pct: float | None = optional()
    Tt_pct: float | None = optional()


def gtf_table1(envelope, health: str) -> GTFTable1:
    """Table 1 for one health from its cache against `envelope`, our 726-point steady
    envelope of that health on the baseline rules (`solvers.envelope.solve_envelope`).

    The paper's figures beside (T-MATS against NPSS); the means, rows and cruise index only
    where the cache is fresh."""
    rows = read_cache(health)
    n = int(np.size(envelope.newton.status))
    ok = [r for r in rows if r["status"] == "converged"]
    if not ok or any(not 0 <= r["index"] < n for r in ok):
        return GTFTable1(health=health, fresh=False, points=len(ok), failed_points=len(rows) - len(ok),
                         paper=getattr(PAPER_TABLE1, health),
                         check=f"Table 1, {health} engine: the pyCycle cache's points are not those of the current "
                               f"{n}-point envelope (stale); rebuild it with `{REBUILD[health]}`")
    idx = np.array([r["index"] for r in ok])
    u, o = envelope.inputs, envelope.outputs
    at = lambda v: np.asarray(v)[idx]  # noqa: E731
    ours = {"alt_m": at(u.alt_m), "mach": at(u.mach), "dT_isa": at(u.dT_isa), "Wf_ours_kg_s": at(u.Wf),
            "VBV": at(u.VBV), "VAFN": at(u.VAFN), "P_LP_ext_W": at(o.P_LP_ext), "P_HP_ext_W": at(o.P_HP_ext)}
    assert set(ours) <= set(HANDED) | {"alt_m", "mach"}
    check = check_inputs(ours, ok, [int(i) for i in idx], REBUILD[health])
    out = GTFTable1(health=health, fresh=check.fresh, check=check.message(f"Table 1, {health} engine"),
                    points=len(ok), failed_points=len(rows) - len(ok), paper=getattr(PAPER_TABLE1, health))
    if not check.fresh:
        return out
    names = [st for _, st in CORE_STATIONS + BYPASS_STATIONS]
    per_point = [{"index": int(i), "alt_m": r["alt_m"], "mach": r["mach"], "nfc_pct": r["nfc_pct"],
                  "stations": _differences(o.stations, r, int(i), names)} for i, r in zip(idx, ok, strict=True)]

    def means(stations):
        return PathMeans(**{f"{q}_pct": float(np.mean([abs(p["stations"][st][q]) for p in per_point
                                                        for _, st in stations])) for q in QUANTITIES})

    return dataclasses.replace(out, core=means(CORE_STATIONS), bypass=means(BYPASS_STATIONS), rows=per_point,
                               cruise_index=cruise_index() if cruise_index() in set(idx.tolist()) else None)


def tailfan_table_a1(design) -> TailfanTableA1:
    """Table A.1 from the tail fan's cache: our tail fan (`design`, a TailFanDesign) solved
    at the cached flight conditions and corrected speeds, its recovery and shaft speed
    checked against what pyCycle was handed, then W, Pt, Tt at stations 2, 13, 18.
    The means only where the cache (and the design pyCycle's fan was made on) is fresh."""
    rows, cached_design = read_tailfan_cache()
    ok = [r for r in rows if r["status"] == "converged"]
    col = lambda k: jnp.asarray([r[k] for r in ok])  # noqa: E731
    res = solve_tailfan(design, TailFanInputs(alt_m=col("alt_m"), mach=col("mach")), Nc_pct=col("Nc_pct"))
    o = res.outputs
    ours = {"recovery": np.asarray(o.recovery), "N_rad_s": np.asarray(o.N)}
    assert set(ours) == set(TAILFAN_HANDED)
    labels = [f"alt {r['alt_m']:.0f} m, Mach {r['mach']:.2f}, Nc {r['Nc_pct']:.0f} %" for r in ok]
    check = check_inputs(ours, ok, labels, REBUILD["tailfan"])
    # pyCycle's tail fan was designed on ours: a design change that moves no point's
    # handed inputs (the fan's efficiency, its pressure ratio) still makes the cache stale
    now = tailfan_design_record(design)
    moved = {}
    for k, v in (cached_design or {}).items():
        mine = now.get(k, np.inf)
        if not abs(mine - v) <= 1e-9 * max(abs(v), 1.0):
            moved[f"design {k}"] = (abs(mine - v) / max(abs(v), 1e-12), "the design point")
    if cached_design is None:
        moved["design"] = (float("inf"), "the cache's header, which records none")
    if moved:
        check = CacheCheck(fresh=False, points=check.points, moved={**check.moved, **moved}, rebuild=check.rebuild)
    out = TailfanTableA1(fresh=check.fresh, check=check.message("Table A.1, tail fan"), points=len(ok),
                         failed_points=len(rows) - len(ok), paper=PAPER_TABLE_A1)
    if not check.fresh:
        return out
    names = [st for _, st in TAILFAN_STATIONS]
    diffs = [_differences(o.stations, r, k, names) for k, r in enumerate(ok)]
    return dataclasses.replace(out, **{f"{q}_pct": float(np.mean([abs(d[st][q]) for d in diffs for st in names]))
                                       for q in QUANTITIES})
