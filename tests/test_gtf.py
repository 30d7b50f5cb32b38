"""The assembled GTF: design point, off-design steady state, envelope, conservation laws."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.gas import thermo
from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.steady import SteadyStateError, initial_guess, solve_steady
from turboelectric.systems.envelope import POWER_SETTINGS_NFC_PCT, envelope_points
from turboelectric.systems.gtf_design import design_gtf, design_inputs_as_operating_point
from turboelectric.systems.operating import baseline_inputs
from turboelectric.systems.parameters import END_OF_LIFE, GTFDesignInputs
from turboelectric.units import RPM

# N+3 reference GTF at top of climb (NASA pyCycle N+3ref example / SPEC §1.1)
N3_TSFC_LBM_PER_LBF_H = 0.439
TSFC_SI_PER_IMPERIAL = 0.45359237 / (4.4482216152605 * 3600.0)  # kg/(N·s) per lbm/(lbf·h)


@pytest.fixture(scope="module")
def p():
    return GTFDesignInputs()


@pytest.fixture(scope="module")
def design(p):
    return design_gtf(p)


@pytest.fixture(scope="module")
def envelope(design):
    return solve_envelope(design, check=False)


def test_off_design_solver_returns_to_the_design_point(p, design):
    inputs = design_inputs_as_operating_point(p, design)
    start = initial_guess(design, False) * jnp.array([1.04, 0.95, 1.05, 0.96, 1.03, 1.05, 0.97, 1.03, 0.98])
    res = solve_steady(design, inputs, x0=start)
    o = res.outputs
    assert float(res.newton.residual_norm) < 1e-10
    got = {"FPR": o.PR_fan, "LPC_PR": o.PR_LPC, "HPC_PR": o.PR_HPC, "T4_K": o.T4,
           "N_fan_rpm": o.N_fan / RPM, "N_L_rpm": o.N_L / RPM, "N_H_rpm": o.N_H / RPM}
    for key, value in got.items():
        assert abs(float(value) / getattr(p, key) - 1.0) < 1e-6, key
    assert abs(float(o.BPR) / float(design.BPR_des) - 1.0) < 1e-6
    # the extraction that sized the engine is 33 % of the LPT power, as in the paper's design
    assert abs(float(o.P_LP_ext / o.P_LPT) - p.LP_extraction_ratio) < 1e-6


def test_tsfc_of_the_n3_cycle_without_extraction(p):
    n3 = dataclasses.replace(p, LP_extraction_W=0.0)
    d = design_gtf(n3)
    res = solve_steady(d, design_inputs_as_operating_point(n3, d))
    tsfc = float(res.outputs.TSFC) / TSFC_SI_PER_IMPERIAL
    assert abs(tsfc / N3_TSFC_LBM_PER_LBF_H - 1.0) < 0.05, tsfc
    # and it is the N+3 engine: same BPR and flow as the published cycle
    assert abs(float(res.outputs.BPR) - 23.7) < 1e-6


def test_all_726_envelope_points_converge_in_one_call(envelope):
    assert np.asarray(envelope.newton.status).shape == (726,)
    assert np.all(np.asarray(envelope.newton.status) == 0)
    assert float(np.max(np.asarray(envelope.newton.residual_norm))) < 1e-8
    # and each converged point really is a solution of the un-scaled balances
    o = envelope.outputs
    assert np.all(np.isfinite(np.asarray(o.Fn)))
    np.testing.assert_allclose(np.asarray(o.Nfc_pct), envelope_points()["nfc_pct"], atol=1e-7)


def test_eol_envelope_converges(design):
    res = solve_envelope(design, END_OF_LIFE, check=False)
    assert np.all(np.asarray(res.newton.status) == 0)
    assert float(np.max(np.asarray(res.newton.residual_norm))) < 1e-8


def test_thrust_and_fuel_rise_with_corrected_fan_speed(envelope):
    n_ps = POWER_SETTINGS_NFC_PCT.size
    fn = np.asarray(envelope.outputs.Fn).reshape(-1, n_ps)
    wf = np.asarray(envelope.outputs.Wf).reshape(-1, n_ps)
    # power settings run from maximum down to idle within each flight condition
    assert np.all(np.diff(fn, axis=1) < 0.0)
    assert np.all(np.diff(wf, axis=1) < 0.0)


@pytest.mark.parametrize("alt_m, mach, nfc", [(10668.0, 0.78, 90.0), (0.0, 0.0, 90.0), (6096.0, 0.6, 95.0)])
def test_lp_extraction_moves_hpc_towards_and_lpc_away_from_stall(design, alt_m, mach, nfc):
    # the paper's Fig. 4: at fixed corrected fan speed, more LP extraction lowers the HPC
    # stall margin and raises the LPC's
    p_ext = np.linspace(0.0, GTFDesignInputs().LP_extraction_W, 7)
    inputs = baseline_inputs(np.full(7, alt_m), np.full(7, mach), np.full(7, nfc))
    inputs = dataclasses.replace(inputs, P_LP_ext=jnp.asarray(p_ext), LP_ext_max_fraction=jnp.ones(7))
    res = solve_steady(design, inputs, nfc_target=np.full(7, nfc))
    np.testing.assert_allclose(np.asarray(res.outputs.P_LP_ext), p_ext, rtol=1e-12)
    assert np.all(np.diff(np.asarray(res.outputs.SM_HPC)) < 0.0)
    assert np.all(np.diff(np.asarray(res.outputs.SM_LPC)) > 0.0)


def test_spool_power_balances_from_station_enthalpies(design, envelope):
    # Powers recomputed from the station states alone, independent of the component records.
    s = envelope.outputs.stations
    o = envelope.outputs
    P_fan = s["2"].W * (s["21"].ht - s["2"].ht)
    P_LPC = s["23"].W * (s["24"].ht - s["23"].ht)
    P_HPC = s["25"].W * (s["3"].ht - s["25"].ht)
    P_HPT = s["41"].W * (s["41"].ht - s["44"].ht)
    P_LPT = s["45"].W * (s["45"].ht - s["5"].ht)
    lp = P_LPT - P_fan / design.gear_eff - P_LPC - o.P_LP_ext
    hp = P_HPT - P_HPC - o.P_HP_ext
    assert float(jnp.max(jnp.abs(lp) / P_LPT)) < 1e-9
    assert float(jnp.max(jnp.abs(hp) / P_HPT)) < 1e-9


def test_mass_is_conserved_across_every_component(design, envelope):
    s, o = envelope.outputs.stations, envelope.outputs
    rel = lambda a, b: float(jnp.max(jnp.abs(a - b) / jnp.abs(b)))  # noqa: E731
    assert rel(s["21"].W, s["2"].W) < 1e-10  # fan
    assert rel(s["13"].W + s["23"].W, s["21"].W) < 1e-10  # splitter
    assert rel(s["17"].W, s["13"].W) < 1e-10  # bypass duct
    assert rel(s["24"].W, s["23"].W) < 1e-10  # LPC
    assert rel(s["25"].W + o.W_VBV, s["24"].W) < 1e-10  # VBV
    assert rel(s["3"].W, s["25"].W) < 1e-10  # HPC
    W3 = s["3"].W
    W31 = W3 * (1 - design.cool_HPT_inlet - design.cool_HPT_exit - design.bleed_LPT_exit - design.customer_bleed)
    assert rel(s["4"].W, W31 + o.Wf) < 1e-10  # burner
    assert rel(s["41"].W, s["4"].W + W3 * design.cool_HPT_inlet) < 1e-10  # nozzle-guide-vane cooling
    assert rel(s["44"].W, s["41"].W) < 1e-10  # HPT
    assert rel(s["45"].W, s["44"].W + W3 * design.cool_HPT_exit) < 1e-10  # rotor cooling
    assert rel(s["5"].W, s["45"].W) < 1e-10  # LPT
    assert rel(s["7"].W, s["5"].W + W3 * design.bleed_LPT_exit) < 1e-10
    # the whole engine: air in plus fuel = both nozzles plus overboard bleeds
    assert rel(s["7"].W + s["17"].W + o.W_VBV + o.W_customer, s["2"].W + o.Wf) < 1e-10
    # and the fuel is all in the core stream's FAR
    air7 = s["7"].W / (1 + s["7"].FAR)
    assert rel(s["7"].W - air7, o.Wf) < 1e-9


def _cantera_air():
    import cantera as ct  # noqa: PLC0415

    nasa9 = {sp.name: sp for sp in ct.Species.list_from_file("airNASA9.yaml")}
    nasa7 = {sp.name: sp for sp in ct.Species.list_from_file("nasa_gas.yaml")}
    # Cantera's own NASA 9-coefficient data for N2 and O2 (99 % of air); Ar (cp constant,
    # exact in any fit) and CO2 (0.05 % of air's mass, whose 0.3 % cp difference between
    # fits is invisible at that share) from its 7-coefficient file.
    species = [nasa9["N2"], nasa9["O2"], nasa7["Ar"], nasa7["CO2"]]
    gas = ct.Solution(thermo="ideal-gas", species=species)
    y = dict(zip(thermo.SPECIES, np.asarray(thermo.mass_fractions(0.0))))
    return gas, {n: y[n] for n in ("N2", "O2", "Ar", "CO2")}


@pytest.mark.parametrize("i", [0, 300, 725])
@pytest.mark.parametrize("machine, inlet, outlet", [("fan", "2", "21"), ("LPC", "23", "24"), ("HPC", "25", "3")])
def test_compressor_exit_temperature_agrees_with_cantera(envelope, i, machine, inlet, outlet):
    # Adiabatic efficiency by definition on Cantera's gas: h_out = h_in + (h(s_in, P_out) - h_in)/eff.
    s, o = envelope.outputs.stations, envelope.outputs
    gas, y = _cantera_air()
    gas.TPY = float(s[inlet].Tt[i]), float(s[inlet].Pt[i]), y
    h1, s1 = gas.h, gas.s
    gas.SP = s1, float(s[outlet].Pt[i])
    eff = float(getattr(o, f"eff_{machine}")[i])
    gas.HP = h1 + (gas.h - h1) / eff, float(s[outlet].Pt[i])
    assert abs(gas.T - float(s[outlet].Tt[i])) < 0.05


def test_bad_inputs_get_clear_errors(design, p):
    good = design_inputs_as_operating_point(p, design)
    with pytest.raises(ValueError, match="altitude.*ceiling"):
        solve_steady(design, dataclasses.replace(good, alt_m=jnp.asarray(25000.0)))
    with pytest.raises(ValueError, match="Mach.*>= 0"):
        solve_steady(design, dataclasses.replace(good, mach=jnp.asarray(-0.1)))
    with pytest.raises(ValueError, match="fuel flow Wf = -0.1 kg/s must be > 0"):
        solve_steady(design, dataclasses.replace(good, Wf=jnp.asarray(-0.1)))
    with pytest.raises(ValueError, match="VBV bleed fraction = 0.9"):
        solve_steady(design, dataclasses.replace(good, VBV=jnp.asarray(0.9)))
    with pytest.raises(ValueError, match="corrected fan speed target = 150"):
        solve_steady(design, good, nfc_target=150.0)


def test_non_converging_point_names_the_point_and_residual(design, p):
    # 1 % of design fuel flow cannot hold the engine at top of climb: no steady state exists
    # near the design guess, and the error must say where and by how much it failed.
    inputs = design_inputs_as_operating_point(p, design)
    starving = dataclasses.replace(inputs, Wf=design.Wf_des * 0.01)
    with pytest.raises(SteadyStateError, match=r"alt 10668 m \(35000 ft\), Mach 0.800.*residual norm"):
        solve_steady(design, starving)


def test_baseline_vbv_rule_is_the_stated_one():
    # systems.operating (*assumed*): closed above 97 % Nfc, opening linearly as the fan
    # slows, to 0.10 at 60 % Nfc static and 0.40 at 60 % Nfc from Mach 0.7 up, linear in
    # Mach between
    from turboelectric.systems.operating import baseline_VBV

    for nfc, mach, expected in ((97.0, 0.5, 0.0), (100.0, 0.0, 0.0), (60.0, 0.0, 0.10), (60.0, 0.7, 0.40),
                                (60.0, 0.85, 0.40), (60.0, 0.35, 0.25), (78.5, 0.0, 0.05), (78.5, 0.7, 0.20),
                                (50.0, 0.7, 0.40)):
        assert float(baseline_VBV(nfc, mach)) == pytest.approx(expected, abs=1e-12), (nfc, mach)


def test_bracket_holds_the_edge_cell_outside_the_grid():
    # a query beyond either end sits in the end cell at its edge: the edge value, and no
    # division by a zero-width cell (whose derivative would be NaN under grad)
    from turboelectric.systems.envelope import bracket

    grid = jnp.asarray([0.0, 1.0, 3.0, 6.0])
    for q, cell, w in ((7.5, 2, 1.0), (6.0, 2, 1.0), (-1.0, 0, 0.0), (2.0, 1, 0.5)):
        i, weight = bracket(grid, q)
        assert (int(i), float(weight)) == (cell, w), q
    assert float(jax.grad(lambda q: bracket(grid, q)[1])(7.5)) == 0.0


def test_outside_envelope_names_only_what_is_outside():
    from turboelectric.systems.envelope import outside_envelope
    from turboelectric.units import FT

    assert outside_envelope(10668.0, 0.78, 80.0) is None and outside_envelope(0.0, 0.0) is None
    assert outside_envelope(46000 * FT, 0.8).startswith("altitude 46,000 ft is outside the envelope's 0..")
    assert outside_envelope(10668.0, 0.95).startswith("Mach 0.95 is outside the envelope's Mach")
    assert outside_envelope(10668.0, 0.78, 55.0).startswith("Nfc 55 % is outside")
