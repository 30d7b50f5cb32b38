"""Benchmark: open-loop STARC-ABL transient (two GTFs + tail fan + network) and the
linearization of all 726 envelope points.

Run with `.venv/bin/python benchmarks/bench_transient.py [--out FILE]`. Reports, after
compilation: steps per second and the real-time factor at the 0.015 s step for RK4 and
Euler, on a held steady state (one residual evaluation per stage) and through a 3 % fuel
step (chord Newton iterations); the cost of recording every output; eight cases run side by
side with vmap; the single-GTF transient for comparison; the batched linearization of the
726 points; and peak resident memory. --smoke: 0.3 s simulated, the Euler step alone
(RK4 runs the same code with another Butcher table), no batch and no GTF alone (two
more programs to compile, a vmap and a plant of those it runs).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import turboelectric  # noqa: F401  (x64)
from _common import add_smoke, finish, start_smoke
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.pwlm import build_pwlm
from turboelectric.solvers.starc_steady import plant_unknowns, solve_starc_steady
from turboelectric.solvers.steady import solve_steady
from turboelectric.solvers.transient import check_transient, simulate
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.gtf_dynamics import GTFPlant, gtf_plant, scaled_inertias
from turboelectric.systems.operating import baseline_inputs, baseline_starc_inputs
from turboelectric.systems.starc_abl import build_starc_design, starc_plant
from turboelectric.systems.tailfan_design import design_tailfan

DT = 0.015
SECONDS = 10.0


def _series(u, n):
    return jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (n,) + jnp.shape(v)), u)


def _time(fn, *args, repeats=3):
    jax.block_until_ready(fn(*args))  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench/transient.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    seconds = 0.3 if args.smoke else SECONDS
    n = int(seconds / DT)
    gtf = design_gtf()
    system = build_starc_design(gtf, design_tailfan())
    inp = baseline_starc_inputs(10668.0, 0.78, 90.0, P_LP_ext_guess=2.0e6 / 2 / 0.88)
    ss = solve_starc_steady(system, inp, gtf_nfc_pct=[90.0, 90.0], tf_power_W=2.0e6)
    u, s0, x0 = ss.inputs, ss.states, plant_unknowns(ss.newton.x)
    stepped = dataclasses.replace(u, gtf1=dataclasses.replace(u.gtf1, Wf=u.gtf1.Wf * 1.03),
                                  gtf2=dataclasses.replace(u.gtf2, Wf=u.gtf2.Wf * 1.03))
    result = {"dt_s": DT, "simulated_s": seconds, "steps": n}
    for method in ("euler",) if args.smoke else ("rk4", "euler"):
        run = jax.jit(lambda s0, x0, U, m=method: simulate(starc_plant, system, s0, x0, U, DT, method=m,
                                                           outputs=False))
        for case, U in (("hold", _series(u, n)), ("fuel_step", _series(stepped, n))):
            t, res = _time(run, s0, x0, U)
            check_transient(res)
            result[f"starc_{method}_{case}"] = {
                "wall_s": t, "steps_per_s": n / t, "real_time_factor": seconds / t,
                "newton_iterations_per_step": float(np.mean(np.asarray(res.iterations))),
                "jacobians": int(np.sum(np.asarray(res.jacobians)))}
    # the same run recording every output of every instant (the post-pass)
    run = jax.jit(lambda s0, x0, U: simulate(starc_plant, system, s0, x0, U, DT, method="euler"))
    t, res = _time(run, s0, x0, _series(stepped, n))
    result["starc_euler_fuel_step_all_outputs"] = {"wall_s": t, "real_time_factor": seconds / t,
                                                   "output_leaves": len(jax.tree_util.tree_leaves(res.outputs))}
    env = solve_envelope(gtf)
    t, pw = _time(lambda: build_pwlm(gtf, envelope=env))
    result["linearize_726_points_s"] = t
    result["linearize_s_per_point"] = t / 726
    if args.smoke:
        # the batch and the GTF alone are two more programs of their own to compile, each
        # the vmap or the plant of a program above: left out of the suite's smoke run
        finish(result, args.out, args.smoke)
        return
    # independent cases side by side (vmap): the per-step cost is dominated by launching
    # XLA kernels, not by arithmetic, so a batch costs little more than one case
    cases = 8
    scale = jnp.linspace(1.0, 1.03, cases)
    batch = jax.vmap(lambda k: dataclasses.replace(stepped, gtf1=dataclasses.replace(stepped.gtf1, Wf=u.gtf1.Wf * k),
                                                   gtf2=dataclasses.replace(stepped.gtf2, Wf=u.gtf2.Wf * k)))(scale)
    Ub = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v[:, None], (cases, n) + v.shape[1:]), batch)
    run = jax.jit(jax.vmap(lambda U: simulate(starc_plant, system, s0, x0, U, DT, method="euler", outputs=False)))
    t, res = _time(run, Ub)
    result["starc_euler_fuel_step_batch"] = {"cases": cases, "wall_s": t, "real_time_factor_each": seconds / t,
                                             "real_time_factor_aggregate": cases * seconds / t}
    # one GTF alone, for scale
    plant = GTFPlant(gtf, scaled_inertias(gtf))
    g = solve_steady(gtf, baseline_inputs(10668.0, 0.78, 90.0), nfc_target=90.0)
    gu = dataclasses.replace(g.inputs, P_LP_ext=g.outputs.P_LP_ext, LP_ext_max_fraction=jnp.asarray(1.0))
    run = jax.jit(lambda s0, x0, U: simulate(gtf_plant, plant, s0, x0, U, DT, outputs=False))
    t, _ = _time(run, jnp.stack([g.outputs.N_L, g.outputs.N_H]), g.newton.x[:7], _series(gu, n))
    result["gtf_alone_rk4_hold"] = {"wall_s": t, "real_time_factor": seconds / t}
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
