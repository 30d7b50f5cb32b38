"""Benchmark: the whole `turboelectric paper` run from a cold start, as `make demo` runs it
(a fresh process, the persistent compilation cache off so every program compiles), with
the wall time of each stage from the report's summary.json and the peak memory of the
run; then, optionally, a second run with the cache on (what a user's rerun costs).

Run with `.venv/bin/python benchmarks/bench_paper.py [--out FILE] [--warm]`.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import finish


def _run(out: Path, cache: str) -> dict:
    env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": cache}
    exe = Path(sys.executable).with_name("turboelectric")
    t = time.perf_counter()
    subprocess.run([str(exe), "paper", "--out", str(out)], check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    summary = json.loads((out / "summary.json").read_text())
    return {"wall_s": wall, "stage_wall_s": summary["stage_wall_s"],
            "peak_rss_MiB": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
            "mission_wall_s": summary["mission"]["wall_s"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/paper.json"))
    ap.add_argument("--warm", action="store_true", help="also rerun with a persistent compilation cache")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = {"cold": _run(Path(tmp) / "paper", cache="")}
        if args.warm:
            cache = str(Path(tmp) / "jax-cache")
            _run(Path(tmp) / "paper", cache=cache)  # fills the cache
            result["cached"] = _run(Path(tmp) / "paper", cache=cache)
    result["goal"] = {"total_s": 300.0, "mission_three_cases_s": 60.0}
    # the children's peak, not this driver's
    result["peak_rss_MiB"] = max(r["peak_rss_MiB"] for r in result.values() if isinstance(r, dict) and "peak_rss_MiB" in r)
    finish(result, args.out)


if __name__ == "__main__":
    main()
