"""Our GTF rebuilt from NASA pyCycle's elements: the independent steady-state truth model
(the role NPSS plays in the paper's Table 1).

Same maps (ours are pyCycle's generic HBTF maps, see maps/data/NOTICE), the same design
inputs (`systems.parameters.GTFDesignInputs`), losses, bleeds, gear and extraction, and
pyCycle's own thermodynamics (CEA, or its tabular fit of it) and its own Newton:

    fc -> inlet -> fan -> splitter -+-> core_duct -> lpc -> vbv -> ic_duct -> hpc -> burner
                                    |     -> hpt -> it_duct -> lpt -> tail_duct -> core_nozz
                                    +-> byp_duct -> byp_nozz
    lp_shaft: lpc, lpt, the fan's torque through the gear (fan speed = N_L / gear ratio,
              gear loss booked on the LP side), generator extraction as HPX
    hp_shaft: hpc, hpt, cabin extraction as HPX

Where pyCycle's elements differ from ours, pyCycle's way is kept (that is the point of an
independent model) and the difference is named in `MODEL_DIFFERENCES`.

Two problems, not one MPCycle: the design problem sizes the engine (map scalars, nozzle
throats); the off-design problem takes those as plain inputs, so an end-of-life engine is
the design's scalars times our health scalars, and a point is set from our solution's
inputs (fuel flow, VBV, VAFN, extraction, flight condition). Elements run without statics
(our components carry totals only; ducts lose a fixed dP/P), so nothing else carries over.

pyCycle works in English units; every value crossing this module's edge is SI.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from turboelectric.errors import ConvergenceError
from turboelectric.maps.library import load_map
from turboelectric.systems.parameters import GTFDesignInputs
from turboelectric.units import FT, RANKINE
from turboelectric.validation.pycycle_gtf_model import HPC_BLEEDS, _make_problem, _require_pycycle, _thermo, use_newton

# the underscore names are for pycycle_tailfan and the CLI, which take them from here
__all__ = [
    "COMPRESSORS",
    "TURBINES",
    "CORE_STATIONS",
    "BYPASS_STATIONS",
    "HPC_BLEEDS",
    "MODEL_DIFFERENCES",
    "use_newton",
    "PycycleDesign",
    "station_properties",
    "design_pycycle",
    "PycycleError",
    "OffDesignPoint",
    "PycycleOffDesign",
    "_check",
    "_require_pycycle",
    "_set_flight",
    "_thermo",
]

COMPRESSORS = ("fan", "lpc", "hpc")
TURBINES = ("hpt", "lpt")
# (pyCycle element, our station) compared; the core path from the splitter to the core
# nozzle, the bypass path from the fan exit to the bypass nozzle.
CORE_STATIONS = (("core_duct", "23"), ("lpc", "24"), ("ic_duct", "25"), ("hpc", "3"), ("burner", "4"),
                 ("it_duct", "45"), ("tail_duct", "7"))
BYPASS_STATIONS = (("fan", "21"), ("splitter2", "13"), ("byp_duct", "17"))

MODEL_DIFFERENCES = (
    ("gas properties", "pyCycle's CEA equilibrium (or its tabular fit) for air and Jet-A products; ours are "
     "NASA 7-coefficient polynomials of frozen air and products by FAR (quantified separately)"),
    ("fuel", "pyCycle burns Jet-A(g) at its CEA heat of formation with complete combustion; ours releases "
     "Wf·LHV·η_b with LHV 43.2 MJ/kg, η_b 0.999"),
    ("map interpolation", "pyCycle's 'slinear' (piecewise linear) between map nodes; ours cubic Hermite "
     "(C1); the nodes are the same numbers"),
    ("turbine cooling", "pyCycle's turbine carries a cooling bleed beside its map flow (map Wp from the "
     "burner-exit flow, bleed work from its own pressure level); ours mixes the nozzle cooling in before "
     "the HPT map (Wp from station 41)"),
)


@dataclass(frozen=True)
class PycycleDesign:
    """What the pyCycle design fixes for off-design [SI]: map scalars per machine (s_Wc,
    s_PR, s_eff, s_Nc or s_Wp, s_PR, s_eff, s_Np), nozzle throat areas [m²], and the
    design point's stations {our station: (W [kg/s], Pt [Pa], Tt [K])}."""

    scalars: dict
    A_core_m2: float
    A_bypass_m2: float
    Wf_kg_s: float
    Fn_N: float
    stations: dict
    thermo: str
    seconds: float
    properties: dict  # {our station: (Tt [K], cp [J/(kg·K)], gamma)} of pyCycle's gas


def _port(elem):
    """The pyCycle flow port of a compared element (the splitter's bypass leg by name)."""
    return "splitter.Fl_O2" if elem == "splitter2" else f"{elem}.Fl_O"


def _stations(prob):
    get = lambda name, units: float(prob.get_val(name, units=units)[0])  # noqa: E731
    out = {}
    for elem, st in CORE_STATIONS + BYPASS_STATIONS + (("inlet", "2"),):
        port = _port(elem)
        W = get(f"{port}:stat:W", "kg/s")
        if elem == "hpc":  # our station 3 is the HPC exit before its bleeds leave
            W += sum(get(f"hpc.{b}:stat:W", "kg/s") for b in HPC_BLEEDS)
        out[st] = (W, get(f"{port}:tot:P", "Pa"), get(f"{port}:tot:T", "K"))
    return out


def station_properties(prob) -> dict:
    """pyCycle's gas at each compared station: {our station: (Tt [K], cp [J/(kg·K)], gamma)},
    to set beside our polynomials at the same temperature and FAR."""
    out = {}
    for elem, st in CORE_STATIONS + BYPASS_STATIONS + (("inlet", "2"),):
        port = _port(elem)
        out[st] = tuple(float(prob.get_val(f"{port}:tot:{k}", units=u)[0])
                        for k, u in (("T", "K"), ("Cp", "J/(kg*K)"), ("gamma", None)))
    return out


def _set_flight(prob, alt_m, mach, dT_isa):
    prob.set_val("fc.alt", alt_m / FT, units="ft")
    # pyCycle's free stream divides by its velocity (its area): static is a crawl
    prob.set_val("fc.MN", max(mach, 1e-5))
    prob.set_val("fc.dTs", dT_isa / RANKINE, units="degR")


def design_pycycle(p: GTFDesignInputs, design_W_kg_s: float, design_BPR: float, thermo: str = "CEA") -> PycycleDesign:
    """Design the pyCycle GTF at our design point: our inlet flow and BPR (which our design
    sizes from the extraction rule), pressure ratios, efficiencies, T4, speeds, extraction."""
    t0 = time.perf_counter()
    prob = _make_problem(True, thermo, p)
    sv = prob.set_val
    _set_flight(prob, p.alt_m, p.mach, p.dT_isa)
    sv("fc.W", design_W_kg_s, units="kg/s")
    sv("splitter.BPR", design_BPR)
    sv("balance.rhs:FAR", p.T4_K, units="K")
    for comp, PR, eff in (("fan", p.FPR, p.eff_fan), ("lpc", p.LPC_PR, p.eff_LPC), ("hpc", p.HPC_PR, p.eff_HPC)):
        m = load_map(comp)
        sv(f"{comp}.PR", PR)
        sv(f"{comp}.eff", eff)
        sv(f"{comp}.map.NcMap", float(m.NcMap_des))
        sv(f"{comp}.map.RlineMap", float(m.RlineMap_des))
        sv(f"{comp}.map.alphaMap", 0.0)
    for turb, eff in (("hpt", p.eff_HPT), ("lpt", p.eff_LPT)):
        m = load_map(turb)
        sv(f"{turb}.eff", eff)
        sv(f"{turb}.map.NpMap", float(m.NcMap_des))
        sv(f"{turb}.map.PRmap", float(m.PRmap_des))
        sv(f"{turb}.map.alphaMap", 1.0)
    sv("LP_Nmech", p.N_L_rpm, units="rpm")
    sv("HP_Nmech", p.N_H_rpm, units="rpm")
    sv("lp_shaft.HPX", p.LP_extraction_W, units="W")
    sv("hp_shaft.HPX", p.HP_extraction_W, units="W")
    sv("balance.FAR", 0.025)
    sv("balance.hpt_PR", 4.0)
    sv("balance.lpt_PR", 8.0)
    sv("core_nozz.PR", 1.6)
    sv("byp_nozz.PR", 1.6)
    prob.run_model()
    _check(prob, "design point")
    scalars = {}
    for comp in COMPRESSORS:
        scalars[comp] = {k: float(prob.get_val(f"{comp}.{k}")[0]) for k in ("s_Wc", "s_PR", "s_eff", "s_Nc")}
    for turb in TURBINES:
        scalars[turb] = {k: float(prob.get_val(f"{turb}.{k}")[0]) for k in ("s_Wp", "s_PR", "s_eff", "s_Np")}
    return PycycleDesign(
        scalars=scalars, properties=station_properties(prob), A_core_m2=float(prob.get_val("core_nozz.Throat:stat:area", units="m**2")[0]),
        A_bypass_m2=float(prob.get_val("byp_nozz.Throat:stat:area", units="m**2")[0]),
        Wf_kg_s=float(prob.get_val("burner.Wfuel", units="kg/s")[0]), Fn_N=float(prob.get_val("perf.Fn", units="N")[0]),
        stations=_stations(prob), thermo=thermo, seconds=time.perf_counter() - t0)


class PycycleError(ConvergenceError):
    """pyCycle did not converge at a point; the message names it."""


def _check(prob, where, targets=(), finite=("perf.Fn", "burner.Wfuel")):
    """Refuse a point pyCycle did not solve: a Newton that ran out of iterations, a
    non-finite result, or a balance whose two sides still differ (OpenMDAO's Newton may
    stop on a stalled line search without saying so)."""
    solver = prob.model.nonlinear_solver
    iters = solver._iter_count
    if iters >= solver.options["maxiter"]:
        raise PycycleError(f"pyCycle did not converge at the {where} in {iters} Newton iterations")
    for name in finite:
        if not np.all(np.isfinite(prob.get_val(name))):
            raise PycycleError(f"pyCycle returned a non-finite {name} at the {where}")
    for lhs, rhs, scale in targets:
        a, b = float(prob.get_val(lhs)[0]), float(prob.get_val(rhs)[0]) if isinstance(rhs, str) else rhs
        if not abs(a - b) <= 1e-6 * scale:
            raise PycycleError(f"pyCycle did not converge at the {where}: {lhs} = {a:.6g} against {b:.6g}")


@dataclass(frozen=True)
class OffDesignPoint:
    """Inputs of one comparison point, from our solution [SI]: flight condition, fuel flow,
    VBV, VAFN, LP and HP extraction, health scalars {machine: (flow, eff)}."""

    alt_m: float
    mach: float
    dT_isa: float
    Wf_kg_s: float
    VBV: float
    VAFN: float
    P_LP_ext_W: float
    P_HP_ext_W: float
    health: dict
    guess: dict  # our solution's W [kg/s], BPR, N_L, N_H [rpm], FAR: pyCycle's start


class PycycleOffDesign:
    """An off-design pyCycle GTF on a design's scalars; `run(point)` solves one point and
    returns its stations {our station: (W, Pt, Tt)} and totals. Points solved in a row
    start from our solution's values for the balances."""

    def __init__(self, p: GTFDesignInputs, design: PycycleDesign):
        self.p = p
        self.design = design
        self.prob = _make_problem(False, design.thermo, p)
        self.prob.set_val("balance.rhs:W", design.A_core_m2, units="m**2")
        self.prob.final_setup()
        self._temperature_states = self._find_temperature_states()

    def _start_from(self, g):
        """pyCycle's Newton starts from our solution: the balances, every map coordinate
        and every thermo state's temperature (far from it, pyCycle's Newton wanders off
        the maps or into negative CEA species)."""
        prob, d = self.prob, self.design
        sv = prob.set_val
        sv("balance.W", g["W"], units="kg/s")
        sv("balance.BPR", g["BPR"])
        sv("balance.FAR", g["FAR"])
        sv("balance.LP_Nmech", g["N_L_rpm"], units="rpm")
        sv("balance.HP_Nmech", g["N_H_rpm"], units="rpm")
        Tt, Pt = g["Tt_K"], g["Pt_Pa"]
        N = {"fan": g["N_L_rpm"] / self.p.N_L_rpm * self.p.N_fan_rpm, "lpc": g["N_L_rpm"], "hpc": g["N_H_rpm"],
             "hpt": g["N_H_rpm"], "lpt": g["N_L_rpm"]}
        inlet_of = {"fan": "2", "lpc": "23", "hpc": "25", "hpt": "4", "lpt": "45"}
        for c in COMPRESSORS:
            nc = N[c] / np.sqrt(Tt[inlet_of[c]] / RANKINE / 518.67) / d.scalars[c]["s_Nc"]
            sv(f"{c}.map.RlineMap", g["Rline"][c])
            sv(f"{c}.map.NcMap", nc)
            sv(f"{c}.map.SMW_bal.NcMap", nc)
        for t in TURBINES:
            sv(f"{t}.map.PRmap", (g["PR"][t] - 1.0) / d.scalars[t]["s_PR"] + 1.0)
            sv(f"{t}.map.NpMap", N[t] / np.sqrt(Tt[inlet_of[t]] / RANKINE) / d.scalars[t]["s_Np"])
        sv("core_nozz.PR", max(Pt["7"] / g["Ps_amb_Pa"], 1.0001))
        sv("byp_nozz.PR", max(Pt["17"] / g["Ps_amb_Pa"], 1.0001))
        sv("fc.balance.Tt", g["Tt0_K"], units="K")
        sv("fc.balance.Pt", g["Pt0_Pa"], units="Pa")
        for name, station in self._temperature_states:
            sv(name, Tt[station] if station else g["Ts0_K"], units="K")

    def _find_temperature_states(self):
        exit_of = {"inlet": "2", "fan": "21", "core_duct": "23", "lpc": "24", "vbv": "24", "ic_duct": "25",
                   "hpc": "3", "burner": "4", "hpt": "45", "it_duct": "45", "lpt": "7", "tail_duct": "7",
                   "core_nozz": "7", "byp_duct": "17", "byp_nozz": "17", "fc": None}
        states = []
        for _, meta in self.prob.model.list_outputs(implicit=True, explicit=False, out_stream=None, prom_name=True):
            name = meta["prom_name"]
            elem = name.split(".")[0]
            if name.endswith(".T") and elem in exit_of and "chem_eq" not in name:
                states.append((name, exit_of[elem]))
        return states

    def run(self, pt: OffDesignPoint) -> dict:
        prob, d = self.prob, self.design
        sv = prob.set_val
        t0 = time.perf_counter()
        _set_flight(prob, pt.alt_m, pt.mach, pt.dT_isa)
        for machine, s in d.scalars.items():
            flow, eff = pt.health.get(machine, (1.0, 1.0))
            for k, v in s.items():
                scale = flow if k in ("s_Wc", "s_Wp") else (eff if k == "s_eff" else 1.0)
                sv(f"{machine}.{k}", v * scale)
        sv("balance.rhs:BPR", d.A_bypass_m2 * pt.VAFN, units="m**2")
        sv("balance.rhs:FAR", pt.Wf_kg_s, units="kg/s")
        sv("vbv.vbv:frac_W", pt.VBV)
        sv("lp_shaft.HPX", pt.P_LP_ext_W, units="W")
        sv("hp_shaft.HPX", pt.P_HP_ext_W, units="W")
        self._start_from(pt.guess)
        prob.run_model()
        _check(prob, f"point alt {pt.alt_m:.0f} m, Mach {pt.mach:.3f}",
               (("core_nozz.Throat:stat:area", "balance.rhs:W", float(prob.get_val("balance.rhs:W")[0])),
                ("byp_nozz.Throat:stat:area", "balance.rhs:BPR", float(prob.get_val("balance.rhs:BPR")[0])),
                ("burner.Wfuel", "balance.rhs:FAR", float(prob.get_val("balance.rhs:FAR")[0])),
                ("lp_shaft.pwr_net", 0.0, abs(float(prob.get_val("lp_shaft.pwr_in")[0]))),
                ("hp_shaft.pwr_net", 0.0, abs(float(prob.get_val("hp_shaft.pwr_in")[0])))))
        return {"stations": _stations(prob), "Fn_N": float(prob.get_val("perf.Fn", units="N")[0]),
                "seconds": time.perf_counter() - t0,
                "N_L_rpm": float(prob.get_val("LP_Nmech", units="rpm")[0]),
                "N_H_rpm": float(prob.get_val("HP_Nmech", units="rpm")[0])}
