"""Atomic report folders: a failed run leaves the previous report, never half a new one."""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_folder(target: Path):
    """Yield a temporary folder beside `target`; on success it replaces `target` whole.

    The temporary folder sits in the same parent so the final rename stays on one file
    system (and is atomic there). On an exception it is deleted and `target` is untouched.
    """
    target = Path(target).resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.parent / f".{target.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
        target.rename(old)
    tmp.chmod(0o755)  # mkdtemp makes it private; a report is for reading
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def jsonable(data):
    """`data` with every non-finite float as None: strict JSON has no Infinity or NaN (a
    time never reached is inf in Python and null in a report's JSON)."""
    if isinstance(data, dict):
        return {k: jsonable(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [jsonable(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def write_json(path: Path, data) -> None:
    """Strict JSON (see `jsonable`), written beside and moved into place."""
    tmp = Path(str(path) + ".partial")
    tmp.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False))
    tmp.replace(path)


def release_memory() -> None:
    """Drop every compiled JAX program and hand freed memory back to the system: between
    the stages of a long run, whose programs share little, this keeps the peak at the
    largest stage's instead of the sum (`jax.clear_caches`; glibc's `malloc_trim`, where
    there is one, returns the freed heap the allocator would otherwise keep resident)."""
    import ctypes  # noqa: PLC0415
    import gc  # noqa: PLC0415

    import jax  # noqa: PLC0415

    jax.clear_caches()
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the allocator keeps what it has
        pass
