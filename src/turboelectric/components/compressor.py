"""Compressor (fan, LPC, HPC) on an R-line map.

Stations: in → out.  Independents: mechanical speed N [rad/s], map R-line [-].
Design: map scalars come from the design point (see systems/gtf_design.py).
Off-design: the caller closes the flow error `Wc - Wc_map` with its own solver.
"""

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.components.health import TurbomachineHealth
from turboelectric.gas import thermo
from turboelectric.gas.station import FlowStation, T_STD
from turboelectric.maps.lookup import surge_PR_at_Wc
from turboelectric.maps.scaling import MapScalars, scaled_compressor
from turboelectric.maps.types import CompressorMap


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CompressorPerformance:
    """Operating point of one compressor.

    Nc corrected speed [rad/s]; NcMap, Rline map coordinates [-]; Wc corrected inlet flow of
    the stream [kg/s]; Wc_map flow the map passes at (Nc, Rline) [kg/s]; PR [-]; eff adiabatic
    efficiency [-]; power absorbed [W]; SM stall margin at constant corrected flow [%].
    """

    Nc: jax.Array
    NcMap: jax.Array
    Rline: jax.Array
    Wc: jax.Array
    Wc_map: jax.Array
    PR: jax.Array
    eff: jax.Array
    power: jax.Array
    SM: jax.Array


def compressor(flow: FlowStation, N, Rline, cmap: CompressorMap, scalars: MapScalars,
               health: TurbomachineHealth = TurbomachineHealth()):
    """Compress `flow` at speed N [rad/s] and map R-line; returns (outlet, performance)."""
    Nc = N / jnp.sqrt(flow.Tt / T_STD)
    Wc_map, PR, eff, NcMap = scaled_compressor(cmap, scalars, Nc, Rline)
    Wc_map = Wc_map * health.flow
    eff = eff * health.eff
    T_ideal = thermo.T_isentropic(flow.Tt, flow.FAR, PR)
    ht = flow.ht + (thermo.h(T_ideal, flow.FAR) - flow.ht) / eff
    out = FlowStation.from_WhP(flow.W, ht, flow.Pt * PR, flow.FAR)
    # The surge line scales with the design scalars (it is the designed compressor's), but not
    # with the health flow scalar: a worn compressor passes less flow at a given speed and
    # R-line, and its stall line does not move to lower flow with it (tip-clearance growth
    # and erosion lower the stall pressure rise; they never raise it). So margin is taken
    # against the new compressor's line at the operating corrected flow. T-MATS and NPSS
    # scale the line with every flow scalar, which makes a flow-capacity loss look like a
    # margin gain (4 % less HPC flow: 23.8 -> 28.2 % at 35,000 ft, M 0.78, 89 % Nfc).
    WcMap_new_engine = Wc_map / scalars.s_Wc
    PRmap_surge = surge_PR_at_Wc(cmap, NcMap, WcMap_new_engine)
    PR_surge = (PRmap_surge - 1.0) * scalars.s_PR + 1.0
    SM = (PR_surge / PR - 1.0) * 100.0
    perf = CompressorPerformance(Nc=Nc, NcMap=NcMap, Rline=jnp.asarray(Rline, float), Wc=flow.Wc(),
                                 Wc_map=Wc_map, PR=PR, eff=eff, power=flow.W * (ht - flow.ht), SM=SM)
    return out, perf
