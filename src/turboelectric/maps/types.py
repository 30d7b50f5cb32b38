"""Unscaled turbomachinery performance maps as JAX pytrees.

Arrays (axes, tables, design coordinates) are pytree leaves, so a map can be passed into
`jax.jit`/`jax.vmap` functions as an argument, or differentiated with respect to; `name` and
`provenance` are static metadata.  Maps are validated when built from concrete values; a map
rebuilt by JAX from tracers (inside a transformation) is not re-validated.

Units are the map's own ("map units"): the pyCycle/NPSS generic maps tabulate corrected flow
in lbm/s and turbine speed in percent of design; `scaling.MapScalars` converts to engine units.
"""

from dataclasses import dataclass, field, fields

import jax
import numpy as np

from turboelectric.errors import InputError
from turboelectric.maps.interp import interp1d

__all__ = ["CompressorMap", "TurbineMap"]


def _is_concrete(value):
    return not isinstance(value, jax.core.Tracer)


def _r(v):
    return repr(float(v))


def _as_frozen_array(value):
    arr = np.array(value, dtype=np.float64)  # copy: callers' arrays stay theirs
    arr.flags.writeable = False
    return arr


def _freeze_leaves(obj, names):
    """Store concrete leaves as read-only float64 arrays; True if all of them were concrete."""
    concrete = True
    for k in names:
        v = getattr(obj, k)
        if _is_concrete(v):
            object.__setattr__(obj, k, _as_frozen_array(v))
        else:
            concrete = False
    return concrete


class _Checker:
    """Collects the context (map kind and name) so every error names map and field."""

    def __init__(self, kind, name):
        self.prefix = f"{kind} {name!r}"

    def fail(self, fld, msg):
        raise InputError(f"{self.prefix}: field {fld!r} {msg}")

    def finite(self, fld, a):
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(np.atleast_1d(a)))[0].tolist()
            self.fail(fld, f"must be finite; non-finite value at index {bad}")

    def axis(self, fld, a):
        if a.ndim != 1 or a.size < 2:
            self.fail(fld, f"must be a 1-D axis with at least 2 breakpoints, got shape {a.shape}")
        self.finite(fld, a)
        steps = np.diff(a)
        if np.any(steps <= 0.0):
            k = int(np.argmax(steps <= 0.0))
            self.fail(fld, f"must be strictly increasing; {fld}[{k + 1}]={_r(a[k + 1])} "
                           f"follows {fld}[{k}]={_r(a[k])}")

    def table(self, fld, a, shape):
        if a.shape != shape:
            self.fail(fld, f"must have shape {shape} (axes lengths), got {a.shape}")
        self.finite(fld, a)

    def bounded(self, fld, a, lo=None, hi=None, lo_open=False):
        if lo is not None:
            bad = (a <= lo) if lo_open else (a < lo)
            if np.any(bad):
                k = np.argwhere(np.atleast_1d(bad))[0].tolist()
                rel = ">" if lo_open else ">="
                self.fail(fld, f"must be {rel} {lo}; got {_r(np.atleast_1d(a)[tuple(k)])} at {k}")
        if hi is not None and np.any(a > hi):
            k = np.argwhere(np.atleast_1d(a > hi))[0].tolist()
            self.fail(fld, f"must be <= {hi}; got {_r(np.atleast_1d(a)[tuple(k)])} at {k}")

    def scalar_in(self, fld, v, ax_name, ax):
        if v.shape != ():
            self.fail(fld, f"must be a scalar, got shape {v.shape}")
        self.finite(fld, v)
        if not ax[0] <= v <= ax[-1]:
            self.fail(fld, f"= {_r(v)} lies outside the {ax_name} axis "
                           f"[{_r(ax[0])}, {_r(ax[-1])}]")


def _register(cls):
    """Register a frozen dataclass as a pytree: arrays are leaves, strings static.

    Unflattening bypasses `__init__`, because JAX rebuilds pytrees from tracers and
    placeholder objects that validation cannot (and must not) inspect.
    """
    static = tuple(f.name for f in fields(cls) if f.metadata.get("static", False))
    data = tuple(f.name for f in fields(cls) if not f.metadata.get("static", False))

    def flatten_with_keys(m):
        return ([(jax.tree_util.GetAttrKey(k), getattr(m, k)) for k in data],
                tuple(getattr(m, k) for k in static))

    def unflatten(aux, children):
        obj = object.__new__(cls)
        for k, v in zip(static, aux):
            object.__setattr__(obj, k, v)
        for k, v in zip(data, children):
            object.__setattr__(obj, k, v)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten)
    return cls


def _static(**kw):
    return field(metadata={"static": True}, **kw)


@_register
@dataclass(frozen=True, eq=False, repr=False)
class CompressorMap:
    """Compressor map on an R-line grid (NPSS/T-MATS convention), in map units.

    name: identifier (static).
    Nc: corrected-speed breakpoints [nN], map units (fraction of design speed for the
        generic maps), strictly increasing.
    Rline: R-line breakpoints [nR] [-], strictly increasing; R-lines run from the surge side
        (low) to the choke side (high).
    Wc: corrected inlet flow [nN, nR], map units (lbm/s for the generic maps), > 0.
    PR: total-pressure ratio [nN, nR] [-], >= 1.
    eff: adiabatic efficiency [nN, nR] [-], in [0, 1].  Zero is allowed: the generic fan and
        LPC maps reach exactly 0 at the low-speed choke corner.
    Rline_stall: R-line of the surge/stall line [-], within the Rline axis.
    NcMap_des, RlineMap_des: the map's design point, used to compute scalars, within the axes.
    provenance: where the data came from (static).
    """

    name: str = _static()
    Nc: np.ndarray
    Rline: np.ndarray
    Wc: np.ndarray
    PR: np.ndarray
    eff: np.ndarray
    Rline_stall: np.ndarray
    NcMap_des: np.ndarray
    RlineMap_des: np.ndarray
    provenance: str = _static(default="")

    def __post_init__(self):
        if not _freeze_leaves(self, ("Nc", "Rline", "Wc", "PR", "eff", "Rline_stall",
                                     "NcMap_des", "RlineMap_des")):
            return
        c = _Checker("CompressorMap", self.name)
        c.axis("Nc", self.Nc)
        c.axis("Rline", self.Rline)
        shape = (self.Nc.size, self.Rline.size)
        for k in ("Wc", "PR", "eff"):
            c.table(k, getattr(self, k), shape)
        c.bounded("Wc", self.Wc, lo=0.0, lo_open=True)
        c.bounded("PR", self.PR, lo=1.0)
        c.bounded("eff", self.eff, lo=0.0, hi=1.0)
        c.scalar_in("Rline_stall", self.Rline_stall, "Rline", self.Rline)
        c.scalar_in("NcMap_des", self.NcMap_des, "Nc", self.Nc)
        c.scalar_in("RlineMap_des", self.RlineMap_des, "Rline", self.Rline)
        # The surge line is inverted as PR_surge(Wc) (lookup.surge_PR_at_Wc), which needs the
        # flow along it to rise with speed.
        on_node = np.flatnonzero(self.Rline == self.Rline_stall)
        if on_node.size:
            wc_stall = self.Wc[:, on_node[0]]
        else:
            with jax.ensure_compile_time_eval():  # concrete even if built inside a trace
                wc_stall = np.asarray(interp1d(self.Rline, self.Wc.T, self.Rline_stall))
        steps = np.diff(wc_stall)
        if np.any(steps <= 0.0):
            k = int(np.argmax(steps <= 0.0))
            c.fail("Wc", f"along the stall line Rline={_r(self.Rline_stall)} must increase "
                         f"with speed; Wc={_r(wc_stall[k + 1])} at Nc={_r(self.Nc[k + 1])} "
                         f"follows {_r(wc_stall[k])} at Nc={_r(self.Nc[k])}")

    def __repr__(self):
        return (f"CompressorMap({self.name!r}, Nc[{np.size(self.Nc)}] x "
                f"Rline[{np.size(self.Rline)}], Rline_stall={self.Rline_stall}, "
                f"design=({self.NcMap_des}, {self.RlineMap_des}))")


@_register
@dataclass(frozen=True, eq=False, repr=False)
class TurbineMap:
    """Turbine map over (corrected speed, pressure ratio), in map units.

    name: identifier (static).
    Nc: corrected-speed breakpoints [nN], map units (percent of design speed for the
        generic maps), strictly increasing.
    PR: total-pressure-ratio breakpoints [nP] [-] (inlet/exit), strictly increasing, >= 1.
    Wp: corrected flow [nN, nP], map units (lbm/s for the generic maps), > 0.
    eff: adiabatic efficiency [nN, nP] [-], in [0, 1].
    NcMap_des, PRmap_des: the map's design point, within the axes.
    provenance: where the data came from (static).
    """

    name: str = _static()
    Nc: np.ndarray
    PR: np.ndarray
    Wp: np.ndarray
    eff: np.ndarray
    NcMap_des: np.ndarray
    PRmap_des: np.ndarray
    provenance: str = _static(default="")

    def __post_init__(self):
        if not _freeze_leaves(self, ("Nc", "PR", "Wp", "eff", "NcMap_des", "PRmap_des")):
            return
        c = _Checker("TurbineMap", self.name)
        c.axis("Nc", self.Nc)
        c.axis("PR", self.PR)
        c.bounded("PR", self.PR, lo=1.0)
        shape = (self.Nc.size, self.PR.size)
        for k in ("Wp", "eff"):
            c.table(k, getattr(self, k), shape)
        c.bounded("Wp", self.Wp, lo=0.0, lo_open=True)
        c.bounded("eff", self.eff, lo=0.0, hi=1.0)
        c.scalar_in("NcMap_des", self.NcMap_des, "Nc", self.Nc)
        c.scalar_in("PRmap_des", self.PRmap_des, "PR", self.PR)

    def __repr__(self):
        return (f"TurbineMap({self.name!r}, Nc[{np.size(self.Nc)}] x PR[{np.size(self.PR)}], "
                f"design=({self.NcMap_des}, {self.PRmap_des}))")
