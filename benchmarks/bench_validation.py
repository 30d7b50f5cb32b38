"""Benchmark: our GTF and the pyCycle model of it (validation/pycycle_gtf) on the same
operating points, in one run: seconds per point of each and their ratio.

Ours: the same points solved one at a time (warm, jitted, the interactive case) and all
726 in one batched call (per point). pyCycle: each point's off-design solve, started from
our solution (what `turboelectric validate` does), CEA and tabular thermo.

Run with `.venv/bin/python benchmarks/bench_validation.py [--points N] [--out FILE]`.
Needs the optional extra turboelectric[validate]. --smoke: one point, pyCycle on tabular
thermo alone (CEA makes the same calls on its slower gas).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import turboelectric  # noqa: E402,F401  (enables x64)
from _common import add_smoke, finish, start_smoke  # noqa: E402


def ours(points: np.ndarray) -> dict:
    from turboelectric.api import default_design
    from turboelectric.solvers.envelope import solve_envelope
    from turboelectric.solvers.steady import solve_steady

    design = default_design()
    env = jax.block_until_ready(solve_envelope(design))
    t = time.perf_counter()
    env = jax.block_until_ready(solve_envelope(design))
    batched = (time.perf_counter() - t) / 726.0
    one = lambda i: jax.tree_util.tree_map(lambda v: v[i], env.inputs)  # noqa: E731
    solve_steady(design, one(int(points[0])), x0=env.newton.x[int(points[0]), :9])  # compile
    t = time.perf_counter()
    for i in points:
        jax.block_until_ready(solve_steady(design, one(int(i)), x0=jnp.asarray(env.newton.x[int(i), :9])).outputs.Fn)
    single = (time.perf_counter() - t) / points.size
    return {"single_point_s": single, "batched_per_point_s": batched}


def main() -> None:
    from turboelectric.validation.compare import run_validation, sample_points

    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/validation.json"))
    add_smoke(ap)
    args = ap.parse_args()
    start_smoke(args.smoke)
    if args.smoke:
        args.points = 1
    pts = sample_points(args.points)
    result = {"points": int(pts.size), "turboelectric": ours(pts)}
    thermos = ("TABULAR",) if args.smoke else ("CEA", "TABULAR")
    for thermo in thermos:
        r = run_validation(args.points, "new", thermo)
        result[f"pycycle_{thermo}"] = {"per_point_s": r.seconds_per_point.pycycle,
                                       "design_s": r.design.pycycle_design_s,
                                       "failed": len(r.failed_points)}
    t = result["turboelectric"]
    for thermo in thermos:
        p = result[f"pycycle_{thermo}"]["per_point_s"]
        result[f"ratio_pycycle_{thermo}_over_ours_single"] = p / t["single_point_s"]
        result[f"ratio_pycycle_{thermo}_over_ours_batched"] = p / t["batched_per_point_s"]
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
