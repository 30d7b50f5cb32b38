"""What every benchmark ends with: the peak memory and the backend next to its timings,
written to its JSON file and echoed. And each script's --smoke mode (`add_smoke`,
`start_smoke`): a shortened run of the same code, which the test suite runs
(tests/test_benchmarks.py) so that no script rots between benchmark runs."""

from __future__ import annotations

import json
import os
import resource
import statistics
import time
from pathlib import Path

SMOKE_HELP = ("a shortened run of the same code that checks the script works: its figures are not benchmarks "
              "(it uses the compilation cache TURBOELECTRIC_JAX_CACHE names, if any)")


def add_smoke(ap) -> None:
    ap.add_argument("--smoke", action="store_true", help=SMOKE_HELP)


def start_smoke(smoke: bool) -> None:
    """A smoke run loads what the test session compiled before it instead of compiling it
    again (a benchmark proper never does: its first calls time the compilation)."""
    cache = os.environ.get("TURBOELECTRIC_JAX_CACHE")
    if smoke and cache:
        from turboelectric import use_compilation_cache  # noqa: PLC0415

        use_compilation_cache(cache)


SMOKE_CONTROLLER = "TURBOELECTRIC_SMOKE_CONTROLLER"


def smoke_controller_file(smoke: bool):
    """In a smoke run, the controller file (with its tables) the test session hands over in
    TURBOELECTRIC_SMOKE_CONTROLLER, if any: its controller designed once for every script
    that only flies one. None otherwise (a benchmark proper designs its own)."""
    path = os.environ.get(SMOKE_CONTROLLER)
    return Path(path) if smoke and path else None


def controller_for(system, egt_raise: float, smoke: bool):
    """The controller a script flies: the test session's in a smoke run that has one
    (`smoke_controller_file`, refused unless designed with this egt_raise), else designed."""
    path = smoke_controller_file(smoke)
    if path is None:
        from turboelectric.control.design import design_controller  # noqa: PLC0415

        return design_controller(system, egt_raise=egt_raise)
    from turboelectric.cli.shell import controller_of  # noqa: PLC0415
    from turboelectric.control.tuning import read_controller_file, tuned  # noqa: PLC0415

    spec = read_controller_file(path)
    if spec.egt_raise != egt_raise:
        raise SystemExit(f"{SMOKE_CONTROLLER}={path}: designed with egt_raise {spec.egt_raise}, not {egt_raise}")
    return tuned(controller_of(system, spec), spec.tuning)


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def median_wall_s(fn, repeats: int = 3) -> float:
    """Median wall time [s] of `fn()` over `repeats` calls (compile it first); `fn` must
    block until its result is ready."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def finish(result: dict, out: Path, smoke: bool = False) -> None:
    import jax  # noqa: PLC0415

    result.setdefault("peak_rss_MiB", peak_rss_mib())
    result["jax_backend"] = jax.default_backend()
    if smoke:
        result["smoke"] = True  # a shortened run: not a benchmark's figures
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
