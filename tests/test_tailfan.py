"""The STARC-ABL tail fan: design point, off-design steady state, BLI inlet, conservation."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.components import bli_inlet, static_state_at_area
from turboelectric.gas import thermo
from turboelectric.gas.atmosphere import flight_totals
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.units import FT, RPM
from turboelectric.systems.tailfan import (TailFanInputs, check_tailfan_inputs, evaluate_tailfan,
                                           inlet_state, tailfan_plant)
from turboelectric.systems.tailfan_design import (design_guess, design_inputs_as_operating_point,
                                                  design_tailfan, reference_fan_diameter)
from turboelectric.systems.tailfan_parameters import VAFN_RANGE, TailFanDesignInputs

TOC = dict(alt_m=35000.0 * FT, mach=0.80)
N_BATCH = 8  # every batched solve has this size, so the solver compiles once


@pytest.fixture(scope="module")
def p():
    return TailFanDesignInputs()


@pytest.fixture(scope="module")
def design(p):
    return design_tailfan(p)


def _batch(n=N_BATCH, **fields):
    """TailFanInputs with every field broadcast to n points."""
    full = {k: jnp.broadcast_to(jnp.asarray(v, float), (n,)) for k, v in fields.items()}
    return TailFanInputs(**full)


@pytest.fixture(scope="module")
def speed_sweep(design):
    # top of climb, 70 % to 105 % of design speed, design nozzle
    N = design.N_des * jnp.linspace(0.70, 1.05, N_BATCH)
    return solve_tailfan(design, _batch(**TOC), N=N)


@pytest.fixture(scope="module")
def vafn_sweep(design):
    # top of climb at design speed across the whole nozzle range
    return solve_tailfan(design, _batch(**TOC, VAFN=np.linspace(*VAFN_RANGE, N_BATCH)), N=design.N_des)


def test_off_design_solver_returns_to_the_design_point(p, design):
    inputs = design_inputs_as_operating_point(p, design)
    # given the design shaft power, from a start away from the answer
    res = solve_tailfan(design, inputs, P_shaft=design.P_des, x0=jnp.array([0.9, 2.0, 0.95]))
    o = res.outputs
    assert float(res.newton.residual_norm) < 1e-10
    assert abs(float(o.PR_fan) / p.FPR - 1.0) < 1e-6
    assert abs(float(o.N / design.N_des) - 1.0) < 1e-6
    assert abs(float(o.P_fan) / p.shaft_power_W - 1.0) < 1e-6
    assert abs(float(o.W / design.W_des) - 1.0) < 1e-6
    assert abs(float(o.Nc_pct) - 100.0) < 1e-6
    # given the design speed, it asks for the design power
    res = solve_tailfan(design, inputs, N=design.N_des)
    assert abs(float(res.outputs.P_fan) / p.shaft_power_W - 1.0) < 1e-6
    assert abs(float(res.outputs.PR_fan) / p.FPR - 1.0) < 1e-6
    # and the design inputs are a steady state of the plant: no flow error, no acceleration
    r, ds, _ = tailfan_plant(design, design_guess(design), jnp.atleast_1d(design.N_des),
                             design_inputs_as_operating_point(p, design))
    assert float(jnp.max(jnp.abs(r))) < 1e-10
    assert abs(float(ds[0])) < 1e-9


def test_mass_and_energy_are_conserved(design, speed_sweep, vafn_sweep):
    for res in (speed_sweep, vafn_sweep):
        s, o = res.outputs.stations, res.outputs
        for st in ("2", "13", "18"):
            np.testing.assert_allclose(s[st].W, s["0"].W, rtol=1e-12)
        # shaft power is the enthalpy rise across the fan, and the motors supply exactly it
        np.testing.assert_allclose(o.P_fan, s["2"].W * (s["13"].ht - s["2"].ht), rtol=1e-10)
        np.testing.assert_allclose(o.P_motors, o.P_fan, rtol=1e-10)
        np.testing.assert_allclose(o.torque_net, 0.0, atol=1e-9 * float(design.torque_des))
        # adiabatic inlet and duct: total enthalpy is the free stream's up to the fan
        np.testing.assert_allclose(s["2"].ht, s["0"].ht, rtol=1e-12)
        np.testing.assert_allclose(s["18"].ht, s["13"].ht, rtol=1e-12)
        np.testing.assert_allclose(o.Fn, o.Fg - o.F_ram, rtol=1e-12)
        np.testing.assert_allclose(o.F_ram, o.W * o.V_ingested, rtol=1e-12)
        assert float(jnp.max(res.newton.residual_norm)) < 1e-10


def test_power_and_thrust_rise_with_speed(speed_sweep):
    o = speed_sweep.outputs
    assert np.all(np.diff(np.asarray(o.P_fan)) > 0.0)
    assert np.all(np.diff(np.asarray(o.Fn)) > 0.0)
    assert np.all(np.diff(np.asarray(o.PR_fan)) > 0.0)
    assert np.all(np.diff(np.asarray(o.W)) > 0.0)


def test_recovery_is_one_at_rest_and_below_one_in_flight(design):
    rest = TailFanInputs(alt_m=jnp.asarray(0.0), mach=jnp.asarray(0.0))
    fs, _, Pt2 = inlet_state(design, rest)
    assert abs(float(Pt2 / fs.Pt) - 1.0) < 1e-12
    mach = jnp.linspace(0.1, 0.85, 6)
    fs, _, Pt2 = inlet_state(design, TailFanInputs(alt_m=jnp.full(6, TOC["alt_m"]), mach=mach))
    recovery = np.asarray(Pt2 / fs.Pt)
    assert np.all(recovery < 1.0) and np.all(np.diff(recovery) < 0.0)
    assert 0.90 < recovery[-1] < 0.99  # a plausible BLI inlet even at M 0.85


def test_bli_ram_drag_is_booked_at_the_ingested_velocity(design):
    fs = flight_totals(jnp.asarray(TOC["alt_m"]), jnp.asarray(TOC["mach"]))
    # without a deficit the ingested stream is the free stream: ram drag W·V0
    _, F_ram, V = bli_inlet(100.0, fs, 0.0)
    assert abs(float(V / fs.V) - 1.0) < 1e-9
    assert abs(float(F_ram / (100.0 * fs.V)) - 1.0) < 1e-9
    # the deficit slows the ingested stream, and the ram drag falls with it
    st2, F_ram_bli, V_bli = bli_inlet(100.0, fs, design.k_BLI)
    assert float(V_bli) < float(fs.V) and float(F_ram_bli) < float(F_ram)
    # the wake-filling benefit: at the same shaft power and FPR a BLI fan gives more thrust
    no_bli = dataclasses.replace(TailFanDesignInputs(), k_BLI=0.0)
    d0 = design_tailfan(no_bli)
    u0 = design_inputs_as_operating_point(no_bli, d0)
    u = design_inputs_as_operating_point(TailFanDesignInputs(), design)
    Fn0 = evaluate_tailfan(d0, u0, design_guess(d0), d0.N_des)[2].Fn
    Fn = evaluate_tailfan(design, u, design_guess(design), design.N_des)[2].Fn
    assert float(Fn) > 1.05 * float(Fn0)


def test_smaller_nozzle_raises_fpr_and_lowers_stall_margin(vafn_sweep):
    o = vafn_sweep.outputs
    assert np.all(np.diff(np.asarray(o.PR_fan)) < 0.0)  # VAFN opens along the sweep
    assert np.all(np.diff(np.asarray(o.SM_fan)) > 0.0)
    assert np.all(np.asarray(o.SM_fan) > 0.0)


@pytest.fixture(scope="module")
def cantera_air():
    ct = pytest.importorskip("cantera")
    # N2 and O2 from Cantera's NASA-9 air file, Ar and CO2 (traces) from its NASA-7 file
    nine = {s.name: s for s in ct.Species.list_from_file("airNASA9.yaml")}
    seven = {s.name: s for s in ct.Species.list_from_file("nasa_gas.yaml")}
    gas = ct.Solution(thermo="ideal-gas", species=[nine["N2"], nine["O2"], seven["Ar"], seven["CO2"]])
    y = np.asarray(thermo.mass_fractions(0.0))
    return gas, {name: float(y[thermo.SPECIES.index(name)]) for name in ("N2", "O2", "Ar", "CO2")}


@pytest.mark.parametrize("i", [0, N_BATCH - 1])
def test_fan_exit_temperature_agrees_with_cantera(speed_sweep, cantera_air, i):
    gas, y = cantera_air
    s, o = speed_sweep.outputs.stations, speed_sweep.outputs
    Pt13 = float(s["13"].Pt[i])
    gas.TPY = float(s["2"].Tt[i]), float(s["2"].Pt[i]), y
    h2, s2 = gas.h, gas.s
    gas.SP = s2, Pt13
    # adiabatic efficiency: the actual enthalpy rise is the isentropic one over eff
    gas.HP = h2 + (gas.h - h2) / float(o.eff_fan[i]), Pt13
    assert abs(gas.T - float(s["13"].Tt[i])) < 0.05


def test_sea_level_static_and_cruise_converge(design):
    # sea-level static with both motors at full power and the nozzle open
    sls = TailFanInputs(alt_m=jnp.asarray(0.0), mach=jnp.asarray(0.0), VAFN=jnp.asarray(1.1))
    res = solve_tailfan(design, sls, P_shaft=design.P_des)
    o = res.outputs
    assert float(res.newton.residual_norm) < 1e-10
    assert abs(float(o.P_fan / design.P_des) - 1.0) < 1e-9
    assert float(o.F_ram) == 0.0 and float(o.Fn) > 2.0 * float(design.P_des) / 340.0
    assert float(o.N) < float(design.N_max) and float(o.SM_fan) > 0.0
    # cruise (35 kft, M 0.78) at a corrected-speed target
    crz = TailFanInputs(alt_m=jnp.asarray(35000.0 * FT), mach=jnp.asarray(0.78))
    res = solve_tailfan(design, crz, Nc_pct=95.0)
    o = res.outputs
    assert float(res.newton.residual_norm) < 1e-10
    assert abs(float(o.Nc_pct) - 95.0) < 1e-9
    assert 0.0 < float(o.Fn) and float(o.P_fan) < float(design.P_des)
    assert 0.90 < float(o.recovery) < 0.99 and float(o.SM_fan) > 10.0


def test_bad_inputs_get_clear_errors(p, design):
    good = design_inputs_as_operating_point(p, design)
    with pytest.raises(ValueError, match=r"tail-fan VAFN area ratio = 1.5 is outside 0.9..1.4"):
        check_tailfan_inputs(dataclasses.replace(good, VAFN=jnp.asarray(1.5)))
    with pytest.raises(ValueError, match=r"motor torque tau_motor_2 = .* N·m"):
        check_tailfan_inputs(dataclasses.replace(good, tau_motor_2=design.torque_des * 5.0), design)
    with pytest.raises(ValueError, match="Mach.*>= 0"):
        solve_tailfan(design, dataclasses.replace(good, mach=jnp.asarray(-0.2)), N=design.N_des)
    with pytest.raises(ValueError, match="exactly one of N, P_shaft, Nc_pct; got N, P_shaft"):
        solve_tailfan(design, good, N=design.N_des, P_shaft=design.P_des)
    with pytest.raises(ValueError, match="exactly one of N, P_shaft, Nc_pct; got none"):
        solve_tailfan(design, good)
    with pytest.raises(ValueError, match="shaft power P_shaft = 5e\\+06 is outside"):
        solve_tailfan(design, good, P_shaft=5.0e6)
    with pytest.raises(ValueError, match="speed N = .* fan speed limit"):
        solve_tailfan(design, good, N=2.0 * design.N_des)
    with pytest.raises(ValueError, match="corrected speed target Nc_pct = 150"):
        solve_tailfan(design, good, Nc_pct=150.0)


def _design_fan_face(p, design):
    """Fan-face station of the design point."""
    u = design_inputs_as_operating_point(p, design)
    return evaluate_tailfan(design, u, design_guess(design), design.N_des)[2].stations["2"]


def test_sizing_rule_reproduces_the_n3_fan_and_sets_the_tail_fan_geometry(p, design):
    # The N+3 optimisation holds its fan diameter to 100 in ([N3] fan_dia constraint); the
    # same rule at the N+3 flow must land there.
    D_ref = float(reference_fan_diameter(p))
    assert abs(D_ref / (100.0 * 0.0254) - 1.0) < 0.01
    # the tail fan's annulus passes its design flow at the design fan-face Mach number
    st2 = _design_fan_face(p, design)
    annulus = np.pi / 4.0 * float(design.diameter) ** 2 * (1.0 - p.hub_tip_ratio**2)
    _, _, mach = static_state_at_area(st2, annulus)
    assert abs(float(mach) - p.fan_face_mach) < 1e-9
    # same tip speed as the N+3 fan, inertia by diameter⁵
    tip = float(design.N_des) * 0.5 * float(design.diameter)
    assert abs(tip / (p.reference_N_rpm * RPM * 0.5 * D_ref) - 1.0) < 1e-12
    assert abs(float(design.inertia_fan) / (p.reference_inertia_kg_m2 * (float(design.diameter) / D_ref) ** 5)
               - 1.0) < 1e-12


def test_speed_power_and_corrected_targets_are_one_system(design, speed_sweep):
    # the three kinds of target solve one system (the speed is the third unknown either
    # way) in one compiled program: the power the speed sweep needed, given back as the
    # target, returns that speed; the corrected speed it ran at, given back, returns it too
    from turboelectric.solvers.tailfan_steady import _solve_batch  # noqa: PLC0415

    programs = _solve_batch._cache_size()
    o = speed_sweep.outputs
    k = int(np.sum(np.asarray(o.P_fan) <= float(design.P_des)))  # the speeds the motors can hold
    assert k >= 3
    by_power = solve_tailfan(design, _batch(n=k, **TOC), P_shaft=o.P_fan[:k]).outputs
    by_corrected = solve_tailfan(design, _batch(n=3, **TOC), Nc_pct=o.Nc_pct[:3]).outputs
    np.testing.assert_allclose(np.asarray(by_power.N), np.asarray(o.N)[:k], rtol=1e-9)
    np.testing.assert_allclose(np.asarray(by_power.PR_fan), np.asarray(o.PR_fan)[:k], rtol=1e-9)
    np.testing.assert_allclose(np.asarray(by_corrected.N), np.asarray(o.N)[:3], rtol=1e-9)
    assert _solve_batch._cache_size() == max(programs, 1)  # no program of its own for either


def test_motor_rotor_is_a_solid_cylinder_sized_by_its_torque():
    # the stated rule (systems.tailfan_parameters): rotor volume = torque / 50 kN·m/m³,
    # length = diameter, solid at 7,600 kg/m³, so I = ½·m·r² of that cylinder
    from turboelectric.systems.tailfan_design import motor_rotor_inertia

    torque = 4.0e3  # [N·m]
    volume = torque / 50.0e3
    diameter = (4.0 * volume / np.pi) ** (1.0 / 3.0)  # π/4·D²·L with L = D
    assert np.pi / 4.0 * diameter**3 == pytest.approx(volume, rel=1e-12)
    expected = 0.5 * (7600.0 * volume) * (diameter / 2.0) ** 2
    assert float(motor_rotor_inertia(torque)) == pytest.approx(expected, rel=1e-12)
