"""A tuned controller: the designed one (`control.design`) with three factors on it, kept as
a small TOML file a user can read, edit and hand to any command (`--controller FILE`).

    accel_scale   on the acceleration schedule (`control.accel_schedule`) [-]
    Kp_scale      on the set-point loop's proportional gain, everywhere [-]
    Ki_scale      on its integral gain, everywhere [-]

The limit regulators' gains are the set-point loop's rescaled (`control.fadec`), so the gain
factors move them too. The file stores the factors and the design settings they apply to;
the tables themselves are optional. Without them the design is rebuilt from the embedded
system (a pure function of the plant: the same controller the factors were tuned on); with
`design.tables` (a .npz beside the file, `control.controller_tables`, which `turboelectric
controller` writes) the designed tables are read instead: refused unless `design.system`
and `design.egt_raise` are what the tables were designed with, and the system is the one
they are flown on.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp

from turboelectric.control.controller_tables import read_manifest
from turboelectric.errors import InputError

# what a factor may be: beyond these the designed loops' margins and the schedule's budget
# mean nothing any more
FACTOR_RANGE = (0.2, 5.0)
# the EGT limit's raise a controller may be designed with [-]: the paper's is 0.05
EGT_RAISE_RANGE = (0.0, 0.2)
FILE_KIND = "turboelectric tuned controller"
DESIGN_KEYS = ("egt_raise", "tables", "system")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Tuning:
    """The three factors (module notes) [-]; traceable (jax.grad moves them)."""

    accel_scale: jax.Array = 1.0
    Kp_scale: jax.Array = 1.0
    Ki_scale: jax.Array = 1.0


def tuned(ctrl, tuning: Tuning):
    """The controller with the factors on it. Traceable."""
    values = jnp.asarray(ctrl.fadec_table.values)
    factors = jnp.ones(values.shape[-1]).at[0].set(tuning.Kp_scale).at[1].set(tuning.Ki_scale)
    table = dataclasses.replace(ctrl.fadec_table, values=values * factors)
    gains = dataclasses.replace(ctrl.gtf_gains, Kp=ctrl.gtf_gains.Kp * tuning.Kp_scale,
                                Ki=ctrl.gtf_gains.Ki * tuning.Ki_scale)
    # a controller without an acceleration schedule holds GTFLimits.Ndot_max alone
    accel = (None if ctrl.accel is None
             else dataclasses.replace(ctrl.accel, scale=ctrl.accel.scale * tuning.accel_scale))
    return dataclasses.replace(ctrl, fadec_table=table, gtf_gains=gains, accel=accel)


@dataclass(frozen=True)
class ControllerFile:
    """What a controller file says: the factors, the EGT raise designed with, and, when it
    has them, the tables' file (an absolute Path) and the fingerprint of their system."""

    tuning: Tuning
    egt_raise: float
    tables: Path | None = None
    system: str | None = None


def write_controller_file(path: Path, tuning: Tuning, *, egt_raise: float, note: str = "",
                          tables: str | None = None, system: str | None = None) -> None:
    """The TOML file of a tuned controller (module notes); the studies write it inside
    their atomic output folder. tables: the tables' file name, relative to this file's
    folder; system: their system's fingerprint (both or neither)."""
    if (tables is None) != (system is None):
        raise InputError("a controller file's tables need the fingerprint of their system, and only they do")

    lines = [f"kind = {json.dumps(FILE_KIND)}", "", "[design]", f"egt_raise = {float(egt_raise)!r}"]
    if tables is not None:
        lines += [f"tables = {json.dumps(tables)}", f"system = {json.dumps(system)}"]
    lines += ["", "[factors]"]
    lines += [f"{f.name} = {float(getattr(tuning, f.name))!r}" for f in dataclasses.fields(Tuning)]
    text = "".join(f"# {line}\n" for line in note.splitlines()) + "\n".join(lines) + "\n"
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(text)
    os.replace(tmp, path)


def read_controller_file(path) -> ControllerFile:
    """The ControllerFile a file says; a clear InputError naming the file, the key and the
    limit for anything else."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError(f"--controller {path}: cannot be read ({e.strerror})") from None
    except UnicodeDecodeError as e:  # a binary file (the .npz beside the .toml, say)
        raise InputError(f"--controller {path}: not a UTF-8 TOML file ({e.reason})") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"--controller {path}: not a TOML file ({e})") from None
    if data.get("kind") != FILE_KIND:
        raise InputError(f'--controller {path}: kind must be "{FILE_KIND}", not {data.get("kind")!r}')
    unknown = set(data) - {"kind", "design", "factors"}
    factors, design = data.get("factors", {}), data.get("design", {})
    names = [f.name for f in dataclasses.fields(Tuning)]
    unknown |= {f"factors.{k}" for k in set(factors) - set(names)} | {f"design.{k}" for k in set(design) - set(DESIGN_KEYS)}
    if unknown:
        raise InputError(f"--controller {path}: unknown keys {', '.join(sorted(unknown))} "
                         f"(factors: {', '.join(names)}; design: {', '.join(DESIGN_KEYS)})")
    lo, hi = FACTOR_RANGE
    values = {}
    for k in names:
        v = factors.get(k, 1.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise InputError(f"--controller {path}: factors.{k} = {v!r} is not a number within {lo:g}..{hi:g}")
        values[k] = float(v)
    egt_raise = design.get("egt_raise", 0.05)
    lo, hi = EGT_RAISE_RANGE
    if isinstance(egt_raise, bool) or not isinstance(egt_raise, (int, float)) or not lo <= egt_raise <= hi:
        raise InputError(f"--controller {path}: design.egt_raise = {egt_raise!r} is not a number within {lo:g}..{hi:g}")
    tables, system = design.get("tables"), design.get("system")
    if (tables is None) != (system is None):
        raise InputError(f"--controller {path}: design.tables and design.system come together (the tables hold only "
                         "for the system they were designed on)")
    for key, v in (("tables", tables), ("system", system)):
        if v is not None and not (isinstance(v, str) and v):
            raise InputError(f"--controller {path}: design.{key} = {v!r} is not a file name / fingerprint string")
    where = None
    if tables is not None:
        where = (path.parent / tables).resolve()
        if not where.is_file():
            raise InputError(f"--controller {path}: design.tables = {tables!r} names {where}, which does not exist")
        manifest = read_manifest(where)
        # the file and its tables must tell one story: the raise and the system the tables
        # were designed with are the ones the file states
        for key, mine in (("system", system), ("egt_raise", float(egt_raise))):
            if manifest.get(key) != mine:
                raise InputError(f"--controller {path}: design.{key} = {mine!r}, but its tables {where.name} were "
                                 f"designed with {key} {manifest.get(key)!r}")
    return ControllerFile(Tuning(**values), float(egt_raise), where, system)
