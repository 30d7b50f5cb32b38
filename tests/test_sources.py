"""Checks that cannot agree with a wrong model by construction (issue 23): each constant on
the right-hand side comes from its public source, typed here from that source (SPEC.md
§1.1, the paper's Table 2, NASA's N+3 cycle as published with pyCycle, AGTF30), or from a
calculation done here by hand from the model's station states — never from the design
object's constants or the quantity under test.

What each test guards against (the mutants that survived the suite before it):
- the spool accelerations against Σ torque / I, the torques from station enthalpies and the
  inertias from AGTF30's published values and the stated W^2.5 rule: an HP inertia × 1.5;
- the LP spool balance from station enthalpies with the gear efficiency of the source: a
  gear efficiency 0.99 → 0.98;
- the stall margin at map nodes, from the map file's own numbers by hand: a 2 % error in
  the margin's definition;
- the design inputs and the string's efficiencies against their sources, defaults
  included: a constant typed wrong, and the defaults nothing else uses.
"""

import dataclasses
import re
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

LBM = 0.45359237  # kg per lbm (exact)
RANKINE = 5.0 / 9.0  # K per °R (exact)

# SPEC §1.1 (NASA N+3 reference GTF, pyCycle's N+3 example and NASA's AGTF30)
SPEC_DESIGN_POINT = {"alt_ft": 35000.0, "mach": 0.80, "FPR": 1.30, "LPC_PR": 3.0, "HPC_PR": 14.1, "T4_R": 3150.0,
                     "BPR": 23.7, "N_fan_rpm": 2184.5, "N_L_rpm": 6772.0, "N_H_rpm": 20871.0, "gear_ratio": 3.1}
SPEC_W_TOC_LBM_S = 820.44  # inlet flow at top of climb (SPEC rounds it to 820; pyCycle's N+3 gives 820.44)
AGTF30_FAN_KG_M2 = 131.7  # at fan speed
AGTF30_LP_SPOOL_KG_M2 = 23.6  # whole LP spool referred to LP speed
AGTF30_HP_SPOOL_KG_M2 = 2.52
N3_LP_SHAFT_FRACTIONAL_LOSS = 0.01  # pyCycle N+3 example, lp_shaft fracLoss, booked at the gear
N3_HP_SHAFT_HPX_HP = 350.0  # pyCycle N+3 example, hp_shaft.HPX (the cabin's generator) [hp]
HP_W = 550.0 * 0.3048 * 0.45359237 * 9.80665  # 550 ft·lbf/s, from the foot's and the pound's definitions
# the paper's Table 2: machine and converter efficiencies, cable
TABLE2 = {"generator": 0.96, "rectifier": 0.98, "cable": 0.996, "inverter": 0.98, "motor": 0.96}


def test_design_inputs_are_the_published_cycle():
    from turboelectric.systems.parameters import GTFDesignInputs

    p = GTFDesignInputs()
    s = SPEC_DESIGN_POINT
    assert p.alt_m == pytest.approx(s["alt_ft"] * 0.3048) and p.mach == s["mach"]
    assert (p.FPR, p.LPC_PR, p.HPC_PR, p.BPR) == (s["FPR"], s["LPC_PR"], s["HPC_PR"], s["BPR"])
    assert p.T4_K == pytest.approx(s["T4_R"] * RANKINE, rel=1e-12)
    assert (p.N_fan_rpm, p.N_L_rpm, p.N_H_rpm) == (s["N_fan_rpm"], s["N_L_rpm"], s["N_H_rpm"])
    assert p.N_L_rpm / p.N_fan_rpm == pytest.approx(s["gear_ratio"], abs=0.005)
    assert p.gear_eff == pytest.approx(1.0 - N3_LP_SHAFT_FRACTIONAL_LOSS, rel=1e-12)
    assert p.W_if_no_extraction_kg_s == pytest.approx(SPEC_W_TOC_LBM_S * LBM, rel=1e-12)
    assert p.HP_extraction_W == pytest.approx(N3_HP_SHAFT_HPX_HP * HP_W, rel=1e-12)


def test_string_efficiencies_are_table_2_in_the_defaults_and_in_the_built_string():
    from turboelectric.electrical.network import Generator, Inverter, Motor, Rectifier, StringParams

    defaults = {"generator": Generator().eff, "rectifier": Rectifier().eff, "inverter": Inverter().eff,
                "motor": Motor().eff}
    assert defaults == {k: TABLE2[k] for k in defaults}
    s = StringParams.starc_abl()
    built = {k: getattr(s, k).eff for k in defaults}
    assert built == defaults
    # the cable is sized for its Table 2 efficiency at the rated current: R·I² / P_in
    P_in = 2.6e6 / 2 / (TABLE2["motor"] * TABLE2["inverter"] * TABLE2["cable"])
    I = P_in / s.bus.V_nominal
    assert 1.0 - float(s.cable.R_ohm) * I**2 / P_in == pytest.approx(TABLE2["cable"], rel=1e-9)


@pytest.fixture(scope="module")
def design_point():
    """The designed GTF at its design point, and one with 5 % more fuel at the same spool
    speeds (the flows re-balanced, the spools not): (design, steady outputs, accelerating
    outputs, accelerating flow independents, speeds)."""
    from turboelectric.api import default_design
    from turboelectric.solvers.newton import newton_solve
    from turboelectric.solvers.steady import solve_steady
    from turboelectric.systems.gtf import evaluate
    from turboelectric.systems.gtf_design import design_inputs_as_operating_point
    from turboelectric.systems.parameters import GTFDesignInputs

    design = default_design()
    u = design_inputs_as_operating_point(GTFDesignInputs(), design)
    steady = solve_steady(design, u)
    N_L, N_H = steady.outputs.N_L, steady.outputs.N_H
    hot = dataclasses.replace(u, Wf=u.Wf * 1.05)

    def flows(x):
        r, _, out = evaluate(design, hot, x, N_L, N_H)
        return r, out

    res = newton_solve(flows, jnp.asarray(steady.newton.x)[:7], has_aux=True, max_iter=60)
    assert int(res.status) == 0
    return design, steady.outputs, res.aux, res.x, (N_L, N_H), hot


def _powers(o):
    """Turbomachine powers [W] from the station enthalpies: W·Δht across each machine."""
    st = o.stations

    def dh(a, b):
        return float(st[a].W) * (float(st[b].ht) - float(st[a].ht))

    return {"fan": dh("2", "21"), "LPC": dh("23", "24"), "HPC": dh("25", "3"), "HPT": -dh("41", "44"),
            "LPT": -dh("45", "5")}


def test_lp_spool_balances_from_station_enthalpies_with_the_sources_gear_efficiency(design_point):
    _, steady, *_ = design_point
    P = _powers(steady)
    gear_eff = 1.0 - N3_LP_SHAFT_FRACTIONAL_LOSS
    # in steady state the LPT drives the fan through the gear, the LPC and the generator;
    # the N+3 shaft's fractional loss is booked at the gear, on the fan's power (as the
    # pyCycle rebuild in validation.pycycle_gtf books it too)
    assert P["LPT"] == pytest.approx(P["fan"] / gear_eff + P["LPC"] + float(steady.P_LP_ext), rel=1e-7)
    assert P["HPT"] == pytest.approx(P["HPC"] + float(steady.P_HP_ext), rel=1e-7)


def test_spool_accelerations_are_the_torque_surplus_over_the_agtf30_inertias(design_point):
    from turboelectric.api import design_point as record
    from turboelectric.systems.gtf_dynamics import GTFPlant, gtf_plant, scaled_inertias

    design, _, hot, x, (N_L, N_H), u = design_point
    # AGTF30's inertias scaled by I ∝ W^2.5 (geometrically similar rotors): the fan by the
    # inlet flow, the rest of the LP spool and the HP spool by the core flow
    dp = record()
    W, core = dp["W_kg_s"], dp["W_kg_s"] / (1.0 + dp["BPR"])
    W_ref = SPEC_W_TOC_LBM_S * LBM
    core_ref = W_ref / (1.0 + SPEC_DESIGN_POINT["BPR"])
    fan_at_lp = AGTF30_FAN_KG_M2 / SPEC_DESIGN_POINT["gear_ratio"] ** 2
    I_L = fan_at_lp * (W / W_ref) ** 2.5 + (AGTF30_LP_SPOOL_KG_M2 - fan_at_lp) * (core / core_ref) ** 2.5
    I_H = AGTF30_HP_SPOOL_KG_M2 * (core / core_ref) ** 2.5
    P = _powers(hot)
    gear_eff = 1.0 - N3_LP_SHAFT_FRACTIONAL_LOSS
    tau_L = (P["LPT"] - P["fan"] / gear_eff - P["LPC"] - float(hot.P_LP_ext)) / float(N_L)
    tau_H = (P["HPT"] - P["HPC"] - float(hot.P_HP_ext)) / float(N_H)
    assert tau_H > 0.0  # more fuel at frozen speeds: the HP spool accelerates

    _, accel, _ = gtf_plant(GTFPlant(design=design, inertias=scaled_inertias(design)), x,
                            jnp.stack([N_L, N_H]), u)
    assert float(accel[0]) == pytest.approx(tau_L / I_L, rel=1e-6)
    assert float(accel[1]) == pytest.approx(tau_H / I_H, rel=1e-6)


def _map_tables(name: str):
    """(Nc, Rline, Wc, PR, Rline_stall) read from the shipped map file with a reader of its
    own: the numbers as written, for a calculation by hand."""
    text = (Path(__file__).parents[1] / "src" / "turboelectric" / "maps" / "data" / f"{name}.map").read_text()
    stall = float(re.search(r"RlineStall\s*=\s*([0-9.eE+-]+)", text).group(1))

    def table(tb, key):
        body = text[text.index(f"Table {tb}("):]
        body = body[:body.index("Table ", 10)] if "Table " in body[10:] else body
        second = body.find("alphaMap = ", body.index("alphaMap = ") + 1)
        body = body if second < 0 else body[:second]  # the first alpha slice only
        speeds = [float(v) for v in re.findall(r"NcMap\s*=\s*([0-9.eE+-]+)\s*\{", body)]
        nums = lambda s: [float(v) for v in s.replace("\n", " ").split(",")]  # noqa: E731
        rl = [nums(m) for m in re.findall(r"RlineMap\s*=\s*\{([^}]*)\}", body)]
        vals = [nums(m) for m in re.findall(key + r"\s*=\s*\{([^}]*)\}", body)]
        return np.array(speeds), np.array(rl[0]), np.array(vals)

    Nc, Rl, Wc = table("TB_Wc", "WcMap")
    _, _, PR = table("TB_PR", "PRmap")
    return Nc, Rl, Wc, PR, stall


@pytest.mark.parametrize("name, nc, rline", [("fan", 0.9, 2.0), ("lpc", 0.9, 2.0), ("hpc", 0.9, 2.0),
                                             ("hpc", 1.0, 2.4)])
def test_stall_margin_at_a_map_node_is_the_one_computed_by_hand(name, nc, rline):
    from turboelectric.components.compressor import compressor
    from turboelectric.gas.station import P_STD, T_STD, FlowStation
    from turboelectric.maps.library import load_map
    from turboelectric.maps.scaling import MapScalars

    Nc, Rl, Wc, PR, stall = _map_tables(name)
    j, k, ks = int(np.argmin(abs(Nc - nc))), int(np.argmin(abs(Rl - rline))), int(np.argmin(abs(Rl - stall)))
    assert Nc[j] == nc and Rl[k] == rline and Rl[ks] == stall  # nodes of the table: no interpolation there
    # the surge point at the operating corrected flow, along the tabulated stall line
    # (its nodes joined linearly: the model's smooth line lies within a few hundredths of
    # a margin point of that between neighbouring speed lines)
    wc_s, pr_s = Wc[:, ks], PR[:, ks]
    s_PR = 1.7  # a scaled map: margins are taken on the engine's pressure ratios
    pr_surge = (np.interp(Wc[j, k], wc_s, pr_s) - 1.0) * s_PR + 1.0
    pr_op = (PR[j, k] - 1.0) * s_PR + 1.0
    by_hand = 100.0 * (pr_surge / pr_op - 1.0)

    inlet = FlowStation.from_WTP(jnp.asarray(50.0), jnp.asarray(T_STD), jnp.asarray(P_STD))
    one = jnp.asarray(1.0)
    _, perf = compressor(inlet, jnp.asarray(nc), jnp.asarray(rline), load_map(name),
                         MapScalars(s_Nc=one, s_Wc=one, s_PR=jnp.asarray(s_PR), s_eff=one))
    assert float(perf.PR) == pytest.approx(pr_op, rel=1e-12)
    assert 5.0 < by_hand < 60.0
    assert float(perf.SM) == pytest.approx(by_hand, abs=0.15)
