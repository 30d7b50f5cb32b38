"""Benchmark: the 726-point batched steady solve against pyCycle off-design solves, one run.

Run with `make bench` (or `.venv/bin/python benchmarks/bench_steady.py [--out FILE]`).
Reports compile time, batched solve time (median of repeats, after compilation), seconds
per operating point, peak resident memory, and pyCycle's seconds per off-design point
(CEA and tabular thermo) measured in the same process, with the ratio. --smoke: two
repeats (the new and the end-of-life engine) and one pyCycle point on tabular thermo (CEA
makes the same calls on its slower gas).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import turboelectric  # noqa: E402,F401  (enables x64)
from turboelectric.solvers.envelope import solve_envelope  # noqa: E402
from turboelectric.systems.gtf_design import design_gtf  # noqa: E402
from turboelectric.systems.parameters import END_OF_LIFE  # noqa: E402
from _common import add_smoke, finish, peak_rss_mib, start_smoke  # noqa: E402


def bench_turboelectric(repeats: int) -> dict:
    t0 = time.perf_counter()
    design = design_gtf()
    t_design = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = jax.block_until_ready(solve_envelope(design, check=False))
    t_first = time.perf_counter() - t0
    times = []
    for k in range(repeats):
        health = END_OF_LIFE if k % 2 else None
        t0 = time.perf_counter()
        jax.block_until_ready(solve_envelope(design, health, check=False) if health else solve_envelope(design, check=False))
        times.append(time.perf_counter() - t0)
    status = np.asarray(res.newton.status)
    t = float(np.median(times))
    return {"design_s": t_design, "first_call_s_incl_compile": t_first, "batched_726_s_median": t,
            "batched_726_s_all": times, "s_per_point": t / status.size, "points": int(status.size),
            "converged": int((status == 0).sum()), "max_residual_norm": float(np.max(np.asarray(res.newton.residual_norm))),
            "mean_newton_iterations": float(np.mean(np.asarray(res.newton.iterations))),
            "peak_rss_MiB_after": peak_rss_mib(), "jax_backend": jax.default_backend()}


def bench_pycycle(points: int, methods=("CEA", "TABULAR")) -> dict:
    try:
        import pycycle_reference  # noqa: PLC0415
    except ImportError as err:  # the validate extra is not installed
        return {"error": f"pyCycle not available: {err}"}
    out = {}
    for method in methods:
        r = pycycle_reference.time_offdesign(n_points=points, thermo_method=method)
        out[method] = {"s_per_offdesign_point": r["mean_od_solve_s_per_od_point"],
                       "run_model_s_per_point": r["mean_run_model_s_per_od_point"],
                       "newton_iterations_per_point": r["mean_newton_iters_per_od_point"],
                       "converged": f'{r["n_converged"]}/{len(r["offdesign"])}',
                       "design_TSFC_lbm_per_lbf_h": r["design"].get("TSFC_lbm_per_lbf_h"), "versions": r["versions"]}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=6)
    ap.add_argument("--pycycle-points", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("out/bench/steady.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    if args.smoke:
        args.repeats, args.pycycle_points = 2, 1
    ours = bench_turboelectric(args.repeats)
    theirs = bench_pycycle(args.pycycle_points, ("TABULAR",) if args.smoke else ("CEA", "TABULAR"))
    result = {"turboelectric": ours, "pycycle": theirs}
    for method, r in theirs.items() if isinstance(theirs, dict) else ():
        if isinstance(r, dict) and "s_per_offdesign_point" in r:
            result[f"speedup_per_point_vs_pycycle_{method}"] = r["s_per_offdesign_point"] / ours["s_per_point"]
    result["peak_rss_MiB"] = peak_rss_mib()
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
