"""What every benchmark ends with: the peak memory and the backend next to its timings,
written to its JSON file and echoed."""

from __future__ import annotations

import json
import resource
from pathlib import Path


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far [MiB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def finish(result: dict, out: Path) -> None:
    import jax  # noqa: PLC0415

    result.setdefault("peak_rss_MiB", peak_rss_mib())
    result["jax_backend"] = jax.default_backend()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
