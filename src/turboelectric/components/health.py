"""Health parameters of one turbomachine: how deterioration enters the maps."""

from dataclasses import dataclass

import jax


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TurbomachineHealth:
    """Multipliers on a map's scaled flow capacity and efficiency.

    flow  multiplies corrected flow (compressor Wc, turbine flow parameter) [-]
    eff   multiplies adiabatic efficiency [-]
    A new engine is 1.0 on both; deterioration lowers compressor flow and every efficiency
    and raises turbine flow capacity (eroded nozzle guide vanes). A compressor's surge line
    stays the new one's in corrected flow (components.compressor): the flow scalar moves the
    operating characteristic, not the stall limit.
    """

    flow: float = 1.0
    eff: float = 1.0
