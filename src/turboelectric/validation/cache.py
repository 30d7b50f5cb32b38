"""The cached pyCycle results (validation/data/pycycle_<health>.csv for the GTF,
pycycle_tailfan.csv for the tail fan): written by tools/make_pycycle_cache.py, read by the
regular tests and the report's Table 1 stage (`validation.table1`), which compare the current
model against pyCycle's numbers without running pyCycle."""

from __future__ import annotations

import csv
import json
import os
from importlib import metadata
from pathlib import Path

from turboelectric.validation.compare import ValidationRun
from turboelectric.validation.pycycle_gtf import BYPASS_STATIONS, CORE_STATIONS
from turboelectric.validation.pycycle_tailfan import TAILFAN_STATIONS, TailfanComparison

CACHE_DIR = Path(__file__).parent / "data"
HANDED = ("dT_isa", "Wf_kg_s", "Wf_ours_kg_s", "VBV", "VAFN", "P_LP_ext_W", "P_HP_ext_W")
STATIONS = tuple(st for _, st in CORE_STATIONS + BYPASS_STATIONS)
COLUMNS = (("index", "alt_m", "mach", "nfc_pct", "status") + HANDED + ("Fn_N",)
           + tuple(f"{q}_{st}" for st in STATIONS for q in ("W", "Pt", "Tt")))

TAILFAN_HANDED = ("recovery", "N_rad_s")
TAILFAN_STATION_NAMES = tuple(st for _, st in TAILFAN_STATIONS)
TAILFAN_COLUMNS = (("alt_m", "mach", "Nc_pct", "status") + TAILFAN_HANDED
                   + tuple(f"{q}_{st}" for st in TAILFAN_STATION_NAMES for q in ("W", "Pt", "Tt")))


def _version(pkg):
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "not installed"


def _made_by(command: str, date: str) -> str:
    return (f"# made by: {command} on {date}; om-pycycle {_version('om-pycycle')}, openmdao "
            f"{_version('openmdao')}, numpy {_version('numpy')}")


def write_cache(result: ValidationRun, path: Path, command: str, date: str) -> Path:
    """Write `run_validation`'s result as the cache file (atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    with open(tmp, "w", newline="") as f:
        f.write(f"{_made_by(command, date)}; thermo {result.thermo}; fuel handed "
                f"{result.fuel} (scale {result.fuel_scale:.9f}); health {result.health}\n")
        f.write("# units: W kg/s, Pt Pa, Tt K, Fn N, extraction W; stations SAE ARP755 as systems.gtf\n")
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in result.points:
            st = r["pycycle"]["stations"]
            w.writerow([r["index"], r["alt_m"], r["mach"], r["nfc_pct"], "converged"]
                       + [repr(r["handed"][k]) for k in HANDED] + [repr(r["pycycle"]["Fn_N"])]
                       + [repr(v) for s in STATIONS for v in st[s]])
        for r in result.failed_points:
            w.writerow([r["index"], r["alt_m"], r["mach"], "", "failed: " + r["reason"]] + [""] * (len(COLUMNS) - 5))
    os.replace(tmp, path)
    return path


def read_cache(health: str = "new") -> list[dict]:
    """The cached points of one health: dicts with the columns above as floats (status a
    string; stations as {station: (W, Pt, Tt)})."""
    path = CACHE_DIR / f"pycycle_{health}.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    out = []
    for r in rows:
        rec = {"index": int(r["index"]), "status": r["status"]}
        if r["status"] == "converged":
            rec.update({k: float(r[k]) for k in ("alt_m", "mach", "nfc_pct", "Fn_N") + HANDED})
            rec["stations"] = {st: tuple(float(r[f"{q}_{st}"]) for q in ("W", "Pt", "Tt")) for st in STATIONS}
        out.append(rec)
    return out


def write_tailfan_cache(result: TailfanComparison, path: Path, command: str, date: str) -> Path:
    """Write `pycycle_tailfan.compare_tailfan`'s result as the tail fan's cache (atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    with open(tmp, "w", newline="") as f:
        f.write(f"{_made_by(command, date)}; thermo {result.thermo}; nozzle at its design area\n")
        f.write(f"# design: {json.dumps(result.design)}\n")
        f.write("# units: W kg/s, Pt Pa, Tt K, N rad/s; recovery the fan-face Pt over the free stream's\n")
        w = csv.writer(f)
        w.writerow(TAILFAN_COLUMNS)
        for r in result.points:
            st = r["pycycle"]["stations"]
            w.writerow([repr(r[k]) for k in ("alt_m", "mach", "Nc_pct")] + ["converged"]
                       + [repr(r["handed"][k]) for k in TAILFAN_HANDED]
                       + [repr(v) for s in TAILFAN_STATION_NAMES for v in st[s]])
        for r in result.failed_points:
            w.writerow([repr(r[k]) for k in ("alt_m", "mach", "Nc_pct")] + ["failed: " + r["reason"]]
                       + [""] * (len(TAILFAN_COLUMNS) - 4))
    os.replace(tmp, path)
    return path


def read_tailfan_cache() -> tuple[list[dict], dict | None]:
    """The tail fan's cached points (dicts of floats; status a string; stations as
    {station: (W, Pt, Tt)}) and the design pyCycle's tail fan was made on (None in a cache
    that does not record it)."""
    with open(CACHE_DIR / "pycycle_tailfan.csv", newline="") as f:
        lines = list(f)
    design = next((json.loads(ln[len("# design: "):]) for ln in lines if ln.startswith("# design: ")), None)
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    out = []
    for r in rows:
        rec = {"status": r["status"], **{k: float(r[k]) for k in ("alt_m", "mach", "Nc_pct")}}
        if r["status"] == "converged":
            rec.update({k: float(r[k]) for k in TAILFAN_HANDED})
            rec["stations"] = {st: tuple(float(r[f"{q}_{st}"]) for q in ("W", "Pt", "Tt"))
                               for st in TAILFAN_STATION_NAMES}
        out.append(rec)
    return out, design
