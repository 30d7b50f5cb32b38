"""Benchmark: where a cold run's time goes, per compiled program (issue 20's item 1).

JAX reports three durations for every program it builds (`jax.monitoring`): tracing the
Python function to a jaxpr, lowering the jaxpr to StableHLO, and XLA's compilation (or
the persistent cache's load). This script listens to them during a workload on an empty
compilation cache and writes, per program name: how many times it was built, the seconds
of each phase, and the size of its optimized HLO (instructions, from XLA's own dump; none
for a program the cache served). A jitted function called inside another's trace is traced
within it, so a program's trace time includes those of the jitted functions it calls; the
totals count each second once (the union of the phases' time spans), and the rest of the
wall time is running and Python.

Workloads: `loop` (the default system, `design_controller`, then the first 30 s takeoff
of `simulate_closed_loop`: the table's controller_design_cold_s and
closed_loop_first_call_s), or `paper[:stage,...]` (the paper run, all stages or those named).

Run with `.venv/bin/python benchmarks/bench_compile.py [--workload loop|paper[:stages]] [--cache DIR]
[--out FILE]` (a given --cache that is already filled profiles a warm run).
--smoke: one steady GTF point on the test session's cache.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from _common import add_smoke, finish

PHASES = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}


def _module_key(name: str) -> str:
    """A program's name as the dump's file names and JAX's events both give it: XLA names a
    dumped module after the jitted function, prefixed `jit_`, with the characters a file
    name cannot carry replaced or dropped (`<lambda>` becomes `jit__lambda`)."""
    return re.sub(r"[^A-Za-z0-9]", "", name)


def _hlo_sizes(dump: Path) -> dict:
    """{_module_key of the module: instructions} of XLA's optimized HLO dumps (one line per
    instruction)."""
    sizes: dict = {}
    for f in dump.glob("*after_optimizations.txt"):
        m = re.match(r"module_\d+\.(.+?)\.(cpu_)?after_optimizations", f.name)
        key = _module_key(m.group(1) if m else f.name)
        text = f.read_text(errors="replace")
        sizes[key] = max(sizes.get(key, 0), sum(1 for line in text.splitlines() if " = " in line))
    return sizes


def _covered(spans) -> float:
    """Seconds covered by the union of (start, end) spans."""
    total, reach = 0.0, -float("inf")
    for start, end in sorted(spans):
        if end > reach:
            total += end - max(start, reach)
            reach = end
    return total


def _workload(name: str, out_dir: Path) -> dict:
    t0 = time.perf_counter()
    walls = {}
    if name == "point":
        from turboelectric.api import steady_point  # noqa: PLC0415

        steady_point(0.0, 0.0, nfc_pct=90.0)
    elif name == "loop":
        from turboelectric.api import default_system  # noqa: PLC0415
        from turboelectric.control.closed_loop import simulate_closed_loop  # noqa: PLC0415
        from turboelectric.control.design import design_controller  # noqa: PLC0415
        from turboelectric.studies.takeoff import EGT_RAISE, takeoff_profile  # noqa: PLC0415

        system = default_system()
        walls["default_system_s"] = time.perf_counter() - t0
        t = time.perf_counter()
        ctrl = design_controller(system, egt_raise=EGT_RAISE)
        walls["design_controller_s"] = time.perf_counter() - t
        prof = takeoff_profile(duration_s=30.0, step_time_s=1.0)
        t = time.perf_counter()
        simulate_closed_loop(system, ctrl, prof)
        walls["closed_loop_first_call_s"] = time.perf_counter() - t
    elif name.startswith("paper"):
        from turboelectric.studies.paper import run_paper  # noqa: PLC0415

        stages = name.split(":", 1)[1].split(",") if ":" in name else None
        run_paper(out_dir, stages=stages, force=True)
    else:
        raise SystemExit(f"--workload {name!r} is not 'point', 'loop' or 'paper[:stages]'")
    walls["wall_s"] = time.perf_counter() - t0
    return walls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workload", default="loop")
    ap.add_argument("--out", type=Path, default=Path("out/bench/compile.json"))
    ap.add_argument("--cache", help="compilation cache folder (default: a new empty one: a cold run)")
    ap.add_argument("--top", type=int, default=25, help="programs listed, by total seconds")
    add_smoke(ap)
    args = ap.parse_args()
    workload = "point" if args.smoke else args.workload
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "xla-dump"
        # XLA reads its flags once, when the backend starts: set before jax is imported
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                                   f" --xla_dump_to={dump} --xla_dump_hlo_as_text --xla_dump_hlo_pass_re=^$").strip()
        import jax  # noqa: PLC0415

        from turboelectric import use_compilation_cache  # noqa: PLC0415

        cache = os.environ.get("TURBOELECTRIC_JAX_CACHE") if args.smoke else args.cache
        use_compilation_cache(cache or str(Path(tmp) / "cache"))
        per = collections.defaultdict(lambda: {"builds": 0, "trace_s": 0.0, "lower_s": 0.0, "compile_s": 0.0})
        spans = collections.defaultdict(list)

        def listen(event, start, end, **kw):
            phase = PHASES.get(event)
            if phase is None:
                return
            # tracing reports a function by its name, lowering and compiling as jit(name)
            name = re.sub(r"^jit\((.*)\)$", r"\1", str(kw.get("fun_name", "?")))
            p = per[name]
            p[phase] += end - start
            p["builds"] += phase == "compile_s"
            spans[phase].append((start, end))

        jax.monitoring.register_event_time_span_listener(listen)
        walls = _workload(workload, Path(tmp) / "run")
        sizes = _hlo_sizes(dump)
    for name, p in per.items():
        p["total_s"] = p["trace_s"] + p["lower_s"] + p["compile_s"]
        p["hlo_instructions"] = sizes.get(_module_key(f"jit_{name}"))
    ranked = sorted(per.items(), key=lambda kv: -kv[1]["total_s"])
    totals = {ph: _covered(spans[ph]) for ph in ("trace_s", "lower_s", "compile_s")}
    totals["total_s"] = _covered([sp for v in spans.values() for sp in v])
    result = {"workload": workload, "date": time.strftime("%Y-%m-%d"), **walls,
              "cache": "given" if cache else "empty", "programs_built": sum(p["builds"] for p in per.values()),
              "distinct_programs": len(per), "totals": totals, "running_and_python_s": walls["wall_s"] - totals["total_s"],
              "programs": dict(ranked[:args.top])}
    for name, p in ranked[:args.top]:
        print(f"{p['total_s']:7.1f} s  trace {p['trace_s']:6.1f}  lower {p['lower_s']:6.1f}  compile {p['compile_s']:6.1f}"
              f"  ×{p['builds']:<3d} HLO {p['hlo_instructions'] or '-':>7}  {name}", file=sys.stderr)
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
