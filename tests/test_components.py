"""Components against conservation laws, analytic gas dynamics and Cantera."""

import cantera as ct
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.components import burner, convergent_nozzle, mix, split, static_state_at_area
from turboelectric.gas import thermo
from turboelectric.gas.station import FlowStation


def test_choked_nozzle_passes_the_maximum_isentropic_mass_flux():
    # Choking is the maximum of rho·V over throat pressures on the isentrope; find that
    # maximum by brute force on the same real gas and compare with the nozzle's capacity.
    flow = FlowStation.from_WTP(10.0, 900.0, 3.0e5, 0.02)
    area = 0.05
    noz = convergent_nozzle(flow, area, 5.0e4)
    assert float(noz.choked) == 1.0
    # choked: the throat stays at the critical pressure, above ambient, and the nozzle
    # pressure ratio counts the whole drop to ambient, Pt/Pamb = 6
    assert float(noz.Ps) > 5.0e4 and float(noz.PR_nozzle) == pytest.approx(6.0, rel=1e-12)
    ps = jnp.linspace(0.45, 0.65, 4001) * flow.Pt
    ts = thermo.T_isentropic(flow.Tt, flow.FAR, ps / flow.Pt)
    v = jnp.sqrt(2.0 * (flow.ht - thermo.h(ts, flow.FAR)))
    flux_max = float(jnp.max(ps / (thermo.R(flow.FAR) * ts) * v)) * area
    # the critical state uses gamma at the throat temperature: a 1e-4 approximation of the
    # real-gas maximum, which is flat to second order there
    assert abs(float(noz.W_capacity) / flux_max - 1.0) < 1e-4


def test_choked_nozzle_matches_ideal_gas_flow_function():
    flow = FlowStation.from_WTP(10.0, 300.0, 3.0e5, 0.0)
    noz = convergent_nozzle(flow, 0.01, 1.0e5)
    g = float(thermo.gamma(float(noz.Ts), 0.0))
    R = float(thermo.R(0.0))
    ideal = 0.01 * 3.0e5 / np.sqrt(R * 300.0) * np.sqrt(g) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0)))
    # cold air: gamma varies by <0.1 % between Tt and T*, so the closed form holds to 1e-3
    assert abs(float(noz.W_capacity) / ideal - 1.0) < 1e-3


def test_nozzle_flow_is_continuous_through_choking():
    flow = FlowStation.from_WTP(10.0, 700.0, 2.0e5, 0.01)
    p_crit = float(convergent_nozzle(flow, 0.05, 1.0).Ps)
    below = convergent_nozzle(flow, 0.05, p_crit * (1 - 1e-6))
    above = convergent_nozzle(flow, 0.05, p_crit * (1 + 1e-6))
    assert float(below.choked) == 1.0 and float(above.choked) == 0.0
    assert abs(float(below.W_capacity) / float(above.W_capacity) - 1.0) < 1e-8
    # and the flow falls to zero as the back pressure reaches the total pressure
    assert float(convergent_nozzle(flow, 0.05, 0.99999 * 2.0e5).W_capacity) < 0.01 * float(below.W_capacity)


def test_unchoked_nozzle_thrust_is_jet_momentum():
    flow = FlowStation.from_WTP(50.0, 300.0, 1.2e5, 0.0)
    noz = convergent_nozzle(flow, 0.5, 1.0e5, Cv=1.0)
    assert float(noz.choked) == 0.0
    np.testing.assert_allclose(float(noz.Fg), 50.0 * float(noz.V), rtol=1e-14)
    # unchoked, the jet leaves at the ambient pressure: the nozzle pressure ratio Pt/Pamb
    # is the expansion's own, 1.2
    assert float(noz.Ps) == pytest.approx(1.0e5, rel=1e-12)
    assert float(noz.PR_nozzle) == pytest.approx(1.2, rel=1e-12)
    # exit static state lies on the inlet isentrope: compare with Cantera
    names = list(thermo.SPECIES)
    species = {s.name: s for s in ct.Species.list_from_file("nasa_gas.yaml")}
    gas = ct.Solution(thermo="ideal-gas", species=[species[n] for n in names])
    gas.TPY = 300.0, 1.2e5, dict(zip(names, np.asarray(thermo.mass_fractions(0.0))))
    gas.SP = gas.s, 1.0e5
    assert abs(float(noz.Ts) - gas.T) < 0.05


def test_static_state_satisfies_continuity():
    flow = FlowStation.from_WTP(20.0, 800.0, 2.0e6, 0.0)
    for area in (0.012, 0.02, 0.05):
        Ps, Ts, M = static_state_at_area(flow, area)
        g = thermo.gamma(flow.Tt, 0.0)
        R = thermo.R(0.0)
        W = Ps / (R * Ts) * M * jnp.sqrt(g * R * Ts) * area
        assert abs(float(W) / 20.0 - 1.0) < 1e-10
        assert 0.0 < float(M) < 1.0


def test_burner_conserves_mass_fuel_and_energy():
    air = FlowStation.from_WTP(10.0, 800.0, 3.0e6, 0.0)
    out = burner(air, 0.25, 43.2e6, 0.999, 0.04)
    np.testing.assert_allclose(float(out.W), 10.25, rtol=1e-15)
    np.testing.assert_allclose(float(out.FAR), 0.025, rtol=1e-14)
    np.testing.assert_allclose(float(out.W * out.ht), float(air.W * air.ht) + 0.25 * 0.999 * 43.2e6, rtol=1e-14)
    np.testing.assert_allclose(float(out.Pt), 0.96 * 3.0e6, rtol=1e-15)
    assert abs(float(thermo.h(out.Tt, out.FAR)) - float(out.ht)) < 1e-6


def test_mixing_conserves_air_fuel_and_enthalpy():
    hot = FlowStation.from_WTP(12.0, 1700.0, 2.0e6, 0.03)
    cool = FlowStation.from_WTP(1.0, 850.0, 2.1e6, 0.0)
    m = mix(hot, cool)
    np.testing.assert_allclose(float(m.W), 13.0, rtol=1e-15)
    np.testing.assert_allclose(float(m.W_air), float(hot.W_air + cool.W_air), rtol=1e-14)
    np.testing.assert_allclose(float(m.W * m.ht), float(hot.W * hot.ht + cool.W * cool.ht), rtol=1e-14)
    assert 850.0 < float(m.Tt) < 1700.0


def test_splitter_bypass_ratio():
    f = FlowStation.from_WTP(100.0, 260.0, 4e4)
    core, byp = split(f, 12.5)
    np.testing.assert_allclose(float(byp.W / core.W), 12.5, rtol=1e-14)
    np.testing.assert_allclose(float(byp.W + core.W), 100.0, rtol=1e-15)


def test_worn_compressor_keeps_the_new_surge_line_at_equal_corrected_flow():
    # A flow-capacity loss moves the operating characteristic, not the stall limit: at the
    # same corrected flow the surge pressure ratio PR·(1 + SM/100) of a worn HPC equals the
    # new one's (found at the speed that passes that flow), and so the worn one gains no
    # margin from flowing less.
    from turboelectric.components import TurbomachineHealth
    from turboelectric.components.compressor import compressor
    from turboelectric.maps.library import load_map
    from turboelectric.maps.scaling import compressor_scalars

    m = load_map("hpc")
    sc = compressor_scalars(m, 10000.0, 25.0, 14.0, 0.86)
    T = 450.0
    inlet = FlowStation.from_WhP(20.0, thermo.h(T, 0.0), 2.0e5, 0.0)
    N_per_Nc = float(jnp.sqrt(T / 288.15))
    worn = TurbomachineHealth(flow=0.96, eff=0.97)

    def surge_PR(perf):
        return float(perf.PR * (1.0 + perf.SM / 100.0))

    for Nc, R in ((9000.0, 2.0), (10000.0, 1.6), (10500.0, 2.2)):
        _, pw = compressor(inlet, Nc * N_per_Nc, R, m, sc, worn)
        lo, hi = 0.7 * Nc, 1.3 * Nc  # the new compressor's speed at the worn one's flow
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            _, pn = compressor(inlet, mid * N_per_Nc, R, m, sc)
            lo, hi = (mid, hi) if float(pn.Wc_map) < float(pw.Wc_map) else (lo, mid)
        np.testing.assert_allclose(float(pn.Wc_map), float(pw.Wc_map), rtol=1e-10)
        np.testing.assert_allclose(surge_PR(pw), surge_PR(pn), rtol=1e-8)
        # at its own speed and R-line the worn machine flows 4 % less, so it sits nearer
        # the line than the new one does there: less margin, never more
        _, pn_same = compressor(inlet, Nc * N_per_Nc, R, m, sc)
        assert float(pw.SM) < float(pn_same.SM)


def test_bli_inlet_loses_the_stated_fraction_of_the_impact_pressure():
    # The assumed model: the fan face has lost the fraction k of the free stream's impact
    # pressure Pt0 − Ps0 at the free-stream total temperature. k = 0 is a free-stream
    # inlet, whose stream expands back to the flight speed; k = 1 leaves the fan only the
    # static pressure, so nothing is ingested with any velocity and there is no ram drag.
    from turboelectric.components.inlet import bli_inlet
    from turboelectric.gas.atmosphere import flight_totals

    fs = flight_totals(10668.0, 0.78)
    W = 100.0
    for k in (0.0, 0.1, 0.35, 0.7):
        st2, _, _ = bli_inlet(W, fs, k)
        assert float((fs.Pt - st2.Pt) / (fs.Pt - fs.Ps)) == pytest.approx(k, abs=1e-12)
        assert float(st2.Tt) == pytest.approx(float(fs.Tt), rel=1e-12)
    _, drag, V = bli_inlet(W, fs, 0.0)
    assert float(V) == pytest.approx(float(fs.V), rel=1e-6) and float(drag) == pytest.approx(W * float(fs.V), rel=1e-6)
    _, drag, V = bli_inlet(W, fs, 1.0)
    assert abs(float(V)) < 1e-3 and abs(float(drag)) < 0.1


@pytest.mark.parametrize("mach", [0.2, 0.5, 0.8, 1.0])
def test_area_at_mach_is_the_isentropic_flow_area(mach):
    # A = W·sqrt(R·Tt) / (Pt·sqrt(γ)·M·(1 + (γ−1)/2·M²)^(−(γ+1)/(2(γ−1)))), γ at Tt (the
    # stated ideal-gas form), and the subsonic static state at that area has that Mach number
    from turboelectric.components import area_at_mach, static_state_at_area

    flow = FlowStation.from_WTP(20.0, 600.0, 2.5e5, 0.01)
    R, g = float(thermo.R(0.01)), float(thermo.gamma(600.0, 0.01))
    by_hand = 20.0 * np.sqrt(R * 600.0) / (2.5e5 * np.sqrt(g) * mach
                                           * (1.0 + 0.5 * (g - 1.0) * mach**2) ** (-(g + 1.0) / (2.0 * (g - 1.0))))
    area = float(area_at_mach(flow, mach))
    assert area == pytest.approx(by_hand, rel=1e-12)
    if mach < 1.0:
        assert float(static_state_at_area(flow, area)[2]) == pytest.approx(mach, rel=1e-9)
