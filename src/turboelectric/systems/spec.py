"""What a STARC-ABL system is made from, as one immutable tree: the GTF's and the tail fan's
design inputs, the strings' efficiencies and ratings, the buses' battery, the maps, the
healths its studies fly (new and end of life), its limits' margins and its controller's
design options. `systems.defaults.build_system`
designs a system from it; `systems.system_file` writes it to and reads it from TOML.

The tree holds inputs only: everything a design derives (flows, areas, map scalars,
inertias, the cable's resistance) is derived again from it, so two systems built from equal
specs are the same system to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from turboelectric.electrical.battery import BatteryInputs
from turboelectric.electrical.network import StringEfficiencies
from turboelectric.systems.control_inputs import ControllerDesignOptions, LimitMargins
from turboelectric.systems.parameters import END_OF_LIFE, NEW_ENGINE, GTFDesignInputs, HealthInputs, HealthSets
from turboelectric.systems.tailfan_parameters import TailFanDesignInputs

__all__ = ["EMBEDDED", "MAP_ROLES", "MapFiles", "SystemSpec", "recorded_inputs"]

# a map role that names no file: the shipped map of its kind (maps.library)
EMBEDDED = "embedded"
# each role and the shipped map that fills it: the tail fan is designed on the GTF fan's map
MAP_ROLES = {"fan": "fan", "lpc": "lpc", "hpc": "hpc", "hpt": "hpt", "lpt": "lpt", "tailfan": "fan"}


@dataclass(frozen=True)
class MapFiles:
    """Which map each turbomachine is designed on: EMBEDDED or the absolute path of an
    NPSS/T-MATS text map file (maps.npss)."""

    fan: str = EMBEDDED
    lpc: str = EMBEDDED
    hpc: str = EMBEDDED
    hpt: str = EMBEDDED
    lpt: str = EMBEDDED
    tailfan: str = EMBEDDED


@dataclass(frozen=True)
class SystemSpec:
    """The inputs of a whole system (module notes); the default is the embedded STARC-ABL."""

    gtf: GTFDesignInputs = field(default_factory=GTFDesignInputs)
    tailfan: TailFanDesignInputs = field(default_factory=TailFanDesignInputs)
    strings: StringEfficiencies = field(default_factory=StringEfficiencies)
    # the battery on each DC bus: none by default; not part of the built system (the hybrid
    # study, the one that flies packs, sizes and flies them from it)
    battery: BatteryInputs = field(default_factory=BatteryInputs)
    health_new: HealthInputs = field(default_factory=lambda: HealthInputs.of(NEW_ENGINE))
    health_eol: HealthInputs = field(default_factory=lambda: HealthInputs.of(END_OF_LIFE))
    limits: LimitMargins = field(default_factory=LimitMargins)
    controller_design: ControllerDesignOptions = field(default_factory=ControllerDesignOptions)
    maps: MapFiles = field(default_factory=MapFiles)

    def health_sets(self) -> HealthSets:
        """The healths the built system's studies fly."""
        return HealthSets(new=self.health_new.health(), eol=self.health_eol.health())


def recorded_inputs(p):
    """The design inputs a design records (`GTFDesign.inputs`, `TailFanDesign.inputs`): as
    given, or None for inputs holding arrays (a sweep differentiated through the design),
    which the static metadata jit hashes cannot hold."""
    try:
        hash(p)
    except TypeError:
        return None
    return p
