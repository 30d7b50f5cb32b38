"""The shipped generic maps (NASA NPSS/pyCycle high-bypass turbofan), loaded by name.

Files live in `maps/data/` (see `maps/data/NOTICE`) and are regenerated from the installed
pyCycle by `tools/convert_pycycle_maps.py`.
"""

from functools import lru_cache
from importlib import resources

from turboelectric.errors import InputError
from turboelectric.maps.npss import read_npss_map
from turboelectric.maps.types import CompressorMap, TurbineMap

__all__ = ["MAP_NAMES", "load_map"]

MAP_NAMES = ("fan", "lpc", "hpc", "hpt", "lpt")


@lru_cache(maxsize=None)
def load_map(name: str) -> CompressorMap | TurbineMap:
    """The shipped map `name` (one of MAP_NAMES), read once and cached.

    Maps are immutable, so sharing the cached object is safe.
    """
    if name not in MAP_NAMES:
        raise InputError(f"unknown map {name!r}; expected one of {', '.join(MAP_NAMES)}")
    res = resources.files("turboelectric.maps").joinpath("data", f"{name}.map")
    return read_npss_map(res.read_text(), source=f"turboelectric/maps/data/{name}.map",
                         name=name)
