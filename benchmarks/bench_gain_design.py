"""Benchmark: PI gain design of the Fig. 8 loop at the 726 GTF envelope points and at the
tail-fan nodes, and its verification in python-control.

Run with `.venv/bin/python benchmarks/bench_gain_design.py [--out FILE]`. Reports, after
compilation: the design of all 726 GTF loops (one batched call), the same with a crossover
target out of reach (the bisection path), python-control margins and closed-loop poles of
every loop and step_info on a sample; the tail fan's operating-point solve and
linearization, and its design; and what the designs achieved (crossover, margins, rise
times). --smoke: one repeat of each call and step_info on three nodes.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import numpy as np

import turboelectric  # noqa: F401  (x64)
from _common import add_smoke, finish, start_smoke
from turboelectric.control.gain_design import (GTF_LOOP, TAILFAN_LOOP, build_tailfan_plant, design_gains,
                                               design_tailfan_gains, loop_report)
from turboelectric.solvers.pwlm import build_pwlm
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.tailfan_design import design_tailfan

STEP_SAMPLE = 40


def _time(fn, *args, repeats=3):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return first, float(np.median(times)), out


def _achieved(table, report):
    a = lambda v: np.asarray(v)  # noqa: E731
    return {"nodes": int(a(table.Kp).size), "wc_rad_s": [float(a(table.wc).min()), float(a(table.wc).max())],
            "min_gm_db": float(report.gm_db.min()), "min_pm_deg": float(report.pm_deg.min()),
            "max_closed_loop_pole_real": float(report.max_pole_real.max()),
            "rise_time_s": [float(a(table.rise_time_s).min()), float(a(table.rise_time_s).max())],
            "max_overshoot_pct": float(a(table.overshoot_pct).max()),
            "Kp": [float(a(table.Kp).min()), float(a(table.Kp).max())],
            "Ki": [float(a(table.Ki).min()), float(a(table.Ki).max())]}


def _verify(table, plant, spec, result, key, step_sample=STEP_SAMPLE):
    t0 = time.perf_counter()
    rep = loop_report(table, plant, spec)
    result[f"{key}_python_control_margins_all_s"] = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    nodes = [np.unravel_index(j, table.Kp.shape) for j in rng.choice(table.Kp.size, step_sample, replace=False)]
    t0 = time.perf_counter()
    steps = loop_report(table, plant, spec, nodes, step=True)
    result[f"{key}_python_control_step_info_per_node_s"] = (time.perf_counter() - t0) / step_sample
    result[f"{key}_achieved"] = _achieved(table, rep) | {
        "python_control_max_overshoot_pct_sample": float(steps.overshoot_pct.max()),
        "python_control_rise_time_s_sample": [float(steps.rise_time_s.min()), float(steps.rise_time_s.max())]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench/gain_design.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    repeats, step_sample = (1, 3) if args.smoke else (3, STEP_SAMPLE)
    result = {}
    t0 = time.perf_counter()
    pwlm = jax.block_until_ready(build_pwlm(design_gtf()))
    result["gtf_pwlm_build_s_with_compilation"] = time.perf_counter() - t0
    first, t, table = _time(design_gains, pwlm, repeats=repeats)
    result["gtf_design_726_first_call_s"] = first
    result["gtf_design_726_s"] = t
    _verify(table, pwlm, GTF_LOOP, result, "gtf", step_sample)
    fast = dataclasses.replace(GTF_LOOP, wc_target=20.0)
    first, t, fast_table = _time(design_gains, pwlm, fast, repeats=repeats)
    result["gtf_design_726_bisection_first_call_s"] = first
    result["gtf_design_726_bisection_s"] = t
    result["gtf_bisection_wc_rad_s"] = [float(np.min(fast_table.wc)), float(np.max(fast_table.wc))]

    tf = design_tailfan()
    t0 = time.perf_counter()
    tf_plant = jax.block_until_ready(build_tailfan_plant(tf))
    result["tailfan_plant_build_s_with_compilation"] = time.perf_counter() - t0
    first, t, tf_table = _time(design_tailfan_gains, tf_plant, repeats=repeats)
    result["tailfan_design_first_call_s"] = first
    result["tailfan_design_s"] = t
    _verify(tf_table.gains, tf_plant.plant, TAILFAN_LOOP, result, "tailfan", step_sample)
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
