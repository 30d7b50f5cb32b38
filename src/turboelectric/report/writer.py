"""Report folders written atomically, and never over what the package did not write.

A run writes into a hidden temporary folder beside its target and renames it into place
when it has finished, so a failed or interrupted run leaves the previous report, never
half a new one. Every folder written this way carries a manifest (MANIFEST) listing each
file it holds with its size and SHA-256; only such a folder, holding exactly those files
unchanged, may be replaced, and only when the caller asks for it (`force`). Anything else
at the target — a file, a non-empty folder of the user's, a mount point, a previous output
a user has edited or added to — is refused before any computation starts
(`check_output`). Once a run has finished its results are never deleted: if the target
cannot take them at the end, they stay in a visible folder beside it and the error names
it. SIGINT and SIGTERM wait while a folder is being committed or cleaned up, so neither
step is left half done.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import datetime
import gc
import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

import jax

from turboelectric import __version__
from turboelectric.errors import InputError

MANIFEST = ".turboelectric-output.json"


class OutputFolderError(InputError):
    """The output folder cannot be written, or would replace what this package did not write."""


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _ours(target: Path) -> str | None:
    """None when `target` (an existing, non-empty folder) is a previous output of this
    package holding exactly the files its manifest lists, unchanged; else why it is not."""
    try:
        manifest = json.loads((target / MANIFEST).read_text())
        if manifest.get("written_by") != "turboelectric":
            raise ValueError
        listed = {f["path"]: f for f in manifest["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return "it was not written by turboelectric (it has no valid " + MANIFEST + ")"
    folders = {p.as_posix() for rel in listed for p in Path(rel).parents if p.as_posix() != "."}
    for path in sorted(target.rglob("*")):
        rel = path.relative_to(target).as_posix()
        if rel == MANIFEST:
            continue
        if path.is_dir() and not path.is_symlink():
            if rel not in folders:
                return f"it holds the folder {rel}, which turboelectric did not write"
            continue
        entry = listed.get(rel)
        if entry is None or path.is_symlink():
            return f"it holds {rel}, which turboelectric did not write"
        if path.stat().st_size != entry["size_bytes"] or _digest(path) != entry["sha256"]:
            return f"{rel} has changed since turboelectric wrote it"
    return None


def _nearest_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_output(target, *, force: bool = False, label: str = "output folder") -> Path:
    """Refuse an output path before any work is done; returns it as an absolute path.

    Accepted: a path that does not exist yet (its nearest existing parent must be a folder
    this process can create folders in), an empty folder, and — with `force` — a previous
    output of this package that holds exactly what it wrote. A mount point is refused (the
    finished folder is renamed into place, which a mount point cannot take). `label`
    names the path in the messages (the command line passes its option, --out)."""
    shown = f"{label} {target}"  # as the user wrote it
    target = Path(os.path.abspath(Path(target).expanduser()))
    if target.is_symlink():
        raise OutputFolderError(f"{shown} is a symbolic link; give a new or empty folder")
    if target.exists() and not target.is_dir():
        raise OutputFolderError(f"{shown} is a file, not a folder; give a new or empty folder")
    if target.is_dir():
        if os.path.ismount(target):
            raise OutputFolderError(f"{shown} is a mount point; give a new folder inside it")
        if next(target.iterdir(), None) is not None:
            if not force:
                raise OutputFolderError(f"{shown} is not empty; pass --force to replace a previous turboelectric "
                                        "output")
            why = _ours(target)
            if why is not None:
                raise OutputFolderError(f"{shown} cannot be replaced: {why}; give a new or empty folder")
        probe_in = target.parent
    else:
        probe_in = _nearest_existing(target.parent)
        if not probe_in.is_dir():
            raise OutputFolderError(f"{shown} cannot be created: {probe_in} is a file, not a folder")
    # Permission bits do not tell (root ignores them; a read-only mount or /proc refuses
    # anyway): try what the run will do at the end, create a folder there.
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".turboelectric-probe-", dir=probe_in))
    except OSError as err:
        raise OutputFolderError(f"{shown} cannot be written: {err.strerror or err} in {probe_in}") from None
    return target


def _write_manifest(folder: Path) -> None:
    files = [{"path": rel, "size_bytes": p.stat().st_size, "sha256": _digest(p)}
             for p, rel in sorted((p, p.relative_to(folder).as_posix()) for p in folder.rglob("*") if not p.is_dir())
             if rel != MANIFEST]
    record = {"written_by": "turboelectric", "version": __version__,
              "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
              "files": files}
    (folder / MANIFEST).write_text(json.dumps(record, indent=1))


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM wait until the block is done (where the platform can block them
    and this is the main thread; elsewhere the block runs as it is)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    can = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if can:
        signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        if can:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)


def _commit(tmp: Path, target: Path, force: bool) -> None:
    """Move the finished folder `tmp` to `target` (checked again: minutes have passed)."""
    target = check_output(target, force=force)
    tmp.chmod(0o755)  # mkdtemp makes it private; a report is for reading
    old = None
    if target.is_dir() and next(target.iterdir(), None) is not None:
        old = target.parent / f".{target.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
        target.rename(old)
        why = _ours(old)  # anything written into it between the check and the rename
        if why is not None:
            old.rename(target)
            raise OutputFolderError(f"{target} cannot be replaced: {why}")
    try:
        tmp.rename(target)  # an empty folder is replaced by the rename itself
    except OSError:
        if old is not None:
            old.rename(target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(target, *, force: bool = False):
    """Yield a temporary folder beside `target`; on success it becomes `target`.

    `target` is checked first (`check_output`): absent, empty, or — with `force` — a
    previous output of this package. The temporary folder sits in the same parent so the
    final rename stays on one file system (and is atomic there). On an exception or an
    interruption inside the block it is deleted and `target` is untouched; if the block
    finished but `target` cannot take the results, they are kept beside it, named in the
    error (module notes)."""
    target = check_output(target, force=force)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        with _signals_held():
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    with _signals_held():
        try:
            _write_manifest(tmp)
            _commit(tmp, target, force)
        except (OutputFolderError, OSError) as err:
            kept = target.parent / f"{target.name}.turboelectric-{tmp.name.rsplit('-', 1)[-1]}"
            tmp.rename(kept)
            raise OutputFolderError(f"{target} could not take the finished results ({err}); they are kept in "
                                    f"{kept}") from None


def jsonable(data):
    """`data` with every non-finite float as None: strict JSON has no Infinity or NaN (a
    time never reached is inf in Python and null in a report's JSON). A dataclass (the
    studies' typed summaries) is its fields by name (metadata `json_name` where the JSON's
    is no Python name), in order, less those declared omittable (metadata `json_omit_none`)
    while None."""
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        return {f.metadata.get("json_name", f.name): jsonable(getattr(data, f.name)) for f in dataclasses.fields(data)
                if not (f.metadata.get("json_omit_none") and getattr(data, f.name) is None)}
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
    jax.clear_caches()
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the allocator keeps what it has
        pass
