"""One geared turbofan: the flow path assembled from components, as residuals and outputs.

Stations (SAE ARP755 numbering):
  0 free stream · 2 fan face · 21 fan exit · 13 bypass after splitter · 17 bypass nozzle inlet
  23 LPC inlet · 24 LPC exit · 24b after VBV · 25 HPC inlet · 3 HPC exit · 31 burner inlet
  4 burner exit · 41 HPT rotor inlet (nozzle cooling mixed in) · 44 HPT exit · 45 LPT inlet
  (rotor cooling mixed in) · 5 LPT exit · 7 core nozzle inlet (LPT-exit bleed mixed in)

Off-design independents (flow part, all scaled to order one):
  Wc2/Wc2_des, BPR/BPR_des, Rline fan, Rline LPC, Rline HPC, PR_HPT/PR_HPT_des, PR_LPT/PR_LPT_des
Their residuals: fan, LPC, HPC, HPT, LPT flow errors, core and bypass nozzle flow errors.
Spool speeds N_L, N_H are separate arguments: the steady solver treats them as unknowns
closed by the net torques, a transient integrates them as states (paper Eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.components import (
    bleed,
    burner,
    compressor,
    convergent_nozzle,
    duct,
    mix,
    ram_inlet,
    split,
    static_state_at_area,
    turbine,
)
from turboelectric.gas.atmosphere import check_flight_condition, flight_totals
from turboelectric.gas.station import P_STD, T_STD
from turboelectric.maps.scaling import MapScalars
from turboelectric.maps.types import CompressorMap, TurbineMap
from turboelectric.systems.input_checks import finite_in, first_bad
from turboelectric.systems.parameters import NEW_ENGINE, VAFN_RANGE, VBV_MAX, GTFDesignInputs, GTFHealth

FLOW_INDEPENDENTS = ("Wc2", "BPR", "Rline_fan", "Rline_LPC", "Rline_HPC", "PR_HPT", "PR_LPT")
FLOW_RESIDUALS = ("fan_flow", "LPC_flow", "HPC_flow", "HPT_flow", "LPT_flow", "core_nozzle_flow",
                  "bypass_nozzle_flow")
STATIONS = ("2", "21", "13", "17", "23", "24", "25", "3", "4", "41", "44", "45", "5", "7")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFDesign:
    """A designed GTF: maps, their scalars, fixed areas, losses, and the design-point values
    that scale the independents and residuals. Produced by `systems.gtf_design.design_gtf`;
    every leaf is an array so a design can be batched or differentiated."""

    fan_map: CompressorMap
    lpc_map: CompressorMap
    hpc_map: CompressorMap
    hpt_map: TurbineMap
    lpt_map: TurbineMap
    fan_s: MapScalars
    lpc_s: MapScalars
    hpc_s: MapScalars
    hpt_s: MapScalars
    lpt_s: MapScalars
    A_core: jax.Array  # core nozzle throat [m²]
    A_bypass: jax.Array  # bypass nozzle throat at VAFN = 1 [m²]
    A3: jax.Array  # HPC exit flow area, for Ps3 [m²]
    ram_recovery: jax.Array
    dPqP_core_duct: jax.Array
    dPqP_LPC_HPC: jax.Array
    dPqP_burner: jax.Array
    dPqP_HPT_LPT: jax.Array
    dPqP_LPT_exit: jax.Array
    dPqP_bypass: jax.Array
    Cv_core: jax.Array
    Cv_bypass: jax.Array
    LHV: jax.Array  # [J/kg]
    burner_eff: jax.Array
    cool_HPT_inlet: jax.Array
    cool_HPT_exit: jax.Array
    bleed_LPT_exit: jax.Array
    customer_bleed: jax.Array
    gear_ratio: jax.Array  # N_L / N_fan [-]
    gear_eff: jax.Array
    # design-point values (scales)
    Wc2_des: jax.Array
    BPR_des: jax.Array
    Rline_des: jax.Array  # (fan, LPC, HPC)
    PR_HPT_des: jax.Array
    PR_LPT_des: jax.Array
    N_L_des: jax.Array  # [rad/s]
    N_H_des: jax.Array  # [rad/s]
    Tt2_des: jax.Array  # [K]
    Pt2_des: jax.Array  # [Pa]
    Wf_des: jax.Array  # [kg/s]
    Nfc_des: jax.Array  # corrected fan speed [rad/s]
    Wc_LPC_des: jax.Array
    Wc_HPC_des: jax.Array
    Wp_HPT_des: jax.Array
    Wp_LPT_des: jax.Array
    W_core_nozzle_des: jax.Array
    W_bypass_nozzle_des: jax.Array
    torque_L_des: jax.Array  # LPT torque at design [N·m]
    torque_H_des: jax.Array  # HPT torque at design [N·m]
    # What the design was sized from, static (not a leaf): whatever needs a design input
    # later (the schedules' extraction, the paper's sweeps) reads it here instead of the
    # embedded defaults, so a system from a user's file stays one system throughout.
    inputs: GTFDesignInputs | None = field(default=None, metadata=dict(static=True))


def design_inputs_of(design: GTFDesign) -> GTFDesignInputs:
    """What `design` was sized from: its `inputs`, or the embedded inputs for a design put
    together by hand (which records none)."""
    return GTFDesignInputs() if design.inputs is None else design.inputs


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFInputs:
    """Operating inputs of one GTF.

    alt_m geopotential altitude [m]; mach [-]; dT_isa [K]; Wf fuel flow [kg/s]; VBV fraction
    of LPC exit flow bled overboard [-]; VAFN bypass nozzle area / design area [-];
    P_LP_ext generator shaft power on the LP spool [W]; P_HP_ext cabin power on the HP spool
    [W]; LP_ext_max_fraction caps the LP extraction at that fraction of the LPT power [-]
    (1 leaves it uncapped: the NPSS baseline schedule of the paper uses 0.33); health.
    """

    alt_m: jax.Array
    mach: jax.Array
    dT_isa: jax.Array = 0.0
    Wf: jax.Array = 0.0
    VBV: jax.Array = 0.0
    VAFN: jax.Array = 1.0
    P_LP_ext: jax.Array = 0.0
    P_HP_ext: jax.Array = 0.0
    LP_ext_max_fraction: jax.Array = 1.0
    health: GTFHealth = NEW_ENGINE


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFOutputs:
    """Everything a GTF evaluation reports. Forces [N], powers [W], speeds [rad/s],
    temperatures [K], pressures [Pa], flows [kg/s], margins [%]."""

    stations: dict
    Fn: jax.Array
    Fg_core: jax.Array
    Fg_bypass: jax.Array
    F_ram: jax.Array
    Wf: jax.Array
    TSFC: jax.Array  # [kg/(N·s)]
    BPR: jax.Array
    OPR: jax.Array
    T4: jax.Array
    T41: jax.Array
    EGT: jax.Array  # LPT exit total temperature
    Ps3: jax.Array
    N_fan: jax.Array
    N_L: jax.Array
    N_H: jax.Array
    Nfc: jax.Array  # corrected fan speed [rad/s]
    Nfc_pct: jax.Array  # corrected fan speed, % of design
    SM_fan: jax.Array
    SM_LPC: jax.Array
    SM_HPC: jax.Array
    PR_fan: jax.Array
    PR_LPC: jax.Array
    PR_HPC: jax.Array
    PR_HPT: jax.Array
    PR_LPT: jax.Array
    eff_fan: jax.Array
    eff_LPC: jax.Array
    eff_HPC: jax.Array
    eff_HPT: jax.Array
    eff_LPT: jax.Array
    P_fan: jax.Array
    P_LPC: jax.Array
    P_HPC: jax.Array
    P_HPT: jax.Array
    P_LPT: jax.Array
    P_LP_ext: jax.Array
    P_HP_ext: jax.Array
    torque_L: jax.Array  # net torque on the LP spool [N·m]
    torque_H: jax.Array  # net torque on the HP spool [N·m]
    W_VBV: jax.Array
    W_customer: jax.Array
    Ps_amb: jax.Array
    Rline_fan: jax.Array
    Rline_LPC: jax.Array
    Rline_HPC: jax.Array


def inlet_state(design: GTFDesign, inputs: GTFInputs):
    """Free stream and fan-face totals (Tt2 [K], Pt2 [Pa]) for the flight condition."""
    fs = flight_totals(inputs.alt_m, inputs.mach, inputs.dT_isa)
    return fs, fs.Tt, fs.Pt * design.ram_recovery


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFEnergyFlows:
    """One GTF's energy flows at one instant [W], enthalpies as `FlowStation.ht` (from
    298.15 K, the fuel's reference too): P_fuel_chemical Wf·LHV; H_inlet the captured
    stream's W2·ht2; H_nozzles the core and bypass nozzles' W·ht; H_bleeds what the VBV
    (at station 24) and the customer bleed (station 3) take overboard; P_combustion_loss
    the fuel's energy the burner's efficiency leaves unreleased; P_extracted the LP and HP
    shafts' extraction; P_gear_loss the fan gearbox's; P_spool_acceleration Σ τ·N of both
    spools (what goes into their kinetic energy)."""

    P_fuel_chemical: jax.Array
    H_inlet: jax.Array
    H_nozzles: jax.Array
    H_bleeds: jax.Array
    P_combustion_loss: jax.Array
    P_extracted: jax.Array
    P_gear_loss: jax.Array
    P_spool_acceleration: jax.Array


def energy_flows(design: GTFDesign, out: GTFOutputs) -> GTFEnergyFlows:
    """The GTF's energy flows (GTFEnergyFlows) from one evaluation's outputs. In the model,
    P_fuel_chemical + H_inlet equals the sum of the others at every instant: every component
    changes its stream's W·ht by the power it exchanges with a shaft, and splits, mixes and
    ducts keep W·ht (studies.hybrid_energy checks it over each run)."""
    st = out.stations
    P_fuel = out.Wf * design.LHV
    return GTFEnergyFlows(
        P_fuel_chemical=P_fuel, H_inlet=st["2"].W * st["2"].ht,
        H_nozzles=st["7"].W * st["7"].ht + st["17"].W * st["17"].ht,
        H_bleeds=out.W_VBV * st["24"].ht + out.W_customer * st["3"].ht,
        P_combustion_loss=(1.0 - design.burner_eff) * P_fuel, P_extracted=out.P_LP_ext + out.P_HP_ext,
        P_gear_loss=out.P_fan * (1.0 / design.gear_eff - 1.0),
        P_spool_acceleration=out.torque_L * out.N_L + out.torque_H * out.N_H)


def evaluate(design: GTFDesign, inputs: GTFInputs, x_flow, N_L, N_H):
    """Run the flow path once.

    x_flow  the seven scaled flow independents (see FLOW_INDEPENDENTS)
    N_L, N_H  LP and HP spool speeds [rad/s]
    Returns (flow residuals [7], net spool torques (LP, HP) [N·m], GTFOutputs).
    """
    d, h = design, inputs.health
    Wc2 = x_flow[0] * d.Wc2_des
    BPR = x_flow[1] * d.BPR_des
    Rline_fan, Rline_LPC, Rline_HPC = x_flow[2], x_flow[3], x_flow[4]
    PR_HPT = x_flow[5] * d.PR_HPT_des
    PR_LPT = x_flow[6] * d.PR_LPT_des

    fs, Tt2, Pt2 = inlet_state(d, inputs)
    W = Wc2 * (Pt2 / P_STD) / jnp.sqrt(Tt2 / T_STD)
    st2, F_ram = ram_inlet(W, fs.Tt, fs.Pt, fs.V, d.ram_recovery)

    N_fan = N_L / d.gear_ratio
    st21, fan = compressor(st2, N_fan, Rline_fan, d.fan_map, d.fan_s, h.fan)
    st23, st13 = split(st21, BPR)
    st23 = duct(st23, d.dPqP_core_duct)
    st24, lpc = compressor(st23, N_L, Rline_LPC, d.lpc_map, d.lpc_s, h.lpc)
    st24b, vbv_flow = bleed(st24, inputs.VBV)
    st25 = duct(st24b, d.dPqP_LPC_HPC)
    st3, hpc = compressor(st25, N_H, Rline_HPC, d.hpc_map, d.hpc_s, h.hpc)

    W3 = st3.W
    cool_in = st3.with_W(W3 * d.cool_HPT_inlet)
    cool_out = st3.with_W(W3 * d.cool_HPT_exit)
    bleed_lpt = st3.with_W(W3 * d.bleed_LPT_exit)
    W_customer = W3 * d.customer_bleed
    st31 = st3.with_W(W3 - cool_in.W - cool_out.W - bleed_lpt.W - W_customer)

    st4 = burner(st31, inputs.Wf, d.LHV, d.burner_eff, d.dPqP_burner)
    st41 = mix(st4, cool_in)
    st44, hpt = turbine(st41, N_H, PR_HPT, d.hpt_map, d.hpt_s, h.hpt)
    st45 = duct(mix(st44, cool_out), d.dPqP_HPT_LPT)
    st5, lpt = turbine(st45, N_L, PR_LPT, d.lpt_map, d.lpt_s, h.lpt)
    st7 = duct(mix(st5, bleed_lpt), d.dPqP_LPT_exit)
    st17 = duct(st13, d.dPqP_bypass)

    noz_core = convergent_nozzle(st7, d.A_core, fs.Ps, d.Cv_core)
    noz_byp = convergent_nozzle(st17, d.A_bypass * inputs.VAFN, fs.Ps, d.Cv_bypass)

    P_LP_ext = jnp.minimum(inputs.P_LP_ext, inputs.LP_ext_max_fraction * lpt.power)
    torque_L = (lpt.power - fan.power / d.gear_eff - lpc.power - P_LP_ext) / N_L
    torque_H = (hpt.power - hpc.power - inputs.P_HP_ext) / N_H

    flow_residuals = jnp.stack([
        (fan.Wc - fan.Wc_map) / d.Wc2_des,
        (lpc.Wc - lpc.Wc_map) / d.Wc_LPC_des,
        (hpc.Wc - hpc.Wc_map) / d.Wc_HPC_des,
        (hpt.Wp - hpt.Wp_map) / d.Wp_HPT_des,
        (lpt.Wp - lpt.Wp_map) / d.Wp_LPT_des,
        (st7.W - noz_core.W_capacity) / d.W_core_nozzle_des,
        (st17.W - noz_byp.W_capacity) / d.W_bypass_nozzle_des,
    ])

    Fn = noz_core.Fg + noz_byp.Fg - F_ram
    Ps3, _, _ = static_state_at_area(st3, d.A3)
    Nfc = N_fan / jnp.sqrt(Tt2 / T_STD)
    stations = {"2": st2, "21": st21, "13": st13, "17": st17, "23": st23, "24": st24, "25": st25,
                "3": st3, "4": st4, "41": st41, "44": st44, "45": st45, "5": st5, "7": st7}
    out = GTFOutputs(
        stations=stations, Fn=Fn, Fg_core=noz_core.Fg, Fg_bypass=noz_byp.Fg, F_ram=F_ram,
        Wf=jnp.asarray(inputs.Wf, float), TSFC=inputs.Wf / Fn, BPR=BPR, OPR=st3.Pt / st2.Pt,
        T4=st4.Tt, T41=st41.Tt, EGT=st5.Tt, Ps3=Ps3, N_fan=N_fan, N_L=N_L, N_H=N_H, Nfc=Nfc,
        Nfc_pct=100.0 * Nfc / d.Nfc_des, SM_fan=fan.SM, SM_LPC=lpc.SM, SM_HPC=hpc.SM,
        PR_fan=fan.PR, PR_LPC=lpc.PR, PR_HPC=hpc.PR, PR_HPT=PR_HPT, PR_LPT=PR_LPT,
        eff_fan=fan.eff, eff_LPC=lpc.eff, eff_HPC=hpc.eff, eff_HPT=hpt.eff, eff_LPT=lpt.eff,
        P_fan=fan.power, P_LPC=lpc.power, P_HPC=hpc.power, P_HPT=hpt.power, P_LPT=lpt.power,
        P_LP_ext=P_LP_ext, P_HP_ext=jnp.asarray(inputs.P_HP_ext, float),
        torque_L=torque_L, torque_H=torque_H, W_VBV=vbv_flow.W, W_customer=W_customer,
        Ps_amb=fs.Ps, Rline_fan=Rline_fan, Rline_LPC=Rline_LPC, Rline_HPC=Rline_HPC,
    )
    return flow_residuals, jnp.stack([torque_L, torque_H]), out


def check_gtf_inputs(inputs: GTFInputs, *, fuel_given: bool = True) -> None:
    """Reject operating inputs outside what the model accepts, naming input, value and limit.

    Eager (plain numpy): call it at the API edge, never under jit.
    """
    check_flight_condition(inputs.alt_m, inputs.mach, inputs.dT_isa)

    if fuel_given:
        wf = np.asarray(inputs.Wf, float)
        first_bad("fuel flow Wf", wf, ~np.isfinite(wf), "kg/s is not a finite number")
        first_bad("fuel flow Wf", wf, wf <= 0.0, "kg/s must be > 0")
    finite_in("VBV bleed fraction", inputs.VBV, 0.0, VBV_MAX)
    finite_in("VAFN area ratio", inputs.VAFN, *VAFN_RANGE)
    finite_in("LP extraction P_LP_ext", inputs.P_LP_ext, 0.0, 5.0e6, " W")
    finite_in("HP extraction P_HP_ext", inputs.P_HP_ext, 0.0, 1.0e6, " W")
    finite_in("LP_ext_max_fraction", inputs.LP_ext_max_fraction, 0.0, 1.0)
    for machine in ("fan", "lpc", "hpc", "hpt", "lpt"):
        hm = getattr(inputs.health, machine)
        finite_in(f"{machine} health flow scalar", hm.flow, 0.8, 1.2)
        finite_in(f"{machine} health efficiency scalar", hm.eff, 0.8, 1.05)
