"""Benchmark: `turboelectric montecarlo` from a cold start (an empty compiled-program cache,
a fresh process, the controller designed in the run), as a user runs it: the whole
command's wall time, the fleet's part of it, its aggregate real-time factor, and the peak
memory of the command with all its Dask workers (the resident memory of the process tree,
sampled). The anchor, in the same run: the same command on one process (no Dask) on
fewer cases.

Run with `.venv/bin/python benchmarks/bench_montecarlo.py [--cases 10000] [--workers 2]
[--anchor-cases 320] [--cruise-step] [--gradient-cases 0] [--out FILE]`: the takeoffs alone
unless --cruise-step adds each aircraft's cruise step and --gradient-cases the
sensitivities' derivatives (their time recorded apart).
--smoke: 20 cases on one process through both flights (the command's default), no anchor,
no gradients, on the test session's compilation cache and controller.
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

from _common import add_smoke, finish, smoke_controller_file

PAGE = os.sysconf("SC_PAGE_SIZE")


def _tree_rss_bytes(pid: int) -> int:
    """Resident memory of a process and all its descendants [bytes] (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            total += int((Path("/proc") / str(p) / "statm").read_text().split()[1]) * PAGE
        except (OSError, IndexError, ValueError):
            pass
        todo.extend(children.get(p, []))
    return total


def run_command(cases: int, workers: int | None, cache: str, extra=()) -> dict:
    """One `turboelectric montecarlo` run in a fresh process: its summary's timing, the
    command's wall time and the process tree's peak memory; extra: more of its options."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "mc"
        cmd = [sys.executable, "-c", "from turboelectric.cli import main; main()", "montecarlo", "--cases",
               str(cases), "--out", str(out), "--json"] + (["--workers", str(workers)] if workers else []) + list(extra)
        env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": cache}
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        peak = 0
        while proc.poll() is None:
            peak = max(peak, _tree_rss_bytes(proc.pid))
            time.sleep(0.5)
        wall = time.perf_counter() - t
        stdout = proc.stdout.read()
        if proc.returncode:
            raise RuntimeError(f"montecarlo --cases {cases} --workers {workers} failed ({proc.returncode})")
        summary = json.loads(stdout)
    timing = summary["timing"]
    return {"cases": cases, "workers": workers or "this process", "command_wall_s": wall,
            "fleet_wall_s": timing["fleet_wall_s"], "real_time_factor": timing["real_time_factor"],
            "cases_per_s": timing["cases_per_s"], "gradients_wall_s": timing["gradients_wall_s"],
            "peak_tree_rss_MiB": peak / 2**20,
            "failed_cases": summary["failed_cases"], "p_fail_any": summary["p_fail"]["any"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--anchor-cases", type=int, default=320)
    ap.add_argument("--cruise-step", action="store_true",
                    help="fly each aircraft's cruise step too (default: the takeoffs alone, the acceptance's figure)")
    ap.add_argument("--gradient-cases", type=int, default=0,
                    help="cases differentiated after the fleet (default 0: the takeoffs alone are timed; the "
                         "gradients' wall time is recorded apart, gradients_wall_s)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/montecarlo.json"))
    add_smoke(ap)
    args = ap.parse_args(argv)
    result = {}
    if args.smoke:
        cache = os.environ.get("TURBOELECTRIC_JAX_CACHE") or tempfile.mkdtemp()
        # no gradients (their program is minutes to compile; the suite tests them), the
        # test session's controller when it hands one over
        given = smoke_controller_file(True)
        result["fleet"] = run_command(20, None, cache, ["--gradient-cases", "0"]
                                      + (["--controller", str(given)] if given else []))
    else:
        with tempfile.TemporaryDirectory() as cold:
            cruise = "--cruise-step" if args.cruise_step else "--no-cruise-step"
            result["fleet"] = run_command(args.cases, args.workers, cold,
                                          ["--gradient-cases", str(args.gradient_cases), cruise])
        with tempfile.TemporaryDirectory() as cold:
            result["anchor_one_process"] = run_command(args.anchor_cases, None, cold,
                                                       ["--gradient-cases", "0", cruise])
    finish(result, args.out, args.smoke)


if __name__ == "__main__":
    main()
