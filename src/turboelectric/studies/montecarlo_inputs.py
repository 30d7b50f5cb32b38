"""The inputs of the Monte Carlo operability study (issue 21): what varies from one aircraft
to the next, how it is drawn, and the study file a user edits to change it.

Each case is one aircraft: two GTFs and one takeoff day. Each GTF has a wear fraction (0
new, 1 end of life: the system's `STARCDesign.health`), drawn uniformly and independently
per engine, and on top of its worn health multipliers an engine-to-engine scatter: one
additive deviation on each of the ten multipliers (`SCALARS`), normal, with a flow-efficiency
correlation within each component. The day is an ISA deviation and an airfield elevation,
each uniform, shared by both engines.

    `MonteCarloSpec`  the distributions and the seed (hashable: a study's cache key)
    `draw_samples`    a spec and a case count to a `FleetSamples` (numpy arrays, one row per case)
    `dump_study_file` / `read_study_file`  the spec as TOML and back, refusing a bad file
                      with its file, line, key, value and range, as `systems.system_file` does

Every case draws `N_UNIFORMS` standard uniforms in a fixed order. With "random" sampling
they come row by row from one PCG64 stream, so the first k cases are the same whatever
the case count; with "sobol" they are the rows of a scrambled Sobol sequence, whose
marginals are balanced when the count is a power of 2. Normals are the uniforms through
the inverse normal CDF.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from turboelectric.components.health import TurbomachineHealth
from turboelectric.errors import InputError
from turboelectric.systems.parameters import END_OF_LIFE, GTFHealth, HealthSets
from turboelectric.systems.system_file import did_you_mean, read_user_toml
from turboelectric.units import FT

__all__ = ["COMPONENTS", "ENGINES", "N_UNIFORMS", "SAMPLING", "SCALARS", "STUDY_FILE_KIND", "FleetSamples",
           "MonteCarloSpec", "draw_samples", "dump_study_file", "read_study_file", "wear_slope", "worn_multiplier"]

COMPONENTS = ("fan", "lpc", "hpc", "hpt", "lpt")
SCALARS = tuple(f"{c}_{m}" for c in COMPONENTS for m in ("flow", "eff"))
ENGINES = ("GTF1", "GTF2")
SAMPLING = ("random", "sobol")
STUDY_FILE_KIND = "turboelectric monte carlo"
# per case: two wears, the ISA deviation, the elevation, then each engine's ten scalars
N_UNIFORMS = len(ENGINES) + 2 + len(ENGINES) * len(SCALARS)
SEED_MAX = 2**63 - 1  # the largest integer a TOML file holds


class _Key(NamedTuple):
    attr: str  # the MonteCarloSpec field
    unit: str  # in the file
    lo: float  # range, in the file's unit
    hi: float
    scale: float  # file unit to SI
    note: str


def _scatter_note(scalar: str) -> str:
    component, what = scalar.split("_")
    what = "flow capacity" if what == "flow" else "efficiency"
    return f"{component} {what} multiplier, engine-to-engine 1 sigma, additive *assumed*"


# each key of each section of the file: its field, unit, range and meaning
FILE_KEYS: dict[str, dict[str, _Key]] = {
    "scatter": {f"{s}_sd": _Key(f"{s}_sd", "-", 0.0, 0.05, 1.0, _scatter_note(s)) for s in SCALARS},
    "correlation": {f"{c}_corr": _Key(f"{c}_corr", "-", -0.99, 0.99, 1.0,
                                      f"{c} flow-efficiency correlation of the scatter *assumed*")
                    for c in COMPONENTS},
    "wear": {
        "low": _Key("wear_low", "-", 0.0, 1.0, 1.0, "least wear, 0 new, 1 end of life (the system's healths)"),
        "high": _Key("wear_high", "-", 0.0, 1.0, 1.0, "most wear; uniform between, each engine its own"),
    },
    "ambient": {
        "dT_isa_low_K": _Key("dT_isa_low_K", "K", -40.0, 40.0, 1.0, "coldest day's ISA deviation *assumed*"),
        "dT_isa_high_K": _Key("dT_isa_high_K", "K", -40.0, 40.0, 1.0, "hottest day's ISA deviation; uniform"),
        "elevation_low_ft": _Key("elevation_low_m", "ft", 0.0, 10000.0, FT, "lowest airfield elevation *assumed*"),
        "elevation_high_ft": _Key("elevation_high_m", "ft", 0.0, 10000.0, FT,
                                  "highest airfield elevation; uniform *assumed*"),
    },
}
SECTION_NOTES = {"scatter": "engine-to-engine scatter of each health multiplier, as a fraction of it",
                 "correlation": "correlation of a component's flow and efficiency scatter",
                 "wear": "wear fraction between new and end of life, drawn per engine",
                 "ambient": "the takeoff day and airfield, drawn per aircraft, shared by both engines"}
_BY_ATTR = {k.attr: (section, key, k) for section, keys in FILE_KEYS.items() for key, k in keys.items()}
_ORDERED = (("wear_low", "wear_high"), ("dT_isa_low_K", "dT_isa_high_K"), ("elevation_low_m", "elevation_high_m"))


def _seed_problem(v) -> str | None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= SEED_MAX:
        return f"seed = {v!r} is not an integer within 0..2^63-1"
    return None


def _sampling_problem(v) -> str | None:
    if v not in SAMPLING:
        return f"sampling = {v!r} is not one of {', '.join(map(repr, SAMPLING))}{did_you_mean(str(v), SAMPLING)}"
    return None


def _value_problem(name: str, v, k: _Key, in_si: bool) -> str | None:
    """What is wrong with a value of field k, or None; `name` as the message quotes it."""
    unit, lo, hi = k.unit, k.lo, k.hi
    if in_si:
        unit, lo, hi = ("m" if unit == "ft" else unit), lo * k.scale, hi * k.scale
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return f"{name} = {v!r} is not a finite number [{unit}] within {lo:g}..{hi:g}"
    if not lo <= v <= hi:
        return f"{name} = {v!r} [{unit}] is outside its range {lo:g}..{hi:g} ({k.note})"
    return None


# MonteCarloSpec's defaults. The scatter is *assumed*: of the order of the production scatter
# of turbomachinery flow capacity and efficiency (a few tenths of a percent), not from a
# published table. The HPC scatters most, as it deteriorates most (END_OF_LIFE).
_FLOW_SD, _EFF_SD, _HPC_EFF_SD = 0.003, 0.004, 0.005
# *assumed* correlations, their signs those of the deterioration in END_OF_LIFE: a compressor
# built with an open tip clearance passes less flow and is less efficient (+); a turbine
# with an open nozzle throat passes more flow and is less efficient (-).
_COMPRESSOR_CORR, _TURBINE_CORR = 0.5, -0.5


@dataclass(frozen=True)
class MonteCarloSpec:
    """The distributions of the study's cases and the seed that draws them (module notes).

    The scatter fields (`<scalar>_sd`) are the 1-sigma deviation of each health multiplier
    from its worn value [-]; the `<component>_corr` fields correlate a component's flow and
    efficiency deviations; wear, ISA deviation [K] and elevation [m] are uniform on their
    low..high. Refuses a value outside its range with an InputError naming it.
    """

    seed: int = 20261221
    sampling: str = "random"
    fan_flow_sd: float = _FLOW_SD
    fan_eff_sd: float = _EFF_SD
    lpc_flow_sd: float = _FLOW_SD
    lpc_eff_sd: float = _EFF_SD
    hpc_flow_sd: float = _FLOW_SD
    hpc_eff_sd: float = _HPC_EFF_SD
    hpt_flow_sd: float = _FLOW_SD
    hpt_eff_sd: float = _EFF_SD
    lpt_flow_sd: float = _FLOW_SD
    lpt_eff_sd: float = _EFF_SD
    fan_corr: float = _COMPRESSOR_CORR
    lpc_corr: float = _COMPRESSOR_CORR
    hpc_corr: float = _COMPRESSOR_CORR
    hpt_corr: float = _TURBINE_CORR
    lpt_corr: float = _TURBINE_CORR
    wear_low: float = 0.0
    wear_high: float = 1.0
    dT_isa_low_K: float = -30.0
    dT_isa_high_K: float = 35.0
    elevation_low_m: float = 0.0
    elevation_high_m: float = 8000.0 * FT

    def __post_init__(self):
        problems = [_seed_problem(self.seed), _sampling_problem(self.sampling)]
        problems += [_value_problem(f"MonteCarloSpec.{attr}", getattr(self, attr), k, in_si=True)
                     for attr, (_, _, k) in _BY_ATTR.items()]
        problems += [f"MonteCarloSpec.{lo} = {getattr(self, lo)!r} is above {hi} = {getattr(self, hi)!r}"
                     for lo, hi in _ORDERED if getattr(self, lo) > getattr(self, hi)]
        problems = [p for p in problems if p]
        if problems:
            raise InputError("; ".join(problems))

    def sd(self, scalar: str) -> float:
        return getattr(self, f"{scalar}_sd")

    def corr(self, component: str) -> float:
        return getattr(self, f"{component}_corr")


def _frozen(a) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False  # a kept sample cannot change under the study that drew it
    return out


def worn_multiplier(scalar: str, health: GTFHealth = END_OF_LIFE) -> float:
    """The health multiplier `scalar` (one of SCALARS, "hpc_eff" say) of `health` (by default
    the embedded end of life)."""
    component, which = scalar.split("_")
    return getattr(getattr(health, component), which)


def wear_slope(scalar: str, sets: HealthSets = HealthSets()) -> float:
    """How far the multiplier `scalar` moves from new to end of life (`sets`, a system's
    `STARCDesign.health`): its derivative by the wear fraction."""
    return worn_multiplier(scalar, sets.eol) - worn_multiplier(scalar, sets.new)


@dataclass(frozen=True, eq=False)
class FleetSamples:
    """The drawn cases, one row per aircraft (module notes).

    wear          (N, 2) wear fraction of GTF1 and GTF2 [-]
    <scalar>      (N, 2) for each of SCALARS, the engine's additive deviation of that health
                  multiplier from its worn value [-]
    dT_isa_K      (N,) the day's ISA deviation [K]
    elevation_m   (N,) the airfield's elevation [m]
    """

    wear: np.ndarray
    fan_flow: np.ndarray
    fan_eff: np.ndarray
    lpc_flow: np.ndarray
    lpc_eff: np.ndarray
    hpc_flow: np.ndarray
    hpc_eff: np.ndarray
    hpt_flow: np.ndarray
    hpt_eff: np.ndarray
    lpt_flow: np.ndarray
    lpt_eff: np.ndarray
    dT_isa_K: np.ndarray
    elevation_m: np.ndarray

    def __post_init__(self):
        n = len(np.asarray(self.dT_isa_K))
        for f in dataclasses.fields(self):
            a = _frozen(getattr(self, f.name))
            shape = (n,) if f.name in ("dT_isa_K", "elevation_m") else (n, len(ENGINES))
            if a.shape != shape:
                raise InputError(f"FleetSamples.{f.name} has shape {a.shape}, not {shape}")
            object.__setattr__(self, f.name, a)

    @property
    def n(self) -> int:
        """The number of cases."""
        return len(self.dT_isa_K)

    def take(self, idx) -> FleetSamples:
        """The cases of rows idx (an int array, a boolean mask or a slice), in that order."""
        idx = idx if isinstance(idx, slice) else np.atleast_1d(np.asarray(idx))
        return FleetSamples(**{f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)})

    def multiplier(self, engine: int, scalar: str, sets: HealthSets = HealthSets()) -> np.ndarray:
        """(N,) health multiplier `scalar` of engine 0 or 1: worn by its wear fraction on the
        straight line from new to end of life (`sets`: a system's `STARCDesign.health`, by
        default the embedded healths), plus its deviation."""
        return (worn_multiplier(scalar, sets.new) + self.wear[:, engine] * wear_slope(scalar, sets)
                + getattr(self, scalar)[:, engine])

    def health(self, sets: HealthSets = HealthSets()) -> tuple[GTFHealth, GTFHealth]:
        """GTF1's and GTF2's health, each leaf an (N,) float array (`multiplier`)."""
        return tuple(GTFHealth(**{c: TurbomachineHealth(flow=self.multiplier(e, f"{c}_flow", sets),
                                                        eff=self.multiplier(e, f"{c}_eff", sets))
                                  for c in COMPONENTS})
                     for e in range(len(ENGINES)))

    def regression_inputs(self) -> dict[str, np.ndarray]:
        """The per-case inputs a regression of sensitivities is made on, as they were drawn,
        independent of one another (the multipliers are not: all of an engine's move with
        its wear, and a regression on them would share the credit between them): each
        engine's wear (`wear_GTF1`), its ten scatter deviations (`GTF1_fan_flow_scatter` ...),
        `dT_isa_K` and `elevation_m`, each (N,)."""
        out = {f"wear_{name}": self.wear[:, e] for e, name in enumerate(ENGINES)}
        out |= {f"{name}_{s}_scatter": getattr(self, s)[:, e] for e, name in enumerate(ENGINES) for s in SCALARS}
        return out | {"dT_isa_K": self.dT_isa_K, "elevation_m": self.elevation_m}

    @property
    def input_names(self) -> tuple[str, ...]:
        """The names of `regression_inputs`, in its order."""
        return (tuple(f"wear_{name}" for name in ENGINES) + tuple(f"{name}_{s}_scatter" for name in ENGINES
                                                                  for s in SCALARS) + ("dT_isa_K", "elevation_m"))

    def columns(self, sets: HealthSets = HealthSets()) -> dict[str, np.ndarray]:
        """Flat named (N,) columns for a per-case table: `wear_GTF1`, `wear_GTF2`, each engine's
        health multipliers (not the deviations), `dT_isa_K` and `elevation_ft` (feet, as
        airfields are quoted)."""
        out = {f"wear_{name}": self.wear[:, e] for e, name in enumerate(ENGINES)}
        out |= {f"{name}_{s}": self.multiplier(e, s, sets) for e, name in enumerate(ENGINES) for s in SCALARS}
        return out | {"dT_isa_K": self.dT_isa_K, "elevation_ft": self.elevation_m / FT}


def _uniforms(spec: MonteCarloSpec, n: int) -> np.ndarray:
    """(n, N_UNIFORMS) standard uniforms, a row per case (module notes)."""
    if spec.sampling == "random":
        # row-major from one stream: row i is the same whatever n is
        return np.random.Generator(np.random.PCG64(spec.seed)).random((n, N_UNIFORMS))
    with warnings.catch_warnings():
        # scipy warns that a count other than a power of 2 loses the balance of the marginals;
        # the study's case count is the user's, and the points stay a valid Sobol prefix
        warnings.filterwarnings("ignore", message="The balance properties of Sobol", category=UserWarning)
        return qmc.Sobol(N_UNIFORMS, scramble=True, rng=spec.seed).random(n)


def draw_samples(spec: MonteCarloSpec, n: int) -> FleetSamples:
    """n cases drawn from `spec`: the same cases for the same seed (module notes)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"the number of Monte Carlo cases is {n!r}; it must be an integer of at least 1")
    u = _uniforms(spec, int(n))
    wear, dT, elev, rest = u[:, 0:2], u[:, 2], u[:, 3], u[:, 4:]
    # ndtri(0) is -inf; a Sobol point or a PCG64 double can be exactly 0
    z = ndtri(np.clip(rest, 1e-12, 1.0 - 1e-12)).reshape(n, len(ENGINES), len(COMPONENTS), 2)
    deviations = {}
    for i, c in enumerate(COMPONENTS):
        z_flow, z_other, rho = z[:, :, i, 0], z[:, :, i, 1], spec.corr(c)
        # the lower Cholesky factor of [[1, rho], [rho, 1]] correlates two independent normals
        deviations[f"{c}_flow"] = spec.sd(f"{c}_flow") * z_flow
        deviations[f"{c}_eff"] = spec.sd(f"{c}_eff") * (rho * z_flow + math.sqrt(1.0 - rho**2) * z_other)
    return FleetSamples(
        wear=spec.wear_low + (spec.wear_high - spec.wear_low) * wear,
        dT_isa_K=spec.dT_isa_low_K + (spec.dT_isa_high_K - spec.dT_isa_low_K) * dT,
        elevation_m=spec.elevation_low_m + (spec.elevation_high_m - spec.elevation_low_m) * elev,
        **deviations)


def _in_file_unit(value_si: float, k: _Key) -> float:
    """The file value that reads back to `value_si` to the last bit where one exists (a
    length in m over FT and back can be an ulp off)."""
    v = value_si / k.scale
    for candidate in (v, math.nextafter(v, math.inf), math.nextafter(v, -math.inf)):
        if candidate * k.scale == value_si:
            return candidate
    return v


def dump_study_file(spec: MonteCarloSpec = MonteCarloSpec()) -> str:
    """The TOML text of a spec (module notes); reads back to an equal spec."""
    lines = ["# A Monte Carlo operability study: the distributions its cases are drawn from. Edit any",
             "# value and pass the file to the study; a key left out keeps its default.",
             "# Each line says [unit] range; meaning [source].",
             f"kind = {json.dumps(STUDY_FILE_KIND)}",
             f"seed = {spec.seed}  # [-] 0..2^63-1; the seed: the same seed draws the same cases",
             f"sampling = {json.dumps(spec.sampling)}  # [-] {' or '.join(map(json.dumps, SAMPLING))}; "
             "PCG64 pseudo-random, or a scrambled Sobol sequence (balanced at a power-of-2 count)"]
    for section, keys in FILE_KEYS.items():
        lines += ["", f"[{section}]", f"# {SECTION_NOTES[section]}"]
        for key, k in keys.items():
            value = _in_file_unit(float(getattr(spec, k.attr)), k)
            lines.append(f"{key} = {value!r}  # [{k.unit}] {k.lo:g}..{k.hi:g}; {k.note}")
    return "\n".join(lines) + "\n"


def read_study_file(path) -> MonteCarloSpec:
    """The MonteCarloSpec a study file says; an InputError naming the file, line, key, value
    and range for anything else (module notes)."""
    path = Path(path)
    data, at = read_user_toml(path, f"study file {path}", STUDY_FILE_KIND, "dump_study_file writes a study file")
    top = ("kind", "seed", "sampling")
    names = (*top, *FILE_KEYS)
    for key, v in data.items():
        if key not in names:
            where = at(key) if isinstance(v, dict) else at("", key)  # a [table] or a bare key
            raise InputError(f"{where}: unknown section or key {key!r}{did_you_mean(key, names)} "
                             f"(the keys are {', '.join(top)}; the sections {', '.join(FILE_KEYS)})")
        if key in FILE_KEYS and not isinstance(v, dict):
            raise InputError(f"{at('', key)}: {key} must be a [{key}] table")
        if key in top and isinstance(v, dict):
            raise InputError(f"{at(key)}: {key} is a key, not a [{key}] table")
    values, where = {}, {}
    for key, problem in (("seed", _seed_problem), ("sampling", _sampling_problem)):
        if key in data:
            if (p := problem(data[key])) is not None:
                raise InputError(f"{at('', key)}: {p}")
            values[key] = int(data[key]) if key == "seed" else data[key]
    for section, keys in FILE_KEYS.items():
        given = data.get(section, {})
        for key, v in given.items():
            if key not in keys:
                raise InputError(f"{at(section, key)}: unknown key {section}.{key}{did_you_mean(key, keys)} "
                                 f"(the keys of [{section}] are {', '.join(keys)})")
            k = keys[key]
            if (p := _value_problem(f"{section}.{key}", v, k, in_si=False)) is not None:
                raise InputError(f"{at(section, key)}: {p}")
            values[k.attr], where[k.attr] = float(v) * k.scale, (section, key, v)
    return _ordered(values, where, at)


def _ordered(values: dict, where: dict, at) -> MonteCarloSpec:
    """The spec of `values` over the defaults, each low..high pair refused if reversed;
    `where` has the file's (section, key, value) of each field it gave."""
    default = MonteCarloSpec()
    merged = {f.name: values.get(f.name, getattr(default, f.name)) for f in dataclasses.fields(default)}
    for lo, hi in _ORDERED:
        if merged[lo] > merged[hi]:
            section, key, _ = where.get(hi) or where[lo]
            quoted = {a: where[a][2] if a in where else _in_file_unit(merged[a], _BY_ATTR[a][2]) for a in (lo, hi)}
            raise InputError(f"{at(section, key)}: {section}.{_BY_ATTR[lo][1]} = {quoted[lo]!r} is above "
                             f"{section}.{_BY_ATTR[hi][1]} = {quoted[hi]!r} [{_BY_ATTR[lo][2].unit}]; "
                             "the low end must not exceed the high end")
    return MonteCarloSpec(**merged)
