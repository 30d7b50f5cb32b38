"""Benchmark: the closed-loop STARC-ABL (two FADECs, tail-fan controller, schedules, plant)
on the FAA takeoff profile, and the controller design.

Run with `.venv/bin/python benchmarks/bench_closed_loop.py [--out FILE]`. Reports the
time of each design stage (first call, with compilation), the closed-loop real-time factor
at the 0.015 s sample time after compilation (Euler and RK4 plant steps) with the chord
iterations and Jacobians per step, the same loop holding idle (its floor: no iterations),
three cases side by side with vmap, and peak resident memory. --smoke: 0.6 s of the
takeoff (the lever moved at 0.15 s) and the Euler loop alone (RK4 runs the same code with
another Butcher table), no vmapped batch (one more program to compile).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import turboelectric  # noqa: F401  (x64)
from _common import add_smoke, controller_for, finish, median_wall_s, smoke_controller_file, start_smoke
from turboelectric.api import default_system
from turboelectric.control.closed_loop import run_closed_loop, trim
from turboelectric.control.design import design_controller
from turboelectric.studies.takeoff import CASES, DT, EGT_RAISE, takeoff_profile


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench/closed_loop.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    short = {"duration_s": 0.6, "step_time_s": 0.15} if args.smoke else {}
    system = default_system()
    stages = {}
    t_last = [time.perf_counter()]

    def mark(name):
        now = time.perf_counter()
        stages[name] = now - t_last[0]
        t_last[0] = now

    if smoke_controller_file(args.smoke) is not None:
        # the test session's controller: its design is the session's, timed by a full run
        ctrl = controller_for(system, EGT_RAISE, args.smoke)
    else:
        names = iter(["schedules_s", "pwlm_s", "gtf_gains_s", "tailfan_gains_s", "accel_schedule_s"])
        t0 = time.perf_counter()
        ctrl = design_controller(system, egt_raise=EGT_RAISE, progress=lambda s: mark(next(names, "other"))
                                 if s != "schedules on the envelope" else None)
        mark(next(names))  # the last stage ends with the design (limits and power management are quick)
        stages["design_total_s"] = time.perf_counter() - t0
    prof = takeoff_profile(**short)
    n = prof.pla_deg.shape[0]
    result = {"dt_s": DT, "steps": n, "simulated_s": n * DT}
    if stages:
        result["design"] = stages
    state0, base, _ = trim(system, ctrl, prof, system.health.pair("mixed"))
    runs = {}
    for method in ("euler",) if args.smoke else ("euler", "rk4"):
        run = runs[method] = jax.jit(lambda s0, p, m=method: run_closed_loop(system, ctrl, s0, base, p, DT, method=m))
        t = time.perf_counter()
        res = jax.block_until_ready(run(state0, prof))
        compile_s = time.perf_counter() - t
        wall = median_wall_s(lambda run=run: jax.block_until_ready(run(state0, prof)))
        it, jac = np.asarray(res.records["iterations"]), np.asarray(res.records["jacobians"])
        result[f"closed_loop_{method}"] = {"compile_and_first_run_s": compile_s, "wall_s": wall,
                                           "real_time_factor": n * DT / wall, "us_per_step": wall / n * 1e6,
                                           "chord_iterations_per_step": float(it.mean()),
                                           "jacobians_per_step": float(jac.mean())}
    # the floor: the same loop holding flight idle (no chord iteration needed)
    # (same shapes: the compiled Euler loop serves it)
    hold = takeoff_profile(pla_to=51.0, **short)
    wall = median_wall_s(lambda: jax.block_until_ready(runs["euler"](state0, hold)))
    result["closed_loop_euler_idle_hold"] = {"wall_s": wall, "real_time_factor": n * DT / wall,
                                             "us_per_step": wall / n * 1e6}
    if args.smoke:
        # the vmapped batch is one more program of its own to compile (the loop above,
        # vmapped): left out of the suite's smoke run
        finish(result, args.out, args.smoke)
        return
    # the three takeoff cases at once
    trims = [trim(system, ctrl, prof, h)[:2] for h in (system.health.pair(c) for c in CASES)]
    stacked = jax.tree_util.tree_map(lambda *v: jnp.stack(v), *trims)
    run = jax.jit(jax.vmap(lambda s0, b: run_closed_loop(system, ctrl, s0, b, prof, DT)))
    jax.block_until_ready(run(*stacked))
    t = time.perf_counter()
    jax.block_until_ready(run(*stacked))
    wall = time.perf_counter() - t
    result["closed_loop_euler_3_cases_vmap"] = {"wall_s": wall, "real_time_factor_each": n * DT / wall,
                                                "real_time_factor_aggregate": 3 * n * DT / wall}
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
