"""The embedded STARC-ABL defaults, designed once per process: the GTF designed at its
design inputs and the whole system around two of them. Here, in the systems layer, so that
every layer above (solvers to studies, validation, the api) shares one cached design
without importing the api; `turboelectric.api` re-exports both."""

from __future__ import annotations

from functools import lru_cache

from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.gtf_design import design_gtf
from turboelectric.systems.parameters import GTFDesignInputs


@lru_cache(maxsize=4)
def default_design(p: GTFDesignInputs = GTFDesignInputs()) -> GTFDesign:
    """The designed STARC-ABL GTF (cached: a design is a Newton solve of its own)."""
    return design_gtf(p)


@lru_cache(maxsize=2)
def default_system():
    """The designed STARC-ABL system (cached)."""
    from turboelectric.systems.starc_abl import build_starc_design  # noqa: PLC0415
    from turboelectric.systems.tailfan_design import design_tailfan  # noqa: PLC0415

    return build_starc_design(default_design(), design_tailfan())
