"""What every benchmark ends with: the peak memory and the backend next to its timings,
written to its JSON file and echoed."""

from __future__ import annotations

import json
import resource
import statistics
import time
from pathlib import Path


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


def finish(result: dict, out: Path) -> None:
    import jax  # noqa: PLC0415

    result.setdefault("peak_rss_MiB", peak_rss_mib())
    result["jax_backend"] = jax.default_backend()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
