"""Systems designed once per process: the embedded STARC-ABL (its GTF designed at its design
inputs and the whole system around two of them) and any other built from a `SystemSpec`
(a user's system file). Here, in the systems layer, so that every layer above (solvers to
studies, validation, the api) shares one cached design without importing the api;
`turboelectric.api` re-exports them."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from turboelectric.errors import InputError
from turboelectric.maps.library import load_map
from turboelectric.maps.npss import read_npss_map
from turboelectric.maps.types import CompressorMap, TurbineMap
from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.gtf_design import GTFMaps, design_gtf
from turboelectric.systems.parameters import GTFDesignInputs
from turboelectric.systems.spec import EMBEDDED, MAP_ROLES, SystemSpec
from turboelectric.systems.starc_abl import STARCDesign, build_starc_design
from turboelectric.systems.tailfan_design import design_tailfan

__all__ = ["build_system", "default_design", "default_system", "spec_maps"]

# the kind of map each role takes: a compressor map for a turbine would be refused late
# and obscurely by the design, so it is refused here by name
_MAP_KIND = {"fan": CompressorMap, "lpc": CompressorMap, "hpc": CompressorMap, "hpt": TurbineMap,
             "lpt": TurbineMap, "tailfan": CompressorMap}


def default_design(p: GTFDesignInputs | None = None) -> GTFDesign:
    """The STARC-ABL GTF designed on the shipped maps at `p` (default the embedded inputs;
    cached: a design is a Newton solve of its own)."""
    return _designed(GTFDesignInputs() if p is None else p)


# one cache key per set of inputs, however they were passed (none, or equal ones)
@lru_cache(maxsize=4)
def _designed(p: GTFDesignInputs) -> GTFDesign:
    return design_gtf(p)


@lru_cache(maxsize=8)
def _map(role: str, path: str):
    if path == EMBEDDED:
        return load_map(MAP_ROLES[role])
    m = read_npss_map(Path(path), name=role)  # a Path: the reader takes a str with a newline for map text
    if not isinstance(m, _MAP_KIND[role]):
        raise InputError(f"maps.{role} = {path!r} is a {type(m).__name__}, but the {role} needs a "
                         f"{_MAP_KIND[role].__name__}")
    return m


def spec_maps(spec: SystemSpec) -> tuple[GTFMaps, CompressorMap]:
    """The GTF's five maps and the tail fan's, read from the files the spec names."""
    m = spec.maps
    return (GTFMaps(fan=_map("fan", m.fan), lpc=_map("lpc", m.lpc), hpc=_map("hpc", m.hpc),
                    hpt=_map("hpt", m.hpt), lpt=_map("lpt", m.lpt)), _map("tailfan", m.tailfan))


def build_system(spec: SystemSpec | None = None) -> STARCDesign:
    """The system a spec describes (default the embedded one), designed (cached per spec:
    equal specs share one design). On the shipped maps the GTF is `default_design`'s, so
    the embedded spec gives the embedded system itself."""
    return _built(SystemSpec() if spec is None else spec)


@lru_cache(maxsize=4)
def _built(spec: SystemSpec) -> STARCDesign:
    gtf_maps, tailfan_map = spec_maps(spec)
    shipped = all(getattr(spec.maps, role) == EMBEDDED for role in ("fan", "lpc", "hpc", "hpt", "lpt"))
    gtf = default_design(spec.gtf) if shipped else design_gtf(spec.gtf, gtf_maps)
    return build_starc_design(gtf, design_tailfan(spec.tailfan, tailfan_map), spec.strings.params(),
                              health=spec.health_sets(), limits=spec.limits, design_options=spec.controller_design)


def default_system() -> STARCDesign:
    """The embedded STARC-ABL system (cached)."""
    return build_system()
