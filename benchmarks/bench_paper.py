"""Benchmark: the whole `turboelectric paper` run from a cold start, as `make demo` runs it
on a fresh machine (a fresh process and an empty compilation cache folder, so every
program compiles once; the run itself keeps what it compiled, so a program that a later
stage asks for again after the stages' memory release is loaded, not recompiled), with
the wall time of each stage from the report's summary.json and the peak memory of the
run, and a fixed workload timed before and after it (`machine_speed`: this shared
machine's speed drifts, so runs made at different times compare only through it);
optionally the same with no cache at all (every repeat compiles again), a rerun on the
filled cache (what a user's second run costs) and a cold run with XLA's own CPU flags
(the anchor of the flag the package sets, turboelectric/__init__.py).

Run with `.venv/bin/python benchmarks/bench_paper.py [--out FILE] [--no-cache] [--warm] [--xla-defaults]`.
--smoke: the same harness around the report's first stage alone (the steady envelopes),
on the compilation cache TURBOELECTRIC_JAX_CACHE names if any: the CLI has no stage
option, so the child calls `studies.paper.run_paper` itself, as the CLI does.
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


# the CLI's `paper` on a subset of the stages (the CLI's cache setup, then run_paper)
_STAGES_CHILD = """
import os, sys
from pathlib import Path
from turboelectric import use_compilation_cache
if os.environ.get("TURBOELECTRIC_JAX_CACHE"):
    use_compilation_cache(os.environ["TURBOELECTRIC_JAX_CACHE"])
from turboelectric.studies.paper import run_paper
run_paper(Path(sys.argv[1]), stages=sys.argv[2:], force=True)
"""


def _run(out: Path, cache: str, xla_defaults: bool = False, stages=None) -> dict:
    env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": cache}
    env.pop("XLA_FLAGS", None)
    if xla_defaults:
        env["TURBOELECTRIC_XLA_DEFAULTS"] = "1"  # XLA as it comes (turboelectric/__init__.py)
    exe = Path(sys.executable).with_name("turboelectric")
    argv = ([str(exe), "paper", "--out", str(out), "--force"] if stages is None
            else [sys.executable, "-c", _STAGES_CHILD, str(out), *stages])
    t = time.perf_counter()
    child = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)  # this child's own peak memory
    wall = time.perf_counter() - t
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"turboelectric paper failed with exit status {os.waitstatus_to_exitcode(status)}")
    summary = json.loads((out / "summary.json").read_text())
    return {"wall_s": wall, "stage_wall_s": summary["stage_wall_s"], "peak_rss_MiB": usage.ru_maxrss / 1024.0,
            "mission_wall_s": summary["mission"]["wall_s"] if "mission" in summary else None}


def _machine_speed() -> dict:
    """A fixed workload timed beside the run: this shared machine's speed drifts by a third
    from hour to hour, so runs made at different times compare only through it (the
    same code took 310 s and 425 s)."""
    import jax  # noqa: PLC0415
    import jax.numpy as jnp  # noqa: PLC0415

    t = time.perf_counter()
    s = 0
    for i in range(3_000_000):
        s += i * i
    python_s = time.perf_counter() - t

    def chain(x):
        for i in range(400):
            x = jnp.sin(x * (1.0 + 1e-3 * i)) + jnp.cos(x) ** 2
        return x

    t = time.perf_counter()
    jax.jit(chain).lower(jnp.ones(64)).compile()
    return {"python_loop_s": python_s, "xla_compile_s": time.perf_counter() - t}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/paper.json"))
    ap.add_argument("--no-cache", action="store_true", help="also run with no compilation cache at all")
    ap.add_argument("--warm", action="store_true", help="also rerun on the cache the cold run filled")
    ap.add_argument("--xla-defaults", action="store_true",
                    help="also a cold run with XLA's own CPU flags (the anchor of the package's flag choice)")
    add_smoke(ap)
    args = ap.parse_args()
    stages = ("steady",) if args.smoke else None
    before = _machine_speed()
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "jax-cache")
        if args.smoke and os.environ.get("TURBOELECTRIC_JAX_CACHE"):
            cache = os.environ["TURBOELECTRIC_JAX_CACHE"]
        result = {"cold": _run(Path(tmp) / "paper", cache=cache, stages=stages)}
        if args.warm:
            result["cached"] = _run(Path(tmp) / "paper", cache=cache, stages=stages)
        if args.no_cache:
            result["no_cache"] = _run(Path(tmp) / "paper", cache="", stages=stages)
        if args.xla_defaults:
            result["cold_xla_defaults"] = _run(Path(tmp) / "paper_xla", cache=str(Path(tmp) / "jax-cache-xla"),
                                               xla_defaults=True, stages=stages)
    after = _machine_speed()
    result["machine_speed"] = {"before": before, "after": after}
    result["goal"] = {"total_s": 300.0, "mission_three_cases_s": 60.0}
    # the children's peak, not this driver's
    result["peak_rss_MiB"] = max(r["peak_rss_MiB"] for r in result.values() if isinstance(r, dict) and "peak_rss_MiB" in r)
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
