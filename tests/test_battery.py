"""The battery pack's Thevenin circuit (electrical/battery.py) against PyBaMM's own
equivalent-circuit model with the same parameters, and against its conservation laws."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.electrical import battery
from turboelectric.errors import InputError
from turboelectric.validation.battery_pybamm import CELL, ONE_CELL, PULSES, T0, compare_with_pybamm
from turboelectric.validation.battery_pybamm import ours as _ours


def test_pulse_discharge_and_charge_agree_with_pybamm():
    """Voltage and SOC against PyBaMM's Thevenin model over pulses at the cell's discharge
    and charge ratings and the rests between, every sample: issue 22 asks for 0.5 % and
    1e-4; the two solve the same equations, so anything above the integrators' error is a
    defect, and the test asks for 1e-6 and 1e-9.

    The heat each books differs by design: PyBaMM books i·v_k for an RC pair, the
    resistor's v_k²/R_k plus the rise of the capacitor's stored energy ½·C·v_k², ours the
    resistor's dissipation alone (so energy is conserved: the test below). PyBaMM's heat is
    checked against ours with that term exchanged, at our state (the entropic part at our
    cell temperature, within 1e-3 of the largest heat). The cell temperatures then differ
    by the stored energy's rate through a passive thermal path: at most the largest stored
    energy over the cell's thermal mass."""
    c = compare_with_pybamm(0.8)
    print(f"PyBaMM {c['pybamm_version']}: voltage {c['voltage_max_err_pct']:.2e} %, SOC {c['SOC_max_err']:.2e}, "
          f"heat {c['heat_max_err_W']:.2e} W of {c['heat_max_W']:.2f} W, cell T {c['T_cell_max_err_K']:.3f} K "
          f"(bound {c['T_cell_err_bound_K']:.3f} K)")
    assert c["voltage_max_err_pct"] < 1e-4
    assert c["SOC_max_err"] < 1e-9
    assert c["heat_max_err_W"] < 1e-3 * c["heat_max_W"]
    assert c["T_cell_max_err_K"] <= c["T_cell_err_bound_K"]
    # the pulses move the cell: a comparison of two resting cells would show nothing
    assert c["voltage_span_V"] > 0.3
    assert c["T_cell_rise_K"] > 0.5


def test_charge_throughput_is_the_integral_of_the_current():
    """SOC falls by ∫i dt / (3600·Q) exactly (the circuit's charge balance), here over the
    pulses: net 12·120 − 4·120 + 15·60 A·s."""
    rows = _ours(ONE_CELL, 0.8)
    net_As = sum(I * d for I, d in PULSES)
    assert 0.8 - rows[-1][2][-1] == pytest.approx(net_As / (3600 * CELL.capacity_Ah), rel=1e-12)


def test_energy_balance_of_the_circuit_and_its_heat_closes():
    """Chemical power OCV·i = terminal power + heat in the resistances + the RC pairs'
    stored energy's rise, and the heat ends in the two thermal masses or the coolant:
    both integrated over the pulses (trapezoid on a fine grid) close to 1e-6 of the
    energy moved."""
    pack = battery.Pack(cell=CELL, n_series=2.0, n_parallel=3.0)
    dt = 0.05
    currents = np.concatenate([np.full(round(d / dt), 3.0 * I) for I, d in PULSES])

    def one(s, I):
        s2 = battery.step(pack, s, I, T0, dt)
        return s2, s2

    s0 = battery.rested(pack, 0.8, T0)
    # the state after each step, and the power flows at each step's start and end
    _, states = jax.lax.scan(one, s0, jnp.asarray(currents))
    prev = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b[:-1]]), s0, states)
    cells = pack.n_series * pack.n_parallel
    c = CELL

    def flows(s, I):
        i = I / pack.n_parallel
        chemical = cells * battery.ocv(c, s.SOC) * i
        terminal = battery.terminal_voltage(pack, s, I) * I
        resistive = cells * (i * i * c.R0_ohm + jnp.sum(s.v_rc**2 / c.R_rc_ohm, axis=-1))
        coolant = cells * pack.G_structure_coolant * (s.T_structure_K - T0)
        return chemical, terminal, resistive, coolant

    I = jnp.asarray(currents)
    a, b = flows(prev, I), flows(states, I)
    chem, term, res, cool = (dt * 0.5 * (x + y) for x, y in zip(a, b))
    stored_rc = cells * jnp.sum(0.5 * c.C_rc_F * states.v_rc[-1] ** 2)
    moved = float(jnp.sum(jnp.abs(chem)))
    electrical_gap = float(jnp.sum(chem) - jnp.sum(term) - jnp.sum(res) - stored_rc)
    assert abs(electrical_gap) < 1e-6 * moved
    # heat: resistive plus reversible into the masses and the coolant
    reversible = -cells * I * 0.5 * (prev.T_cell_K + states.T_cell_K) * c.dOCV_dT / pack.n_parallel
    heat_in = float(jnp.sum(res) + jnp.sum(dt * reversible))
    warmed = cells * (c.heat_capacity_J_per_K * (states.T_cell_K[-1] - T0)
                      + pack.structure_heat_capacity_J_per_K * (states.T_structure_K[-1] - T0))
    thermal_gap = heat_in - float(warmed) - float(jnp.sum(cool))
    assert abs(thermal_gap) < 1e-6 * heat_in + 1e-9 * moved
    assert heat_in > 0.0 and float(warmed) > 0.0


def test_current_for_power_delivers_the_power_on_the_stable_branch():
    """V·I = P for discharge and charge; the current is the smaller root (the lower current
    of the two with the same power), and P = E²/(4·R0) is the largest power there is."""
    pack = battery.size_pack(CELL, 50.0, 500.0)
    state = battery.rested(pack, 0.6, T0)
    for P in (-2e5, 0.0, 1e5, 5e5):
        I = battery.current_for_power(pack, state, P)
        assert float(battery.terminal_voltage(pack, state, I) * I) == pytest.approx(P, abs=1e-6)
        E = float(pack.n_series * battery.ocv(CELL, 0.6))
        assert float(I) < E / (2 * float(pack.R0_ohm))
    P_max = battery.max_power_W(pack, state)
    I_max = battery.current_for_power(pack, state, P_max)
    assert float(battery.terminal_voltage(pack, state, I_max) * I_max) == pytest.approx(float(P_max), rel=1e-9)
    # beyond the limit the demand is held at it: the limit's current and power, and a
    # derivative that is finite (zero), not the square root's infinity or a NaN
    for over in (1.5, 3.0):
        I_over = battery.current_for_power(pack, state, over * P_max)
        assert float(I_over) == pytest.approx(float(I_max), rel=1e-9)
        assert float(battery.terminal_voltage(pack, state, I_over) * I_over) == pytest.approx(float(P_max), rel=1e-9)
    for P in (0.5 * P_max, P_max, 2.0 * P_max):
        assert np.isfinite(float(jax.grad(lambda p: battery.current_for_power(pack, state, p))(P)))


def test_size_pack_is_the_smallest_that_meets_energy_and_power():
    """Checked on the circuit, not on the sizing's own arithmetic: at the bottom of its SOC
    window, its RC pairs charged by a sustained discharge at the rating, the pack delivers
    the power asked within every cell's current rating and above its cut-off, and its
    window holds the energy; one string fewer fails one of the two. n_series reaches the
    pack voltage with no cell to spare."""
    for kWh, kW in ((20.0, 1000.0), (300.0, 500.0), (1.0, 1.0)):
        pack = battery.size_pack(CELL, kWh, kW)
        v = float(CELL.V_nominal)
        assert pack.n_series * v >= 800.0 > (pack.n_series - 1) * v

        def meets(p):
            sagged = battery.PackState(SOC=jnp.asarray(p.SOC_min), v_rc=CELL.I_discharge_max_A * CELL.R_rc_ohm,
                                       T_cell_K=jnp.asarray(T0), T_structure_K=jnp.asarray(T0))
            m = battery.margins(p, sagged, battery.current_for_power(p, sagged, kW * 1e3))
            power = float(m.I_discharge) >= -1e-9 and float(m.V_low) > 0.0
            return power, float(p.usable_energy_Wh) >= kWh * 1e3

        assert meets(pack) == (True, True), (kWh, kW)
        fewer = dataclasses.replace(pack, n_parallel=pack.n_parallel - 1)
        if fewer.n_parallel >= 1:
            assert meets(fewer) != (True, True), (kWh, kW)


def test_the_datasheet_cell_makes_a_pack_of_the_specific_energy_aviation_studies_assume():
    """The 30Q's 2.95 A·h at 3.6 V in 48 g, with 70 % of the pack's mass in cells, lies in
    the 150–250 Wh/kg that SPEC §6 gives for aviation packs at system level (nominal
    energy, the whole window)."""
    pack = battery.size_pack(CELL, 100.0, 500.0)
    assert 150.0 < float(pack.energy_Wh) / pack.mass_kg < 250.0


def test_bad_sizes_are_refused_by_name():
    with pytest.raises(InputError, match="energy_kWh"):
        battery.size_pack(CELL, -1.0, 100.0)
    with pytest.raises(InputError, match="power_kW"):
        battery.size_pack(CELL, 10.0, float("nan"))
    with pytest.raises(InputError, match="cell_mass_fraction"):
        battery.size_pack(CELL, 10.0, 100.0, cell_mass_fraction=1.5)


def test_margins_name_each_limit_at_the_rating():
    """At the rated discharge current the discharge margin is zero; beyond the charge rating
    the charge margin is negative; SOC margins are the window's distances."""
    state = battery.rested(ONE_CELL, 0.5, T0)
    m = battery.margins(ONE_CELL, state, CELL.I_discharge_max_A)
    assert float(m.I_discharge) == pytest.approx(0.0, abs=1e-12)
    assert float(battery.margins(ONE_CELL, state, -5.0).I_charge) == pytest.approx(-1.0)
    assert float(m.SOC_low) == pytest.approx(0.3) and float(m.SOC_high) == pytest.approx(0.4)


def test_jit_vmap_and_grad_through_the_pack():
    """Packs and states vmap (the fleet's cases), and the voltage after a pulse is
    differentiable in the pack's size: d(v)/d(n_parallel) against a central difference."""

    def v_after(n_parallel, SOC0):
        pack = battery.Pack(cell=CELL, n_series=10.0, n_parallel=n_parallel)
        s = battery.rested(pack, SOC0, T0)

        def one(s, _):
            return battery.step(pack, s, 30.0, T0, 1.0), None

        s, _ = jax.lax.scan(one, s, None, length=30)
        return battery.terminal_voltage(pack, s, 30.0)

    vs = jax.jit(jax.vmap(v_after))(jnp.array([2.0, 3.0]), jnp.array([0.5, 0.7]))
    assert float(vs[0]) == pytest.approx(float(v_after(2.0, 0.5)), rel=1e-12)
    g = jax.grad(v_after)(3.0, 0.6)
    h = 1e-5
    fd = (v_after(3.0 + h, 0.6) - v_after(3.0 - h, 0.6)) / (2 * h)
    assert float(g) == pytest.approx(float(fd), rel=1e-6)
    assert float(g) > 0.0  # more strings in parallel, less sag
