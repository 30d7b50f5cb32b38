"""Components: the engine elements, each a pure function of its inlet station(s), its
independents and its parameters, returning outlet station(s) and a small performance record.

May import gas/ and maps/ only. Units SI: speeds in rad/s, powers in W, torques in N·m.
Independents (Rline, PR, speeds) come in from the caller; the residuals that close them
(flow errors, torque balances) are formed by the assembled system in systems/.
"""

from turboelectric.components.ducts import bleed, duct, mix, split
from turboelectric.components.inlet import bli_inlet, bli_recovery, expansion_velocity, ram_inlet
from turboelectric.components.compressor import CompressorPerformance, compressor
from turboelectric.components.burner import burner
from turboelectric.components.turbine import TurbinePerformance, turbine
from turboelectric.components.nozzle import (NozzlePerformance, area_at_mach, convergent_nozzle,
                                             static_state_at_area)
from turboelectric.components.health import TurbomachineHealth

__all__ = [
    "bleed", "duct", "mix", "split", "ram_inlet", "bli_inlet", "bli_recovery", "expansion_velocity",
    "CompressorPerformance", "compressor", "burner", "TurbinePerformance", "turbine",
    "NozzlePerformance", "convergent_nozzle", "static_state_at_area", "area_at_mach",
    "TurbomachineHealth",
]
