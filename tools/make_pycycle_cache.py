"""Make the cached pyCycle results the regular tests compare our GTF against.

    .venv/bin/python tools/make_pycycle_cache.py --health new           # all 726 points (about an hour)
    .venv/bin/python tools/make_pycycle_cache.py --health eol --points 120
    .venv/bin/python tools/make_pycycle_cache.py --tailfan-speeds 4     # the tail fan (Table A.1)

Runs `turboelectric.validation.compare.run_validation` (pyCycle CEA, handed our solution's
inputs) and writes src/turboelectric/validation/data/pycycle_<health>.csv: per point the
inputs pyCycle was handed and pyCycle's W [kg/s], Pt [Pa], Tt [K] at every compared station
and its net thrust [N]; points pyCycle did not solve are rows with their reason. With
--tailfan-speeds N, the tail fan instead (pycycle_tailfan.csv): every flight condition at N
corrected speeds, the recovery and shaft speed handed and pyCycle's stations 2, 13, 18. The file's
comment lines record how it was made. Needs the optional extra turboelectric[validate].
"""

from __future__ import annotations

import argparse
import datetime
import sys

from turboelectric.validation.cache import CACHE_DIR, write_cache, write_tailfan_cache
from turboelectric.validation.compare import run_validation
from turboelectric.validation.pycycle_tailfan import compare_tailfan


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--health", choices=("new", "eol"), default="new")
    ap.add_argument("--points", type=int, default=None, help="a spread sample instead of all 726")
    ap.add_argument("--thermo", choices=("CEA", "TABULAR"), default="CEA")
    ap.add_argument("--tailfan-speeds", type=int, default=0, help="make the tail fan's cache instead")
    args = ap.parse_args()
    command = "tools/make_pycycle_cache.py " + " ".join(sys.argv[1:])
    date = datetime.date.today().isoformat()
    if args.tailfan_speeds > 0:
        result = compare_tailfan(args.tailfan_speeds, args.thermo, progress=lambda s: print(s, flush=True))
        path = write_tailfan_cache(result, CACHE_DIR / "pycycle_tailfan.csv", command, date)
        print(f"written {path}: {len(result.points)} points, {len(result.failed_points)} failed")
        return
    result = run_validation(args.points, args.health, args.thermo, progress=lambda s: print(s, flush=True))
    path = write_cache(result, CACHE_DIR / f"pycycle_{args.health}.csv", command, date)
    print(f"written {path}: {len(result.points)} points, {len(result.failed_points)} failed")


if __name__ == "__main__":
    main()
