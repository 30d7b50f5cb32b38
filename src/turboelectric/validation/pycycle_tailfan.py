"""The tail fan rebuilt from pyCycle's elements (paper Table A.1): inlet, fan, exit duct,
convergent nozzle, designed at our design point and run off-design on our solution's
shaft speed, nozzle area and inlet recovery.

pyCycle has no boundary-layer-ingesting inlet: its inlet is handed the fan-face recovery
our BLI model gives at the point (the paper's method, inputs set equal), so the comparison
is of fan, duct and nozzle. Units SI at the edges, as in `pycycle_gtf`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from turboelectric.report.summary import Record
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.envelope import flight_conditions
from turboelectric.systems.tailfan import TailFanInputs
from turboelectric.systems.tailfan_design import design_tailfan
from turboelectric.systems.tailfan_parameters import TailFanDesignInputs
from turboelectric.units import FT, RAD_S_TO_RPM
from turboelectric.validation.pycycle_gtf import _check, _require_pycycle, _set_flight, _thermo, use_newton

# (pyCycle element, our station)
TAILFAN_STATIONS = (("inlet", "2"), ("fan", "13"), ("duct", "18"))


def _tailfan_cycle_class():
    om, pyc = _require_pycycle()

    class TailFanCycle(pyc.Cycle):
        def setup(self):
            design = self.options["design"]
            add = self.add_subsystem
            add("fc", pyc.FlightConditions())
            add("inlet", pyc.Inlet(statics=False))
            add("fan", pyc.Compressor(map_data=pyc.FanMap, map_extrap=True, statics=False), promotes_inputs=["Nmech"])
            add("duct", pyc.Duct(statics=False))
            add("nozz", pyc.Nozzle(nozzType="CV", lossCoef="Cv"))
            add("shaft", pyc.Shaft(num_ports=1), promotes_inputs=["Nmech"])
            self.pyc_connect_flow("fc.Fl_O", "inlet.Fl_I")
            for a, b in (("inlet", "fan"), ("fan", "duct"), ("duct", "nozz")):
                self.pyc_connect_flow(f"{a}.Fl_O", f"{b}.Fl_I", connect_stat=False)
            self.connect("fc.Fl_O:stat:P", "nozz.Ps_exhaust")
            self.connect("fan.trq", "shaft.trq_0")
            if not design:
                bal = add("balance", om.BalanceComp())
                bal.add_balance("W", val=300.0, units="lbm/s", lower=1.0, upper=5000.0, eq_units="inch**2")
                self.connect("balance.W", "fc.W")
                self.connect("nozz.Throat:stat:area", "balance.lhs:W")
            use_newton(om, self, atol=1e-9, maxiter=50)
            super().setup()

    return TailFanCycle


def _problem(design: bool, thermo: str, dPqP, Cv):
    om, pyc = _require_pycycle()
    data, _ = _thermo(pyc, thermo)
    prob = om.Problem(reports=False)
    prob.model = _tailfan_cycle_class()(design=design, thermo_method=thermo, thermo_data=data)
    prob.setup(check=False)
    prob.set_solver_print(level=-1)
    prob.set_val("duct.dPqP", dPqP)
    prob.set_val("nozz.Cv", Cv)
    return prob


def _stations(prob):
    return {st: (float(prob.get_val(f"{e}.Fl_O:stat:W", units="kg/s")[0]),
                 float(prob.get_val(f"{e}.Fl_O:tot:P", units="Pa")[0]),
                 float(prob.get_val(f"{e}.Fl_O:tot:T", units="K")[0])) for e, st in TAILFAN_STATIONS}


def tailfan_design_record(d) -> dict:
    """The numbers of our designed tail fan `d` (a TailFanDesign) that pyCycle's tail fan is
    designed on in `compare_tailfan`: flow, speed, fan-face state, design R-line, map
    scalars (which carry the design pressure ratio and efficiency), duct and nozzle."""
    f = lambda v: float(np.asarray(v))  # noqa: E731
    rec = {k: f(getattr(d, k)) for k in ("W_des", "N_des", "Wc2_des", "Tt2_des", "Pt2_des", "Rline_des",
                                           "dPqP_duct", "Cv", "k_BLI")}
    rec.update({k: f(getattr(d.fan_s, k)) for k in ("s_Wc", "s_PR", "s_eff", "s_Nc")})
    return rec


@dataclass(frozen=True)
class TailfanComparison(Record):
    """Our tail fan against pyCycle's (`compare_tailfan`): each point compared (`points`:
    per point its condition, station differences [%], what pyCycle was handed and gave),
    those pyCycle did not solve, the means over stations 2, 13, 18 [%], the design pyCycle's
    fan was made on, and what each point cost."""

    thermo: str
    points: list[dict]
    failed_points: list[dict]
    W_pct: float
    Pt_pct: float
    Tt_pct: float
    design_s: float
    design: dict[str, float]
    seconds_per_point: float | None
    alt_ft_range: tuple[float, float]


def compare_tailfan(n_speeds: int = 4, thermo: str = "CEA", progress=None, p=None) -> TailfanComparison:
    """Our tail fan against pyCycle's at every envelope flight condition and n_speeds
    corrected speeds (100 % down to 70 %), nozzle at its design area: per point the %
    differences of W, Pt, Tt at stations 2, 13, 18, and their mean absolute values
    (Table A.1's layout: W_pct, Pt_pct, Tt_pct). Each point also keeps what pyCycle was
    handed (inlet recovery, shaft speed) and its stations, for the cache (`validation.cache`)."""
    say = progress or (lambda s: None)
    p = TailFanDesignInputs() if p is None else p  # the design inputs: a system file's, or the embedded
    d = design_tailfan(p)
    rpm = RAD_S_TO_RPM
    # design: our flow, FPR, efficiency, speed and fan-face recovery at the design point
    des = solve_tailfan(d, TailFanInputs(alt_m=jnp.asarray(p.alt_m), mach=jnp.asarray(p.mach)), N=float(d.N_des))
    t0 = time.perf_counter()
    prob = _problem(True, thermo, p.dPqP_duct, p.Cv)
    _set_flight(prob, p.alt_m, p.mach, p.dT_isa)
    m = d.fan_map
    for k, v in (("fc.W", (float(d.W_des), "kg/s")), ("inlet.ram_recovery", (float(des.outputs.recovery), None)),
                 ("fan.PR", (p.FPR, None)), ("fan.eff", (p.eff_fan, None)), ("Nmech", (float(d.N_des) * rpm, "rpm")),
                 ("fan.map.NcMap", (float(m.NcMap_des), None)), ("fan.map.RlineMap", (float(m.RlineMap_des), None)),
                 ("fan.map.alphaMap", (0.0, None)), ("nozz.PR", (1.5, None))):
        prob.set_val(k, v[0], units=v[1])
    prob.run_model()
    _check(prob, "tail-fan design point", finite=("nozz.Fg",))
    scalars = {k: float(prob.get_val(f"fan.{k}")[0]) for k in ("s_Wc", "s_PR", "s_eff", "s_Nc")}
    area = float(prob.get_val("nozz.Throat:stat:area", units="m**2")[0])
    design_s = time.perf_counter() - t0

    alt, mach = flight_conditions()
    speeds = np.linspace(100.0, 70.0, n_speeds)
    A, M, S = np.repeat(alt, n_speeds), np.repeat(mach, n_speeds), np.tile(speeds, alt.size)
    ours = solve_tailfan(d, TailFanInputs(alt_m=jnp.asarray(A), mach=jnp.asarray(M)), Nc_pct=jnp.asarray(S))
    od = _problem(False, thermo, p.dPqP_duct, p.Cv)
    od.set_val("balance.rhs:W", area, units="m**2")
    for k, v in scalars.items():
        od.set_val(f"fan.{k}", v)
    rows, failed, seconds = [], [], []
    o = ours.outputs
    for i in range(A.size):
        say(f"pyCycle tail fan {i + 1}/{A.size}: alt {A[i]:.0f} m, Mach {M[i]:.2f}, Nc {S[i]:.0f} %")
        g = lambda v: float(np.asarray(v)[i])  # noqa: E731
        _set_flight(od, A[i], M[i], 0.0)
        od.set_val("inlet.ram_recovery", g(o.recovery))
        od.set_val("Nmech", g(o.N) * rpm, units="rpm")
        od.set_val("balance.W", g(o.W), units="kg/s")
        od.set_val("fan.map.RlineMap", g(o.Rline_fan))
        od.set_val("nozz.PR", max(g(o.stations["18"].Pt) / g(o.Ps_amb), 1.0001))
        t = time.perf_counter()
        od.run_model()
        try:
            _check(od, f"tail-fan point alt {A[i]:.0f} m, Mach {M[i]:.2f}",
                   (("nozz.Throat:stat:area", "balance.rhs:W", float(od.get_val("balance.rhs:W")[0])),),
                   finite=("nozz.Fg",))
        except RuntimeError as err:
            failed.append({"alt_m": float(A[i]), "mach": float(M[i]), "Nc_pct": float(S[i]), "reason": str(err)})
            continue
        seconds.append(time.perf_counter() - t)
        truth = _stations(od)
        diff = {st: {q: 100.0 * (g(getattr(o.stations[st], q)) / truth[st][j] - 1.0)
                     for j, q in enumerate(("W", "Pt", "Tt"))} for _, st in TAILFAN_STATIONS}
        rows.append({"alt_m": float(A[i]), "mach": float(M[i]), "Nc_pct": float(S[i]), "stations": diff,
                     "handed": {"recovery": g(o.recovery), "N_rad_s": g(o.N)},
                     "pycycle": {"stations": truth}})
    mean = {f"{q}_pct": float(np.mean([abs(r["stations"][st][q]) for r in rows for _, st in TAILFAN_STATIONS]))
            for q in ("W", "Pt", "Tt")}
    # what pyCycle's tail fan was designed on: a change here changes pyCycle's engine
    # without moving any point's handed inputs, so the cache records it (validation.table1)
    design_inputs = tailfan_design_record(d)
    return TailfanComparison(thermo=thermo, points=rows, failed_points=failed, **mean, design_s=design_s,
                             design=design_inputs, seconds_per_point=float(np.mean(seconds)) if seconds else None,
                             alt_ft_range=(0.0, float(A.max() / FT)))
