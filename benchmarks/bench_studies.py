"""Benchmark: the paper's studies on a designed controller, each timed cold (first call,
with compilation) and warm: the 726-point PWLM step study and the cruise power-split
sweep (two conditions, three cases).

Run with `.venv/bin/python benchmarks/bench_studies.py [--out FILE]`. --smoke: 1 s of the
step study and the nominal case alone at one condition of the sweep, on the test session's
controller when it hands one over (no design timed).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import turboelectric  # noqa: F401  (x64)
from _common import add_smoke, controller_for, finish, smoke_controller_file, start_smoke
from turboelectric.api import default_system
from turboelectric.control.design import design_controller
from turboelectric.studies.envelope_response import envelope_response
from turboelectric.studies.powersplit import run_sweeps
from turboelectric.units import FT


def _twice(fn):
    t = time.perf_counter()
    fn()
    cold = time.perf_counter() - t
    t = time.perf_counter()
    fn()
    return cold, time.perf_counter() - t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench/studies.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    system = default_system()
    if smoke_controller_file(args.smoke) is None:
        t = time.perf_counter()
        ctrl = design_controller(system, egt_raise=0.05)
        result = {"controller_design_s": time.perf_counter() - t}
    else:  # a smoke run flies the test session's controller
        ctrl, result = controller_for(system, 0.05, args.smoke), {}
    step = {"duration_s": 1.0} if args.smoke else {}
    cold, warm = _twice(lambda: envelope_response(ctrl, **step))
    result["envelope_726_steps"] = {"cold_s": cold, "warm_s": warm, "ms_per_point_warm": warm / 726 * 1e3}
    conditions = ((35000 * FT, 0.75), (35000 * FT, 0.80))
    sweeps = {"conditions": conditions[:1], "cases": ("nominal",)} if args.smoke else {"conditions": conditions}
    cold, warm = _twice(lambda: run_sweeps(system, ctrl, **sweeps))
    result["powersplit_2_conditions_3_cases"] = {"cold_s": cold, "warm_s": warm}
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
