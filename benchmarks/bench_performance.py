"""Benchmark: the figures of issue 20's table in one run, each cold where the table says cold.

- paper_cold_s, paper_warm_s: `turboelectric paper` in a fresh process on an empty
  compilation cache, then again on the cache that run filled (what `make demo` costs on a
  fresh machine and on a second run);
- controller_design_cold_s: `design_controller` on the default system in a fresh process
  with an empty cache (every program it needs compiles);
- closed_loop_first_call_s: in that process, the first `simulate_closed_loop` of the 30 s
  FAA takeoff (trim, compile, run);
- closed_loop_rt_factor_single: the same call again (trim included, nothing compiles),
  simulated seconds over wall seconds;
- closed_loop_rt_factor_batched: {cases: aggregate factor} for cases flown side by side
  (`control.closed_loop.run_cases`), from one trimmed idle state, each case its own lever
  slam (PLA 51° to a target between 70° and 80°), each case one whole chunk of the
  compiled loop (CHUNK_STEPS samples): a batch of WIDE_BATCH cases or more in the wide
  program (`run_cases(lanes=WIDE_BATCH)`, compiled before it is timed:
  wide_program_first_call_s), a smaller one in the studies' program of CASE_BATCH lanes;
  closed_loop_rt_factor_batched_case_batch, every batch in the studies' program (the
  anchor);
- peak_rss_MiB: the largest of the children's peaks;
- machine_speed before and after (bench_paper's fixed workload: this machine's speed
  drifts, so runs compare only through it).

Run with `.venv/bin/python benchmarks/bench_performance.py [--out FILE] [--cases 1,3,64,256,1024]`.
--smoke: the same harness on the test session's compilation cache (TURBOELECTRIC_JAX_CACHE),
the paper run cut to its first stage and run once, a 0.6 s takeoff and batches of 1 and 3 cases,
the wide program as wide as the studies' and the test session's controller (no design timed).
Every figure is measured on this machine in the one run: compare runs through
machine_speed only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import add_smoke, finish
from bench_paper import _machine_speed, _run
from turboelectric.control.closed_loop import CASE_BATCH, CHUNK_STEPS, DT, WIDE_BATCH

# One child process: the cold design, the first closed-loop call, the warm one, and the
# batches. It prints one JSON line.
_LOOP_CHILD = r"""
import dataclasses, json, os, sys, time
from turboelectric import use_compilation_cache
if os.environ.get("TURBOELECTRIC_JAX_CACHE"):
    use_compilation_cache(os.environ["TURBOELECTRIC_JAX_CACHE"])
import jax, jax.numpy as jnp, numpy as np
from turboelectric.api import default_system
from turboelectric.control.closed_loop import CASE_BATCH, CHUNK_STEPS, DT, run_cases, simulate_closed_loop, trim
from turboelectric.control.design import design_controller
from turboelectric.studies.takeoff import EGT_RAISE, takeoff_profile

single_s, batch_s, cases = float(sys.argv[1]), float(sys.argv[2]), [int(c) for c in sys.argv[3].split(",")]
wide_lanes = int(sys.argv[4])  # WIDE_BATCH; the studies' CASE_BATCH in a smoke run
smoke = sys.argv[5] == "smoke"
system = default_system()
sys.path.insert(0, sys.argv[6])  # benchmarks/, for _common
from _common import controller_for, smoke_controller_file
if smoke_controller_file(smoke) is not None:  # the test session's controller
    ctrl, out = controller_for(system, EGT_RAISE, smoke), {}
else:
    t = time.perf_counter()
    # as every study designs it: with the EGT limit undone (design_controller's default, no
    # raise, leaves no idle below 100 % Nfc at sea level, so a takeoff from it never moves)
    ctrl = design_controller(system, egt_raise=EGT_RAISE)
    out = {"controller_design_cold_s": time.perf_counter() - t}
step = min(1.0, single_s / 4)
prof = takeoff_profile(duration_s=single_s, step_time_s=step)
t = time.perf_counter()
simulate_closed_loop(system, ctrl, prof)
out["closed_loop_first_call_s"] = time.perf_counter() - t
t = time.perf_counter()
res = simulate_closed_loop(system, ctrl, prof)
wall = time.perf_counter() - t
nfc = np.asarray(res.records["gtf"])[:, :, 0]
if single_s > 5.0 and float(nfc.max() - nfc[0].min()) < 20.0:
    raise SystemExit(f"the takeoff did not spool up (Nfc {nfc[0].min():.1f} -> {nfc.max():.1f} %): not a benchmark")
out["closed_loop_single"] = {"simulated_s": prof.pla_deg.shape[0] * DT, "wall_s": wall}
out["closed_loop_rt_factor_single"] = prof.pla_deg.shape[0] * DT / wall

# Cases side by side as every study flies them (control.closed_loop.run_cases: the one
# compiled program of CASE_BATCH lanes by CHUNK_STEPS steps, which the single call above
# compiled): one trimmed idle state, each case its own lever target.
base_prof = takeoff_profile(duration_s=batch_s, step_time_s=min(1.0, batch_s / 4))
state0, base, _ = trim(system, ctrl, base_prof)
n = base_prof.pla_deg.shape[0]
slam = np.asarray(base_prof.pla_deg) > float(base_prof.pla_deg[0])
def fly(k, lanes):
    targets = np.linspace(70.0, 80.0, k) if k > 1 else np.array([80.0])
    profs = [dataclasses.replace(base_prof, pla_deg=jnp.where(slam, float(p), base_prof.pla_deg)) for p in targets]
    t = time.perf_counter()
    res = run_cases(system, ctrl, [state0] * k, [base] * k, profs, lanes=lanes)
    wall = time.perf_counter() - t
    if not all(bool(np.all(r.records["converged"])) for r in res):
        raise SystemExit(f"{k} cases: a step did not converge")
    it = np.stack([np.asarray(r.records["iterations"]) for r in res])
    jac = np.stack([np.asarray(r.records["jacobians"]) for r in res])
    # where a step's time goes: chord iterations and Jacobians per step, and the steps that
    # needed neither (held as settled, or already solved at their start)
    return {"cases": k, "lanes": lanes, "simulated_s_each": n * DT, "wall_s": wall,
            "rt_factor_aggregate": k * n * DT / wall, "chord_iterations_per_step": float(it.mean()),
            "jacobians_per_step": float(jac.mean()),
            "steps_without_iteration_fraction": float(np.mean((it == 0) & (jac == 0)))}

# the studies' program (CASE_BATCH lanes) for every batch: the anchor; and for batches of
# WIDE_BATCH cases or more, the wide program, which a fleet run takes (its compilation
# timed apart, on a first batch of WIDE_BATCH cases)
batched = {str(k): fly(k, CASE_BATCH) for k in cases}
wide = {}
if any(k >= wide_lanes for k in cases):
    t = time.perf_counter()
    fly(wide_lanes, wide_lanes)
    out["wide_program_first_call_s"] = time.perf_counter() - t
    wide = {str(k): fly(k, wide_lanes) for k in cases if k >= wide_lanes}
out["batched"], out["batched_wide"] = batched, wide
out["closed_loop_rt_factor_batched_case_batch"] = {c: b["rt_factor_aggregate"] for c, b in batched.items()}
# each batch by the fastest program run_cases offers for it (the wide one when asked)
out["closed_loop_rt_factor_batched"] = {c: (wide.get(c) or b)["rt_factor_aggregate"] for c, b in batched.items()}
print(json.dumps(out))
"""


def _loop_child(cache: str, single_s: float, batch_s: float, cases: str, wide_lanes: int, smoke: bool) -> dict:
    env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": cache}
    child = subprocess.Popen([sys.executable, "-c", _LOOP_CHILD, str(single_s), str(batch_s), cases, str(wide_lanes),
                              "smoke" if smoke else "", str(Path(__file__).resolve().parent)],
                             env=env,
                             stdout=subprocess.PIPE, text=True)
    stdout, _ = child.communicate()
    if child.returncode != 0:
        raise RuntimeError(f"the closed-loop child failed with exit status {child.returncode}")
    return json.loads(stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/performance.json"))
    ap.add_argument("--cases", default="1,3,64,256,1024", help="batch sizes, comma-separated")
    add_smoke(ap)
    args = ap.parse_args()
    smoke_cache = os.environ.get("TURBOELECTRIC_JAX_CACHE") if args.smoke else None
    before = _machine_speed()
    result: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        stages = ("steady",) if args.smoke else None
        cache = smoke_cache or str(Path(tmp) / "paper-cache")
        cold = _run(Path(tmp) / "paper", cache=cache, stages=stages)
        # a smoke run's cache is the test session's: its "cold" run is warm already
        warm = None if args.smoke else _run(Path(tmp) / "paper", cache=cache, stages=stages)
        result["paper_cold_s"], result["paper_warm_s"] = cold["wall_s"], warm and warm["wall_s"]
        result["paper"] = {"cold": cold, "warm": warm}
        loop_cache = smoke_cache or str(Path(tmp) / "loop-cache")
        t = time.perf_counter()
        # the batches fly whole chunks of the shared program (no padded steps)
        # a smoke run's wide program is the studies' own (CASE_BATCH lanes, which the test
        # session compiles), and its controller the session's: the code runs, nothing new
        # compiles or is designed (a program of another width is flown beside a lone case
        # in tests/test_montecarlo.py; its first-call time is not smoked)
        loop = _loop_child(loop_cache, 0.6 if args.smoke else 30.0, CHUNK_STEPS * DT, "1,3" if args.smoke else args.cases,
                           CASE_BATCH if args.smoke else WIDE_BATCH, args.smoke)
        loop["child_wall_s"] = time.perf_counter() - t
    result.update({k: loop.pop(k) for k in ("controller_design_cold_s", "closed_loop_first_call_s",
                                           "closed_loop_rt_factor_single", "closed_loop_rt_factor_batched",
                                           "closed_loop_rt_factor_batched_case_batch") if k in loop})
    result["closed_loop"] = loop
    after = _machine_speed()
    result["machine_speed"] = {"before": before, "after": after}
    result["goal"] = {"paper_cold_s": 90.0, "paper_warm_s": 30.0, "closed_loop_first_call_s": 10.0,
                      "controller_design_cold_s": 15.0, "closed_loop_rt_factor_single": 1000.0,
                      "closed_loop_rt_factor_batched_1024": 50000.0}
    import resource  # noqa: PLC0415

    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    result["peak_rss_MiB"] = max(cold["peak_rss_MiB"], warm["peak_rss_MiB"] if warm else 0.0, children)
    result["date"] = time.strftime("%Y-%m-%d")
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
