"""Benchmark: the detailed electrical model on the FAA takeoff transient (issue 6's goal: the
whole 10 s transient in under 20 s on one core), beside its anchor, the power-flow closed
loop that produced the transient, in the same run. Also the step's accuracy: the run at
DT_S against one at half the step.

Run with `taskset -c 0 .venv/bin/python benchmarks/bench_electrical.py [--out FILE]` for the
one-core figure (the JSON records how many cores the process could use). --smoke: 0.6 s
of the takeoff (the lever moved at 0.15 s), each run timed once.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import jax
import numpy as np
from _common import add_smoke, controller_for, finish, median_wall_s, start_smoke


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/electrical.json"))
    add_smoke(ap)
    args = ap.parse_args()
    start_smoke(args.smoke)
    short = {"duration_s": 0.6, "step_time_s": 0.15} if args.smoke else {}
    repeats = 1 if args.smoke else 3

    from turboelectric.api import default_system
    from turboelectric.control.closed_loop import DT, simulate_closed_loop
    from turboelectric.electrical.detailed import DT_S, settle, simulate
    from turboelectric.studies.electrical_compare import detailed_system, fan_map_table, transient_inputs
    from turboelectric.studies.takeoff import EGT_RAISE, takeoff_profile

    system = default_system()
    ctrl = controller_for(system, EGT_RAISE, args.smoke)
    profile = takeoff_profile(**short)
    t0 = time.perf_counter()
    result = simulate_closed_loop(system, ctrl, profile)
    closed_loop_cold_s = time.perf_counter() - t0
    closed_loop_s = median_wall_s(lambda: jax.block_until_ready(simulate_closed_loop(system, ctrl, profile).t), repeats)
    dsys = detailed_system(system, ctrl)
    # the detailed shaft loaded by the fan's own map, as the study drives it (electrical_compare.compare)
    u = transient_inputs(system, result, fan_map_table(system, result, profile))
    x0 = jax.jit(settle)(dsys, jax.tree_util.tree_map(lambda v: v[0], u))
    run = jax.jit(simulate, static_argnames=("sample_dt", "dt"))
    t0 = time.perf_counter()
    jax.block_until_ready(run(dsys, x0, u, DT))
    detailed_cold_s = time.perf_counter() - t0
    detailed_s = median_wall_s(lambda: jax.block_until_ready(run(dsys, x0, u, DT)), repeats)
    simulated = DT * (u.T_load.shape[0] - 1)
    fine = run(dsys, x0, u, DT, dt=DT_S / 2)[1]
    coarse = run(dsys, x0, u, DT)[1]
    step_error = {k: float(np.max(np.abs(np.asarray(coarse[k]) - np.asarray(fine[k])))
                         / max(float(np.max(np.abs(np.asarray(fine[k])))), 1e-30))
                  for k in ("P_gen_shaft", "P_motor_elec", "P_fan", "V_r")}
    finish({"simulated_s": simulated, "integrator_step_s": DT_S, "rk4_steps": int(round(simulated / DT_S)),
            "detailed_wall_s": detailed_s, "detailed_cold_s": detailed_cold_s,
            "simulated_s_per_wall_s": simulated / detailed_s,
            "anchor_power_flow_closed_loop_wall_s": closed_loop_s, "anchor_cold_s": closed_loop_cold_s,
            "detailed_over_power_flow": detailed_s / closed_loop_s,
            "step_error_vs_half_step_rel": step_error, "goal_wall_s": 20.0,
            "cores_available": len(os.sched_getaffinity(0))}, args.out, args.smoke)


if __name__ == "__main__":
    main()
