"""Electrical layer: power flow on a bus admittance matrix and the network parts
(generator, rectifier, DC bus, cable, inverter, motor); the detailed model of the same
strings.

powerflow  AC Newton-Raphson power flow in polar form (paper Eq. 2-3), per unit, with the
           MATPOWER pi-model admittance matrix; general, used to check the DC strings.
network    the STARC-ABL generator → rectifier → DC bus → cable → inverter → motor strings
           (paper §IV.C.1, Table 2), SI units, as parameters and pure functions: a string's
           scaled residual for a caller's Newton, its full state, and faults as inputs.

machines       PM synchronous machine in dq (salient, sinusoidal back-EMF) and its sizing
converters     switching-average two-level bridge with IGBT/diode conduction and switching losses
drive_control  field-oriented current loops, MTPA and flux weakening, speed and DC-link loops
detailed       both strings and the tail-fan shaft with protection and faults, RK4 in lax.scan

battery    a pack of one cell's Thevenin circuit (OCV table, R0, RC pairs) with a two-node
           thermal model, its limits and its sizing from an energy and a power (issue 22)
dcdc       the pack's bidirectional DC/DC converter: an average model with its efficiency
           and limits, and a switching-average half-bridge with its inductor current loop

May import gas/ (for nothing yet) and no higher layer.
"""

from turboelectric.electrical.powerflow import (BusType, Branches, PowerFlowProblem,
                                                PowerFlowResult, PowerFlowStatus, build_ybus,
                                                bus_injections, check_converged, make_branches,
                                                solve_power_flow)
from turboelectric.electrical.network import (MOTOR_RATED_W, TAIL_FAN_RATED_W, Cable, DCBus,
                                              Generator, Inverter, Motor, Rectifier, StringEfficiencies,
                                              StringParams,
                                              StringState, receiving_voltage, share_demand,
                                              solve_string, string_residual, string_solution)

__all__ = [
    "BusType", "Branches", "PowerFlowProblem", "PowerFlowResult", "PowerFlowStatus", "build_ybus",
    "bus_injections", "check_converged", "make_branches", "solve_power_flow",
    "MOTOR_RATED_W", "TAIL_FAN_RATED_W", "Cable", "DCBus", "Generator", "Inverter", "Motor", "Rectifier", "StringEfficiencies",
    "StringParams", "StringState",
    "receiving_voltage", "share_demand", "solve_string", "string_residual", "string_solution",
]
