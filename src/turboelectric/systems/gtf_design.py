"""Design point of the GTF: size the engine and derive everything off-design keeps fixed.

Design inputs (GTFDesignInputs): flight condition, FPR, LPC PR, HPC PR, T4, BPR, spool
speeds, efficiencies, losses, bleeds, extraction.
Design outputs, fixed from then on: inlet flow (from the extraction rule), map scalars
(s_Nc, s_Wc, s_PR, s_eff) of all five maps, nozzle throat areas, HPC exit area, and the
design values that scale the off-design unknowns and residuals.

The design cycle is solved in closed form along the flow path: compressors from PR and
efficiency, the burner from T4, turbines from the power their spool needs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import partial

import jax
import jax.numpy as jnp

from turboelectric.components import area_at_mach, burner, convergent_nozzle, duct, mix, ram_inlet, split
from turboelectric.errors import ConvergenceError
from turboelectric.gas import thermo
from turboelectric.gas.atmosphere import flight_totals
from turboelectric.gas.station import FlowStation, T_STD
from turboelectric.maps.library import load_map
from turboelectric.maps.scaling import compressor_scalars, turbine_scalars
from turboelectric.maps.types import CompressorMap, TurbineMap
from turboelectric.systems.gtf import GTFDesign, GTFInputs
from turboelectric.systems.parameters import GTFDesignInputs
from turboelectric.systems.spec import recorded_inputs
from turboelectric.units import RPM


def _compress(flow: FlowStation, PR, eff):
    T_ideal = thermo.T_isentropic(flow.Tt, flow.FAR, PR)
    ht = flow.ht + (thermo.h(T_ideal, flow.FAR) - flow.ht) / eff
    return FlowStation.from_WhP(flow.W, ht, flow.Pt * PR, flow.FAR), flow.W * (ht - flow.ht)


def _expand_for_power(flow: FlowStation, power, eff):
    """Turbine exit and PR for a required shaft power [W] at adiabatic efficiency eff."""
    ht = flow.ht - power / flow.W
    h_ideal = flow.ht - (flow.ht - ht) / eff
    T_ideal = thermo.T_from_h(h_ideal, flow.FAR)
    PR = jnp.exp((thermo.s0(flow.Tt, flow.FAR) - thermo.s0(T_ideal, flow.FAR)) / thermo.R(flow.FAR))
    return FlowStation.from_WhP(flow.W, ht, flow.Pt / PR, flow.FAR), PR


def _fuel_for_T4(flow: FlowStation, T4, LHV, eta):
    # W31·h31 + Wf·eta·LHV = (W31 + Wf)·h(T4, FAR4): h4 depends weakly on FAR, so a
    # fixed-point iteration on Wf converges in a few passes.
    Wf = jnp.asarray(0.0)
    for _ in range(30):
        FAR4 = (flow.W - flow.W_air + Wf) / flow.W_air
        h4 = thermo.h(T4, FAR4)
        Wf = flow.W * (h4 - flow.ht) / (eta * LHV - h4)
    return Wf


def _fan_and_lpc(p: GTFDesignInputs, W, BPR, fs):
    st2, F_ram = ram_inlet(W, fs.Tt, fs.Pt, fs.V, p.ram_recovery)
    st21, P_fan = _compress(st2, p.FPR, p.eff_fan)
    st23, st13 = split(st21, BPR)
    st23 = duct(st23, p.dPqP_core_duct)
    st24, P_LPC = _compress(st23, p.LPC_PR, p.eff_LPC)
    return st2, st13, st23, st24, P_fan, P_LPC


def _flow_for_extraction(p: GTFDesignInputs, BPR, fs):
    # LP loads scale with W; the LPT power is loads + extraction, and the extraction is the
    # design fraction r of it: P_ext = r·(W·q + P_ext)  →  W = P_ext·(1/r − 1)/q.
    *_, P_fan1, P_LPC1 = _fan_and_lpc(p, 1.0, BPR, fs)
    return p.LP_extraction_W * (1.0 / p.LP_extraction_ratio - 1.0) / (P_fan1 / p.gear_eff + P_LPC1)


@partial(jax.jit, static_argnums=0)
def _design_cycle(p: GTFDesignInputs, W, BPR):
    """The closed-form design cycle at inlet flow W [kg/s] and bypass ratio BPR [-]."""
    fs = flight_totals(p.alt_m, p.mach, p.dT_isa)
    st2, st13, st23, st24, P_fan, P_LPC = _fan_and_lpc(p, W, BPR, fs)
    st25 = duct(st24, p.dPqP_LPC_HPC)
    st3, P_HPC = _compress(st25, p.HPC_PR, p.eff_HPC)
    W3 = st3.W
    cool_in = st3.with_W(W3 * p.cool_HPT_inlet)
    cool_out = st3.with_W(W3 * p.cool_HPT_exit)
    bleed_lpt = st3.with_W(W3 * p.bleed_LPT_exit)
    st31 = st3.with_W(W3 * (1.0 - p.cool_HPT_inlet - p.cool_HPT_exit - p.bleed_LPT_exit - p.customer_bleed))
    Wf = _fuel_for_T4(st31, p.T4_K, p.LHV_J_kg, p.burner_eff)
    st4 = burner(st31, Wf, p.LHV_J_kg, p.burner_eff, p.dPqP_burner)
    st41 = mix(st4, cool_in)
    P_HPT = P_HPC + p.HP_extraction_W
    st44, PR_HPT = _expand_for_power(st41, P_HPT, p.eff_HPT)
    st45 = duct(mix(st44, cool_out), p.dPqP_HPT_LPT)
    P_LPT = P_fan / p.gear_eff + P_LPC + p.LP_extraction_W
    st5, PR_LPT = _expand_for_power(st45, P_LPT, p.eff_LPT)
    st7 = duct(mix(st5, bleed_lpt), p.dPqP_LPT_exit)
    st17 = duct(st13, p.dPqP_bypass)
    # Nozzle capacity is proportional to throat area at fixed upstream state.
    A_core = st7.W / convergent_nozzle(st7, 1.0, fs.Ps, p.Cv_core).W_capacity
    A_bypass = st17.W / convergent_nozzle(st17, 1.0, fs.Ps, p.Cv_bypass).W_capacity
    return dict(st2=st2, st23=st23, st25=st25, st3=st3, st41=st41, st45=st45, st7=st7, st17=st17,
                Wf=Wf, PR_HPT=PR_HPT, PR_LPT=PR_LPT, P_LPT=P_LPT, P_HPT=P_HPT, A_core=A_core,
                A_bypass=A_bypass)


def design_BPR(p: GTFDesignInputs) -> float:
    """Bypass ratio of the design.

    Without LP extraction it is the input BPR. With it, the [N3] bypass ratio cannot hold:
    a 33 % extraction at BPR 23.7 would ask the LPT for half again its power from the same
    core stream (LPT PR above 100, EGT near 400 K). The fan is made smaller instead: BPR is
    solved so that the LPT keeps the pressure ratio it has in the same cycle without
    extraction, i.e. the core stream leaves the LPT as in the [N3] engine.
    """
    if p.LP_extraction_W <= 0.0:
        return p.BPR
    reference = dataclasses.replace(p, LP_extraction_W=0.0)
    target = float(_design_cycle(reference, p.W_if_no_extraction_kg_s, p.BPR)["PR_LPT"])
    fs = flight_totals(p.alt_m, p.mach, p.dT_isa)

    def lpt_pr_error(bpr):
        return float(_design_cycle(p, _flow_for_extraction(p, bpr, fs), bpr)["PR_LPT"]) / target - 1.0

    b0, b1 = 0.6 * p.BPR, 0.5 * p.BPR
    e0, e1 = lpt_pr_error(b0), lpt_pr_error(b1)
    start = f"{e0:.3g} at BPR {b0:.4g} and {e1:.3g} at BPR {b1:.4g}"
    for _ in range(30):  # secant: PR_LPT is smooth and monotone in BPR
        if abs(e1) < 1e-13:
            break
        if not (math.isfinite(e0) and math.isfinite(e1) and b1 > 0.0) or e1 == e0:
            # a cycle whose core cannot drive its fan and extraction (a T4 far too low, say):
            # no bypass ratio keeps the LPT's pressure ratio
            raise ConvergenceError(
                f"design bypass ratio cannot be solved: the LPT pressure ratio's relative error is {start} "
                f"(T4_K {p.T4_K:g} K, LP_extraction_W {p.LP_extraction_W:g} W: a core that cannot drive its fan "
                "and extraction)")
        b0, b1, e0 = b1, b1 - e1 * (b1 - b0) / (e1 - e0), e1
        e1 = lpt_pr_error(b1)
    if not abs(e1) < 1e-10:
        raise ConvergenceError(f"design bypass ratio did not converge: LPT PR error {e1:.2e} at BPR {b1:.4f}")
    return float(b1)


@dataclass(frozen=True)
class GTFMaps:
    """The five maps a GTF is designed on (default the shipped ones, `maps.library`)."""

    fan: CompressorMap = field(default_factory=lambda: load_map("fan"))
    lpc: CompressorMap = field(default_factory=lambda: load_map("lpc"))
    hpc: CompressorMap = field(default_factory=lambda: load_map("hpc"))
    hpt: TurbineMap = field(default_factory=lambda: load_map("hpt"))
    lpt: TurbineMap = field(default_factory=lambda: load_map("lpt"))


def design_gtf(p: GTFDesignInputs = GTFDesignInputs(), maps: GTFMaps | None = None) -> GTFDesign:
    """Size and design one GTF on `maps` (default the shipped ones); see the module
    docstring for what is fixed here."""
    maps = GTFMaps() if maps is None else maps
    fan_map, lpc_map, hpc_map, hpt_map, lpt_map = maps.fan, maps.lpc, maps.hpc, maps.hpt, maps.lpt
    fs = flight_totals(jnp.asarray(p.alt_m), jnp.asarray(p.mach), jnp.asarray(p.dT_isa))
    gear_ratio = p.N_L_rpm / p.N_fan_rpm
    N_fan, N_L, N_H = p.N_fan_rpm * RPM, p.N_L_rpm * RPM, p.N_H_rpm * RPM
    BPR = design_BPR(p)
    W = _flow_for_extraction(p, BPR, fs) if p.LP_extraction_W > 0.0 else p.W_if_no_extraction_kg_s
    c = _design_cycle(p, W, BPR)
    st2, st23, st25, st3, st41, st45, st7, st17 = (c[k] for k in ("st2", "st23", "st25", "st3", "st41",
                                                                  "st45", "st7", "st17"))
    PR_HPT, PR_LPT, Wf, P_LPT, P_HPT = c["PR_HPT"], c["PR_LPT"], c["Wf"], c["P_LPT"], c["P_HPT"]
    A_core, A_bypass = c["A_core"], c["A_bypass"]

    def corrected_speed(N, flow):
        return N / jnp.sqrt(flow.Tt / T_STD)

    fan_s = compressor_scalars(fan_map, corrected_speed(N_fan, st2), st2.Wc(), p.FPR, p.eff_fan)
    lpc_s = compressor_scalars(lpc_map, corrected_speed(N_L, st23), st23.Wc(), p.LPC_PR, p.eff_LPC)
    hpc_s = compressor_scalars(hpc_map, corrected_speed(N_H, st25), st25.Wc(), p.HPC_PR, p.eff_HPC)
    hpt_s = turbine_scalars(hpt_map, corrected_speed(N_H, st41), st41.Wc(), PR_HPT, p.eff_HPT)
    lpt_s = turbine_scalars(lpt_map, corrected_speed(N_L, st45), st45.Wc(), PR_LPT, p.eff_LPT)

    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    return GTFDesign(
        fan_map=fan_map, lpc_map=lpc_map, hpc_map=hpc_map, hpt_map=hpt_map, lpt_map=lpt_map,
        fan_s=fan_s, lpc_s=lpc_s, hpc_s=hpc_s, hpt_s=hpt_s, lpt_s=lpt_s,
        A_core=f(A_core), A_bypass=f(A_bypass), A3=f(area_at_mach(st3, p.mach_HPC_exit)),
        ram_recovery=f(p.ram_recovery), dPqP_core_duct=f(p.dPqP_core_duct),
        dPqP_LPC_HPC=f(p.dPqP_LPC_HPC), dPqP_burner=f(p.dPqP_burner), dPqP_HPT_LPT=f(p.dPqP_HPT_LPT),
        dPqP_LPT_exit=f(p.dPqP_LPT_exit), dPqP_bypass=f(p.dPqP_bypass), Cv_core=f(p.Cv_core),
        Cv_bypass=f(p.Cv_bypass), LHV=f(p.LHV_J_kg), burner_eff=f(p.burner_eff),
        cool_HPT_inlet=f(p.cool_HPT_inlet), cool_HPT_exit=f(p.cool_HPT_exit),
        bleed_LPT_exit=f(p.bleed_LPT_exit), customer_bleed=f(p.customer_bleed),
        gear_ratio=f(gear_ratio), gear_eff=f(p.gear_eff),
        Wc2_des=f(st2.Wc()), BPR_des=f(BPR),
        Rline_des=jnp.array([fan_map.RlineMap_des, lpc_map.RlineMap_des, hpc_map.RlineMap_des], float),
        PR_HPT_des=f(PR_HPT), PR_LPT_des=f(PR_LPT), N_L_des=f(N_L), N_H_des=f(N_H),
        Tt2_des=f(st2.Tt), Pt2_des=f(st2.Pt), Wf_des=f(Wf), Nfc_des=f(corrected_speed(N_fan, st2)),
        Wc_LPC_des=f(st23.Wc()), Wc_HPC_des=f(st25.Wc()), Wp_HPT_des=f(st41.Wc()),
        Wp_LPT_des=f(st45.Wc()), W_core_nozzle_des=f(st7.W), W_bypass_nozzle_des=f(st17.W),
        torque_L_des=f(P_LPT / N_L), torque_H_des=f(P_HPT / N_H), inputs=recorded_inputs(p),
    )


def design_inputs_as_operating_point(p: GTFDesignInputs, design: GTFDesign) -> GTFInputs:
    """The off-design inputs that put the designed engine back on its design point."""
    return GTFInputs(alt_m=jnp.asarray(p.alt_m), mach=jnp.asarray(p.mach), dT_isa=jnp.asarray(p.dT_isa),
                     Wf=design.Wf_des, VBV=jnp.asarray(0.0), VAFN=jnp.asarray(1.0),
                     P_LP_ext=jnp.asarray(p.LP_extraction_W), P_HP_ext=jnp.asarray(p.HP_extraction_W))


def design_guess(design: GTFDesign) -> jax.Array:
    """Scaled steady-state unknowns at the design point (7 flow independents, N_L, N_H)."""
    one = jnp.ones(())
    return jnp.stack([one, one, design.Rline_des[0], design.Rline_des[1], design.Rline_des[2],
                      one, one, one, one])
