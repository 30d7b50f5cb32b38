"""The GTF as a pyCycle model: pyCycle and OpenMDAO at hand (the optional extra), the
thermo choice, the cycle's Newton, and the cycle itself (elements, flow connections,
shafts, gear, balances), set up as a problem on our design inputs' losses and bleeds.

What the model is and where it differs from ours is told in `pycycle_gtf`, which designs
it and runs it at our points.
"""

from __future__ import annotations

import os
import tempfile

from turboelectric.errors import InputError
from turboelectric.systems.parameters import GTFDesignInputs

__all__ = ["HPC_BLEEDS", "use_newton", "_gtf_cycle_class", "_make_problem", "_require_pycycle", "_thermo"]

HPC_BLEEDS = ("cool_hpt_in", "cool_hpt_out", "bleed_lpt")


def _require_pycycle():
    # OpenMDAO writes each problem's reports and coloring files under the working folder
    # (a <name>_out per problem): send them to a temporary one instead of the user's tree.

    os.environ.setdefault("OPENMDAO_WORKDIR", os.path.join(tempfile.gettempdir(), "turboelectric-openmdao"))
    os.makedirs(os.environ["OPENMDAO_WORKDIR"], exist_ok=True)
    try:
        import openmdao.api as om  # noqa: PLC0415 (the optional [validate] extra)
        import pycycle.api as pyc  # noqa: PLC0415
    except ImportError as e:  # the extra is optional
        raise ImportError("the pyCycle validation needs the optional extra: pip install 'turboelectric[validate]' "
                          f"({e})") from e
    return om, pyc


def _thermo(pyc, method):
    if method == "CEA":
        return pyc.species_data.janaf, "Jet-A(g)"
    if method == "TABULAR":
        return pyc.AIR_JETA_TAB_SPEC, "FAR"
    raise InputError(f"pyCycle thermo {method!r} is not one of 'CEA', 'TABULAR'")


def use_newton(om, cycle, *, atol, maxiter):
    """The cycle's solver: Newton on its balances with the elements' own states (thermo,
    map coordinates) sub-solved, bounds enforced on the line search, and no exception on
    failure: `_check` judges the result and names the point."""
    newton = cycle.nonlinear_solver = om.NewtonSolver()
    for k, v in (("atol", atol), ("rtol", 1e-12), ("iprint", -1), ("maxiter", maxiter), ("solve_subsystems", True),
                 ("max_sub_solves", 20), ("reraise_child_analysiserror", False), ("err_on_non_converge", False)):
        newton.options[k] = v
    newton.linesearch = om.BoundsEnforceLS()
    newton.linesearch.options["bound_enforcement"] = "scalar"
    newton.linesearch.options["iprint"] = -1
    cycle.linear_solver = om.DirectSolver()


def _gtf_cycle_class():
    om, pyc = _require_pycycle()

    class GTFCycle(pyc.Cycle):
        """One operating point of our GTF in pyCycle (design or off-design)."""

        def initialize(self):
            self.options.declare("gear_ratio", default=3.1, desc="N_L / N_fan")
            self.options.declare("gear_eff", default=0.99)
            super().initialize()

        def setup(self):
            design = self.options["design"]
            _, fuel = _thermo(pyc, self.options["thermo_method"])
            add = self.add_subsystem
            # no element computes statics (see the notes of pycycle_gtf): totals and flow only
            flow = lambda a, b, **kw: self.pyc_connect_flow(a, b, connect_stat=False)  # noqa: E731
            maps = {"fan": pyc.FanMap, "lpc": pyc.LPCMap, "hpc": pyc.HPCMap, "hpt": pyc.HPTMap, "lpt": pyc.LPTMap}
            speed = {"fan": "Fan_Nmech", "lpc": "LP_Nmech", "hpc": "HP_Nmech", "hpt": "HP_Nmech", "lpt": "LP_Nmech"}

            add("fc", pyc.FlightConditions())
            add("inlet", pyc.Inlet(statics=False))
            add("fan", pyc.Compressor(map_data=maps["fan"], map_extrap=True, statics=False),
                promotes_inputs=[("Nmech", speed["fan"])])
            add("splitter", pyc.Splitter(statics=False))
            add("core_duct", pyc.Duct(statics=False))
            add("lpc", pyc.Compressor(map_data=maps["lpc"], map_extrap=True, statics=False),
                promotes_inputs=[("Nmech", speed["lpc"])])
            add("vbv", pyc.BleedOut(bleed_names=["vbv"], statics=False))
            add("ic_duct", pyc.Duct(statics=False))
            add("hpc", pyc.Compressor(map_data=maps["hpc"], map_extrap=True, statics=False,
                                      bleed_names=list(HPC_BLEEDS)), promotes_inputs=[("Nmech", speed["hpc"])])
            add("burner", pyc.Combustor(fuel_type=fuel, statics=False))
            add("hpt", pyc.Turbine(map_data=maps["hpt"], map_extrap=True, statics=False,
                                   bleed_names=["cool_hpt_in", "cool_hpt_out"]), promotes_inputs=[("Nmech", speed["hpt"])])
            add("it_duct", pyc.Duct(statics=False))
            add("lpt", pyc.Turbine(map_data=maps["lpt"], map_extrap=True, statics=False, bleed_names=["bleed_lpt"]),
                promotes_inputs=[("Nmech", speed["lpt"])])
            add("tail_duct", pyc.Duct(statics=False))
            add("core_nozz", pyc.Nozzle(nozzType="CV", lossCoef="Cv"))
            add("byp_duct", pyc.Duct(statics=False))
            add("byp_nozz", pyc.Nozzle(nozzType="CV", lossCoef="Cv"))
            # The gear: fan speed from the LP speed, and the fan's torque seen on the LP
            # shaft (power over the LP speed, the gear loss added on the LP side, as ours).
            add("gear", om.ExecComp(["N_fan = N_L / ratio", "trq_on_LP = trq_fan / ratio / eff"],
                                    N_fan={"units": "rpm"}, N_L={"units": "rpm"},
                                    trq_fan={"units": "ft*lbf"}, trq_on_LP={"units": "ft*lbf"},
                                    ratio={"val": self.options["gear_ratio"]}, eff={"val": self.options["gear_eff"]}),
                promotes_inputs=[("N_L", "LP_Nmech")], promotes_outputs=[("N_fan", "Fan_Nmech")])
            add("lp_shaft", pyc.Shaft(num_ports=3), promotes_inputs=[("Nmech", "LP_Nmech")])
            add("hp_shaft", pyc.Shaft(num_ports=2), promotes_inputs=[("Nmech", "HP_Nmech")])
            add("perf", pyc.Performance(num_nozzles=2, num_burners=1))

            # the inlet's ram drag needs the free stream's velocity: the one static link
            self.pyc_connect_flow("fc.Fl_O", "inlet.Fl_I")
            for a, b in (("inlet", "fan"), ("fan", "splitter")):
                flow(f"{a}.Fl_O", f"{b}.Fl_I")
            flow("splitter.Fl_O1", "core_duct.Fl_I")
            flow("splitter.Fl_O2", "byp_duct.Fl_I")
            chain = ("core_duct", "lpc", "vbv", "ic_duct", "hpc", "burner", "hpt", "it_duct", "lpt", "tail_duct",
                     "core_nozz")
            for a, b in zip(chain[:-1], chain[1:]):
                flow(f"{a}.Fl_O", f"{b}.Fl_I")
            flow("byp_duct.Fl_O", "byp_nozz.Fl_I")
            flow("hpc.cool_hpt_in", "hpt.cool_hpt_in", connect_stat=False)
            flow("hpc.cool_hpt_out", "hpt.cool_hpt_out", connect_stat=False)
            flow("hpc.bleed_lpt", "lpt.bleed_lpt", connect_stat=False)
            self.connect("fc.Fl_O:stat:P", ["core_nozz.Ps_exhaust", "byp_nozz.Ps_exhaust"])

            self.connect("fan.trq", "gear.trq_fan")
            self.connect("lpc.trq", "lp_shaft.trq_0")
            self.connect("lpt.trq", "lp_shaft.trq_1")
            self.connect("gear.trq_on_LP", "lp_shaft.trq_2")
            self.connect("hpc.trq", "hp_shaft.trq_0")
            self.connect("hpt.trq", "hp_shaft.trq_1")

            self.connect("inlet.Fl_O:tot:P", "perf.Pt2")
            self.connect("hpc.Fl_O:tot:P", "perf.Pt3")
            self.connect("burner.Wfuel", "perf.Wfuel_0")
            self.connect("inlet.F_ram", "perf.ram_drag")
            self.connect("core_nozz.Fg", "perf.Fg_0")
            self.connect("byp_nozz.Fg", "perf.Fg_1")

            bal = add("balance", om.BalanceComp())
            if design:
                bal.add_balance("FAR", val=0.025, lower=1e-4, upper=0.06, eq_units="degR")
                self.connect("balance.FAR", "burner.Fl_I:FAR")
                self.connect("burner.Fl_O:tot:T", "balance.lhs:FAR")
                for turb, shaft, pr in (("hpt", "hp_shaft", 4.0), ("lpt", "lp_shaft", 8.0)):
                    bal.add_balance(f"{turb}_PR", val=pr, lower=1.001, upper=30.0, eq_units="hp", rhs_val=0.0)
                    self.connect(f"balance.{turb}_PR", f"{turb}.PR")
                    self.connect(f"{shaft}.pwr_net", f"balance.lhs:{turb}_PR")
                self.set_input_defaults("LP_Nmech", 6772.0, units="rpm")
                self.set_input_defaults("HP_Nmech", 20871.0, units="rpm")
            else:
                # Our off-design independents: inlet flow and BPR close the two nozzle
                # throats, the spool speeds the two shafts, FAR the given fuel flow.
                bal.add_balance("W", val=100.0, units="lbm/s", lower=5.0, upper=3000.0, eq_units="inch**2")
                self.connect("balance.W", "fc.W")
                self.connect("core_nozz.Throat:stat:area", "balance.lhs:W")
                bal.add_balance("BPR", val=14.0, lower=2.0, upper=40.0, eq_units="inch**2")
                self.connect("balance.BPR", "splitter.BPR")
                self.connect("byp_nozz.Throat:stat:area", "balance.lhs:BPR")
                bal.add_balance("FAR", val=0.02, lower=1e-4, upper=0.06, eq_units="lbm/s")
                self.connect("balance.FAR", "burner.Fl_I:FAR")
                self.connect("burner.Wfuel", "balance.lhs:FAR")
                for shaft, name, n0 in (("lp_shaft", "LP_Nmech", 6772.0), ("hp_shaft", "HP_Nmech", 20871.0)):
                    bal.add_balance(name, val=n0, units="rpm", lower=0.1 * n0, upper=1.5 * n0, eq_units="hp",
                                    rhs_val=0.0)
                    self.connect(f"balance.{name}", name)
                    self.connect(f"{shaft}.pwr_net", f"balance.lhs:{name}")

            use_newton(om, self, atol=1e-8, maxiter=60)
            super().setup()

    return GTFCycle


def _make_problem(design: bool, thermo: str, p: GTFDesignInputs):
    om, pyc = _require_pycycle()
    data, _ = _thermo(pyc, thermo)
    prob = om.Problem(reports=False)
    prob.model = _gtf_cycle_class()(design=design, thermo_method=thermo, thermo_data=data,
                                    gear_ratio=p.N_L_rpm / p.N_fan_rpm, gear_eff=p.gear_eff)
    prob.setup(check=False)
    prob.set_solver_print(level=-1)
    sv = prob.set_val
    sv("inlet.ram_recovery", p.ram_recovery)
    for duct, dpqp in (("core_duct", p.dPqP_core_duct), ("ic_duct", p.dPqP_LPC_HPC), ("it_duct", p.dPqP_HPT_LPT),
                       ("tail_duct", p.dPqP_LPT_exit), ("byp_duct", p.dPqP_bypass)):
        sv(f"{duct}.dPqP", dpqp)
    sv("burner.dPqP", p.dPqP_burner)
    sv("core_nozz.Cv", p.Cv_core)
    sv("byp_nozz.Cv", p.Cv_bypass)
    # Bleeds at the HPC exit conditions (fractions of its flow); the nozzle cooling does its
    # work through the whole HPT, the rotor cooling and the LPT-exit bleed none.
    for name, frac in zip(HPC_BLEEDS, (p.cool_HPT_inlet, p.cool_HPT_exit, p.bleed_LPT_exit)):
        sv(f"hpc.{name}:frac_W", frac)
        sv(f"hpc.{name}:frac_P", 1.0)
        sv(f"hpc.{name}:frac_work", 1.0)
    sv("hpt.cool_hpt_in:frac_P", 1.0)
    sv("hpt.cool_hpt_out:frac_P", 0.0)
    sv("lpt.bleed_lpt:frac_P", 0.0)
    return prob
