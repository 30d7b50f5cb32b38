"""Benchmark: what one closed-loop step costs, part by part (issue 20's per-kernel profile).

The closed loop's program (`control.closed_loop._run_chunk`) spends a step in a few
kernels: the plant's evaluation (the flow balance of two GTFs, the tail fan and the
strings, with what the controllers measure), the chord solve that calls it, now and then
the plant's Jacobian and its inverse, the controllers (schedules, two FADECs, the tail-fan
controller), and after the scan the recorded signals at every step's solved state. This
script compiles each part on its own as a scan of `--steps` steps, vmapped over 1, CASE_BATCH,
WIDE_BATCH and 64 lanes (cases side by side), and times it; then it times the loop program itself on
the takeoff, whose settled steps are held (no plant evaluated). Each part's inputs move
from step to step (a relative 1e-9 that XLA cannot fold), as a loop's do; that scaling and
the sum of each part's outputs are timed with it.

From the parts it writes a cost model of a stepped step (plant evaluations per step ×
plant + Jacobians per step × Jacobian + controllers + records) next to the loop's measured
cost, and the real-time factor each lane count would reach at the loop's sample time if
every step cost one plant evaluation and nothing else (held steps, which cost none,
raise what the loop can reach above that by the inverse of the stepped fraction). It also counts the XLA:CPU thunks (kernel
launches) of one plant evaluation, from a profiler trace of a short scan.

Run with `.venv/bin/python benchmarks/bench_step_cost.py [--steps N] [--lanes 1,3,16,64] [--out FILE]`.
--smoke: 32 steps of each part but the Jacobian and the solve, and one chunk of the loop, 3 lanes (the
studies' program), on the test session's compilation cache.
"""

from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import turboelectric  # noqa: F401  (x64)
from _common import add_smoke, controller_for, finish, start_smoke
from turboelectric.api import default_system
from turboelectric.control import closed_loop as cl
from turboelectric.solvers.batches import stack
from turboelectric.solvers.chord import chord_solve
from turboelectric.studies.takeoff import EGT_RAISE, takeoff_profile
from turboelectric.systems.starc_abl import starc_plant


def _moved(tree, k):
    """Every float leaf of `tree` scaled by 1 + 1e-9 sin(k): an input that changes every step."""
    e = 1.0 + 1e-9 * jnp.sin(k)
    return jax.tree_util.tree_map(lambda v: v * e if jnp.issubdtype(jnp.result_type(v), jnp.floating) else v, tree)


def _total(tree):
    return sum(jnp.sum(jnp.asarray(v, float)) for v in jax.tree_util.tree_leaves(tree))


def _parts(system, ctrl, state, base, row):
    """{name: f(k) -> scalar}: one step of each part at step index k (a float)."""
    x0, s0 = state.plant.x, state.plant.s

    def fn(x, k):
        r, ds, y = starc_plant(system, x, _moved(s0, k), _moved(base, k))
        return r, (ds, cl._measure(y))

    J_inv = jnp.linalg.inv(jax.jacfwd(lambda z: fn(z, 0.0)[0])(x0))

    def plant(k):
        return _total(fn(_moved(x0, k), k))

    def jacobian(k):
        return jnp.sum(jnp.linalg.inv(jax.jacfwd(lambda z: fn(z, k)[0])(_moved(x0, k))))

    def chord(k):
        # a start off the root by about what a transient step leaves (one chord iteration)
        # batch_axis: the lanes' refresh decided together, as the loop does (a refresh on a
        # batched flag would evaluate the Jacobian in every iteration)
        return chord_solve(lambda z: fn(z, k), x0 * (1.0 + 1e-7 * jnp.sin(k)), J_inv, tol=cl.LOOP_TOL,
                           refresh_ratio=0.05, batch_axis=LANES)

    def solve(k):
        sol = chord(k)
        return jnp.sum(sol.x) + sol.iterations + sol.jacobians

    def controller(k):
        c = cl.control_step(ctrl, _moved(state, k), _moved(row, k), cl.DT)
        return _total(c)

    def records(k):
        g, tf = cl._recorded_at(system, base, _moved(x0, k), _moved(s0, k), jnp.zeros(cl.CMD_WIDTH) + 0.5,
                                _moved(row, k))
        return jnp.sum(g) + jnp.sum(tf)

    return {"plant": plant, "jacobian": jacobian, "solve": solve, "controller": controller, "records": records}, chord


LANES = "lane"


def _scan_program(f, steps, lanes):
    def run(offset):
        return jax.lax.scan(lambda acc, k: (acc + f(k + offset), None), 0.0, jnp.arange(steps, dtype=float))[0]

    return jax.jit(jax.vmap(run, axis_name=LANES)), jnp.arange(lanes, dtype=float) * steps


def _best_s(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _thunks_per_call(f, steps: int = 16) -> float:
    """XLA:CPU thunks launched per call of f, counted in a profiler trace of a short scan
    (their durations are not used: the profiler's own cost per thunk is larger than most
    thunks)."""
    prog, arg = _scan_program(f, steps, 1)
    jax.block_until_ready(prog(arg))
    with tempfile.TemporaryDirectory() as d:
        jax.profiler.start_trace(d)
        jax.block_until_ready(prog(arg))
        jax.profiler.stop_trace()
        events = json.load(gzip.open(glob.glob(f"{d}/plugins/profile/*/*.trace.json.gz")[0]))["traceEvents"]
    per_op = collections.Counter(e["args"]["hlo_op"] for e in events
                                 if e.get("ph") == "X" and "hlo_op" in e.get("args", {}))
    # an op inside the scan's body runs once per step; those outside it, once per call
    return sum(n for n in per_op.values() if n >= steps) / steps


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1024)
    ap.add_argument("--lanes", default=f"1,{cl.CASE_BATCH},{cl.WIDE_BATCH},64")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/step_cost.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    start_smoke(args.smoke)
    # a smoke run takes the studies' width, whose loop program the test session has compiled
    steps, lanes = (32, [cl.CASE_BATCH]) if args.smoke else (args.steps, [int(v) for v in args.lanes.split(",")])

    system = default_system()
    ctrl = controller_for(system, EGT_RAISE, args.smoke)
    prof = takeoff_profile(duration_s=cl.CHUNK_STEPS * cl.DT, step_time_s=1.0)
    state, base, _ = cl.trim(system, ctrl, prof)
    row = jax.tree_util.tree_map(lambda v: v[0], cl.lane_rows(prof, cl.CHUNK_STEPS))
    parts, chord = _parts(system, ctrl, state, base, row)
    solve_counts = None
    if args.smoke:
        # the three programs that compile longest, left out of the suite's smoke run
        del parts["jacobian"], parts["solve"]
    else:
        sols = jax.jit(jax.vmap(chord, axis_name=LANES))(jnp.arange(steps, dtype=float))
        solve_counts = {"iterations_per_solve": float(jnp.mean(sols.iterations)),
                        "jacobians_per_solve": float(jnp.mean(sols.jacobians))}
    repeats = 1 if args.smoke else 5

    # the loop evaluates the records after its scan, every step of a chunk at once: timed so
    records = parts.pop("records")
    prog = jax.jit(jax.vmap(records))
    ks = jnp.arange(steps, dtype=float)
    records_us = _best_s(lambda: jax.block_until_ready(prog(ks)), repeats) / steps * 1e6

    us = {name: {} for name in parts}
    for name, f in parts.items():
        # a Jacobian carries 18 tangents through the plant: fewer steps of it keep the run short
        n = max(steps // 8, 8) if name == "jacobian" else steps
        for lane in lanes:
            prog, arg = _scan_program(f, n, lane)
            wall = _best_s(lambda prog=prog, arg=arg: jax.block_until_ready(prog(arg)), repeats)
            us[name][str(lane)] = wall / (n * lane) * 1e6

    # the loop as the studies run it: the takeoff, CHUNK_STEPS steps per call
    loop = {}
    n_loop = cl.CHUNK_STEPS
    for lane in lanes:
        rows = stack([cl.lane_rows(prof, n_loop)] * lane)
        states, bases = stack([state] * lane), stack([base] * lane)
        # the compiled program run_cases calls (one per width)
        out = jax.block_until_ready(cl._chunk(system, ctrl, states, bases, rows, method="euler"))
        wall = _best_s(lambda s=states, b=bases, r=rows: jax.block_until_ready(
            cl._chunk(system, ctrl, s, b, r, method="euler")), repeats)
        rec = out[1]
        it, jac = np.asarray(rec["iterations"]), np.asarray(rec["jacobians"])
        # a held step repeats the last one's record with no iteration; a stepped step whose
        # start was converged has none either, but its states moved
        ts, res = np.asarray(rec["t_states"]), np.asarray(rec["residual_norm"])
        same = np.zeros(it.shape, bool)
        same[:, 1:] = np.all(ts[:, 1:] == ts[:, :-1], axis=-1) & (res[:, 1:] == res[:, :-1])
        is_stepped = ~((it == 0) & same)
        n_stepped = max(int(is_stepped.sum()), 1)
        stepped = float(is_stepped.mean())
        # a stepped step evaluates the plant at its start and after each chord iteration
        evals = float(np.sum(it[is_stepped] + 1) / n_stepped)
        p = {k: us[k][str(lane)] for k in us}
        model = stepped * (evals * p["plant"] + float(jac.sum()) / n_stepped * p.get("jacobian", 0.0)
                           + p["controller"]) + records_us
        loop[str(lane)] = {
            "us_per_lane_step": wall / (n_loop * lane) * 1e6,
            "stepped_fraction": stepped,
            "plant_evaluations_per_stepped_step": evals,
            "jacobians_per_step": float(jac.mean()),
            "model_us_per_lane_step": model,
            "rt_factor_aggregate": n_loop * cl.DT * lane / wall,
            "rt_factor_if_one_plant_evaluation_per_step": cl.DT / (p["plant"] * 1e-6),
        }

    result = {} if solve_counts is None else {"solve": solve_counts}
    result |= {"dt_s": cl.DT, "steps": steps, "lanes": lanes, "us_per_lane_call": us, "records_us_per_step": records_us,
              "loop": loop,
              "plant_thunks_per_evaluation": _thunks_per_call(parts["plant"])}
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
