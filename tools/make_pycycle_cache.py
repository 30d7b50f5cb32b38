"""Make the cached pyCycle results the regular tests compare our GTF against.

    .venv/bin/python tools/make_pycycle_cache.py --health new           # all 726 points (about an hour)
    .venv/bin/python tools/make_pycycle_cache.py --health eol --points 120

Runs `turboelectric.validation.compare.run_validation` (pyCycle CEA, handed our solution's
inputs) and writes src/turboelectric/validation/data/pycycle_<health>.csv: per point the
inputs pyCycle was handed and pyCycle's W [kg/s], Pt [Pa], Tt [K] at every compared station
and its net thrust [N]; points pyCycle did not solve are rows with their reason. The file's
comment lines record how it was made. Needs the optional extra turboelectric[validate].
"""

from __future__ import annotations

import argparse
import datetime
import sys

from turboelectric.validation.cache import CACHE_DIR, write_cache
from turboelectric.validation.compare import run_validation


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--health", choices=("new", "eol"), default="new")
    ap.add_argument("--points", type=int, default=None, help="a spread sample instead of all 726")
    ap.add_argument("--thermo", choices=("CEA", "TABULAR"), default="CEA")
    args = ap.parse_args()
    result = run_validation(args.points, args.health, args.thermo, progress=lambda s: print(s, flush=True))
    command = "tools/make_pycycle_cache.py " + " ".join(sys.argv[1:])
    path = write_cache(result, CACHE_DIR / f"pycycle_{args.health}.csv", command,
                       datetime.date.today().isoformat())
    print(f"written {path}: {len(result['points'])} points, {len(result['failed_points'])} failed")


if __name__ == "__main__":
    main()
