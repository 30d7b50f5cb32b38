"""A designed controller's tables as a file: `save_tables` writes the ControllerDesign (every
schedule, gain, limit and the PWLM it was designed on) into one .npz, `load_tables` reads it
back, so a user designs once (`turboelectric controller`) and flies many studies on it
(`--controller FILE`, `control.tuning`).

No pickle: a controller file is a user's file and may come from anyone. The .npz holds the
arrays by their place in the tree ("gtf_gains.Kp") and a JSON manifest of the tree's
dataclasses; loading rebuilds only dataclasses of this package, named in the manifest and
checked to be frozen dataclasses (the root a ControllerDesign), reads only the arrays the
manifest names, with allow_pickle=False, and refuses any that is not finite. Whatever is
wrong with a file is a ControllerTablesError naming the file, never a traceback.

The tables belong to the system they were designed on and to the EGT raise they were
designed with: the file carries both (`system_fingerprint`), and loading them for another
system is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import io
import json
import os
import tempfile
import zipfile
import zlib
from pathlib import Path

import jax
import numpy as np

from turboelectric.control.closed_loop import ControllerDesign
from turboelectric.errors import InputError

FORMAT = "turboelectric controller tables 1"
PACKAGE = "turboelectric."
# significant digits of the system's numbers the fingerprint keeps: enough to tell any
# parameter change, few enough that the last bits of a solve on another CPU do not count
FINGERPRINT_DIGITS = 9


class ControllerTablesError(InputError):
    """A tables file that cannot be read as a controller of this system; the message says why."""


def system_fingerprint(system) -> str:
    """A short hash of every number of a built system (its parameters and what its design
    derived from them, and the healths, margins and design options a controller is designed
    to: `STARCDesign`'s static fields), rounded to FINGERPRINT_DIGITS significant digits."""
    h = hashlib.sha256()
    statics = [getattr(system, f.name) for f in dataclasses.fields(system) if f.metadata.get("static")]
    for leaf in jax.tree_util.tree_leaves(system) + jax.tree_util.tree_leaves([_numbers(v) for v in statics]):
        a = np.asarray(leaf, float).ravel() + 0.0  # + 0.0: -0.0 and 0.0 are the same number
        h.update(str(a.shape).encode())
        h.update(" ".join(f"{v:.{FINGERPRINT_DIGITS - 1}e}" for v in a).encode())
    return "sha256:" + h.hexdigest()[:24]


def _numbers(node):
    """The numbers of a tree of frozen dataclasses, in field order, as nested lists."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return [_numbers(getattr(node, f.name)) for f in dataclasses.fields(node)]
    return float(node)


def _describe(node, prefix: str, arrays: dict):
    if node is None:
        return None
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        cls = type(node)
        return {"class": f"{cls.__module__}.{cls.__qualname__}",
                "fields": {f.name: _describe(getattr(node, f.name), f"{prefix}{f.name}.", arrays)
                           for f in dataclasses.fields(node)}}
    if isinstance(node, (bool, int, float, np.ndarray, np.generic, jax.Array)):
        key = prefix.rstrip(".")
        arrays[key] = np.asarray(node)
        # each leaf comes back as the kind it was (a Python number, a numpy or a jax array):
        # the closed loop indexes some tables by traced indices, which only jax arrays take
        kind = type(node).__name__ if isinstance(node, (bool, int, float)) else (
            "jax" if isinstance(node, jax.Array) else "numpy")
        return {"array": key, "kind": kind}
    raise TypeError(f"controller tables: {prefix.rstrip('.')} is a {type(node).__name__}, which a tables file "
                    "does not hold")


def save_tables(path: Path, ctrl, system_id: str, egt_raise: float) -> Path:
    """Write `ctrl` (a ControllerDesign designed with `egt_raise`) and the fingerprint of
    its system into `path` (.npz), atomically."""
    arrays: dict = {}
    manifest = {"format": FORMAT, "system": system_id, "egt_raise": float(egt_raise),
                "tree": _describe(ctrl, "", arrays)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, __manifest__=np.asarray(json.dumps(manifest)), **arrays)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _class(name: str, where: str):
    if not name.startswith(PACKAGE):
        raise ControllerTablesError(f"{where}: names class {name!r}, which is not one of turboelectric's")
    module, _, qual = name.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), qual)
    except (ImportError, AttributeError):
        raise ControllerTablesError(f"{where}: class {name!r} does not exist in this version of turboelectric; "
                                    "redesign the controller with `turboelectric controller`") from None
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen):
        raise ControllerTablesError(f"{where}: {name!r} is not a parameter dataclass")
    return cls


def _build(spec, npz, where: str):
    if spec is None:
        return None
    if not isinstance(spec, dict):
        raise ControllerTablesError(f"{where}: its manifest has {spec!r} where a node belongs")
    if "array" in spec:
        key = spec["array"]
        if not isinstance(key, str) or key not in npz.files:
            raise ControllerTablesError(f"{where}: the array {key!r} its manifest names is missing")
        a = npz[key]
        if a.dtype.kind not in "fb":
            raise ControllerTablesError(f"{where}: {key} holds {a.dtype}, not floating-point numbers")
        if not np.all(np.isfinite(a)):
            raise ControllerTablesError(f"{where}: {key} holds values that are not finite numbers")
        kind = spec.get("kind")
        if kind in ("bool", "int", "float"):
            if a.size != 1:
                raise ControllerTablesError(f"{where}: {key} is a {kind} in its manifest but holds {a.size} values")
            return {"bool": bool, "int": int, "float": float}[kind](a)
        if kind not in ("jax", "numpy"):
            raise ControllerTablesError(f"{where}: {key} has kind {kind!r} in its manifest")
        return jax.numpy.asarray(a) if kind == "jax" else a
    if not isinstance(spec.get("class"), str) or not isinstance(spec.get("fields"), dict):
        raise ControllerTablesError(f"{where}: its manifest has a node without class and fields")
    cls = _class(spec["class"], where)
    fields = {f.name for f in dataclasses.fields(cls)}
    given = set(spec["fields"])
    # a part added since the file was written whose absence is None (ControllerDesign.ems:
    # no packs) is absent in the older file too: those files still load
    optional = {f.name for f in dataclasses.fields(cls) if f.default is None}
    if not given <= fields or not fields - given <= optional:
        raise ControllerTablesError(f"{where}: {spec['class']} has fields {', '.join(sorted(fields))}, the file "
                                    f"{', '.join(sorted(given))}; redesign the controller with "
                                    "`turboelectric controller`")
    return cls(**{k: _build(v, npz, where) for k, v in spec["fields"].items()})


def read_manifest(path: Path) -> dict:
    """The manifest of a tables file (format, system, egt_raise, tree), checked for its
    format; ControllerTablesError for anything that is not such a file."""
    path = Path(path)
    where = f"controller tables {path}"
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ControllerTablesError(f"{where}: cannot be read ({e.strerror})") from None
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
            manifest = json.loads(str(npz["__manifest__"]))
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, json.JSONDecodeError) as e:
        raise ControllerTablesError(f"{where}: not a tables file written by turboelectric ({e})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        got = manifest.get("format") if isinstance(manifest, dict) else manifest
        raise ControllerTablesError(f"{where}: format {got!r}, this version reads {FORMAT!r}")
    return manifest


def load_tables(path: Path, system_id: str):
    """The ControllerDesign in `path`, refused (ControllerTablesError) unless the file was
    designed on the system of fingerprint `system_id`."""
    path = Path(path)
    where = f"controller tables {path}"
    manifest = read_manifest(path)
    if manifest.get("system") != system_id:
        raise ControllerTablesError(
            f"{where}: designed for system {manifest.get('system')}, not this one ({system_id}); a controller's "
            "tables hold only for the plant they were designed on (the same --system-file, or none): redesign with "
            "`turboelectric controller`")
    tree = manifest.get("tree")
    root = f"{ControllerDesign.__module__}.{ControllerDesign.__qualname__}"
    if not isinstance(tree, dict) or tree.get("class") != root:
        raise ControllerTablesError(f"{where}: does not hold a designed controller ({root})")
    try:
        with np.load(io.BytesIO(path.read_bytes()), allow_pickle=False) as npz:
            return _build(tree, npz, where)
    except ControllerTablesError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        raise ControllerTablesError(f"{where}: its arrays cannot be read ({e})") from None
