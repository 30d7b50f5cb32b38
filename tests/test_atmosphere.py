"""ISA atmosphere, flight-condition checks, free-stream totals and unit constants."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from ambiance import Atmosphere as AmbianceAtmosphere

import turboelectric  # noqa: F401  (enables 64-bit JAX)
from turboelectric import units
from turboelectric.gas import atmosphere as atm
from turboelectric.gas import thermo
from turboelectric.gas.atmosphere import check_flight_condition, flight_totals, isa

# 50 m steps plus the points where a layer-join bug would show.
ALT_GRID = np.unique(
    np.concatenate([np.linspace(0.0, 20000.0, 401), [10999.0, 10999.999, 11000.0, 11000.001, 11001.0, 19999.0]])
)


def _ambiance_at_geopotential(alt):
    # ambiance's constructor takes geometric height; use its own conversion so
    # the oracle does not depend on ours.
    ref = AmbianceAtmosphere(AmbianceAtmosphere.geop2geom_height(alt))
    np.testing.assert_allclose(ref.H, alt, rtol=0, atol=1e-8)
    return ref


def _rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


# --- ISA ---------------------------------------------------------------------


def test_isa_matches_ambiance_troposphere():
    alt = ALT_GRID[ALT_GRID <= 11000.0]
    ref = _ambiance_at_geopotential(alt)
    got = isa(alt)
    assert _rel(got.Ts, ref.temperature).max() < 1e-6
    assert _rel(got.Ps, ref.pressure).max() < 1e-6
    assert _rel(got.rho, ref.density).max() < 1e-6
    assert _rel(got.a, ref.speed_of_sound).max() < 1e-6


def test_isa_matches_ambiance_isothermal_layer():
    alt = ALT_GRID[ALT_GRID > 11000.0]
    ref = _ambiance_at_geopotential(alt)
    got = isa(alt)
    assert _rel(got.Ts, ref.temperature).max() < 1e-6
    assert _rel(got.Ps, ref.pressure).max() < 1e-6
    assert _rel(got.rho, ref.density).max() < 1e-6
    assert _rel(got.a, ref.speed_of_sound).max() < 1e-6


def test_isa_standard_values():
    sl = isa(0.0)
    assert float(sl.Ts) == 288.15
    assert float(sl.Ps) == 101325.0
    assert float(sl.rho) == pytest.approx(1.225, rel=1e-7)
    assert float(sl.a) == pytest.approx(340.294, abs=1e-3)
    trop = isa(11000.0)
    assert float(trop.Ts) == pytest.approx(216.65, abs=1e-12)
    assert float(trop.Ps) == pytest.approx(22632.0, rel=2e-6)
    assert float(isa(20000.0).Ps) == pytest.approx(5474.87, rel=2e-6)


def test_isa_continuous_across_tropopause():
    # the only step is the standard's own five-digit rounding of the 11 km base pressure
    lo, hi = isa(11000.0 - 1e-6), isa(11000.0 + 1e-6)
    assert abs(float(lo.Ps / hi.Ps) - 1.0) < 2e-6
    assert abs(float(lo.Ts - hi.Ts)) < 1e-8


def test_isa_deviation_keeps_pressure_and_scales_density():
    alt = ALT_GRID
    std = isa(alt)
    for dT in (-40.0, -15.0, 10.0, 40.0):
        hot = isa(alt, dT)
        np.testing.assert_array_equal(hot.Ps, std.Ps)
        np.testing.assert_allclose(hot.Ts, std.Ts + dT, rtol=0, atol=1e-12)
        np.testing.assert_allclose(hot.rho, std.rho * std.Ts / hot.Ts, rtol=1e-13)
        np.testing.assert_allclose(hot.a, std.a * np.sqrt(hot.Ts / std.Ts), rtol=1e-13)


def test_isa_broadcasts():
    out = isa(jnp.array([0.0, 5000.0, 15000.0])[:, None], jnp.array([-10.0, 0.0, 20.0]))
    for leaf in (out.Ts, out.Ps, out.rho, out.a):
        assert leaf.shape == (3, 3)
    np.testing.assert_array_equal(out.Ps[:, 0], out.Ps[:, 2])


def test_isa_jit_vmap_grad():
    # Transformations are jitted: eager vmap/grad compile every primitive
    # separately and would dominate the run time.
    alt = jnp.linspace(0.0, 20000.0, 9)
    eager = isa(alt, 5.0)
    jitted = jax.jit(isa)(alt, 5.0)
    mapped = jax.jit(jax.vmap(isa, in_axes=(0, None)))(alt, 5.0)
    for a, b in zip(jax.tree.leaves(eager), jax.tree.leaves(jitted)):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    for a, b in zip(jax.tree.leaves(eager), jax.tree.leaves(mapped)):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    # Hydrostatics dp/dz = -rho g0 holds in both layers and at the join, where
    # the standard day's density is what the pressure integral used.
    dp = jax.jit(jax.vmap(jax.grad(lambda h: isa(h).Ps)))(alt)
    np.testing.assert_allclose(dp, -isa(alt).rho * atm.G0, rtol=1e-12)
    dT = jax.jit(jax.vmap(jax.grad(lambda h: isa(h).Ts)))(jnp.array([5000.0, 15000.0]))
    np.testing.assert_allclose(dT, [atm.LAPSE_RATE, 0.0], atol=1e-15)


def test_atmosphere_is_a_pytree():
    leaves, tree = jax.tree.flatten(isa(1000.0))
    assert len(leaves) == 4
    rebuilt = jax.tree.unflatten(tree, leaves)
    assert isinstance(rebuilt, atm.Atmosphere)
    with pytest.raises(AttributeError):
        rebuilt.Ts = 1.0


def test_geopotential_geometric_conversion_matches_ambiance():
    alt = np.linspace(0.0, 20000.0, 41)
    np.testing.assert_allclose(atm.geopotential_to_geometric(alt), AmbianceAtmosphere.geop2geom_height(alt), rtol=1e-14)
    z = atm.geopotential_to_geometric(alt)
    np.testing.assert_allclose(atm.geometric_to_geopotential(z), alt, rtol=1e-14, atol=1e-9)


# --- flight-condition checks ----------------------------------------------------


@pytest.mark.parametrize(
    "args, pattern",
    [
        ((21500.0, 0.5), r"^altitude 21500\.0 m \(70538 ft\) is above the atmosphere model's 20000 m ceiling$"),
        ((-10.0, 0.5), r"^altitude -10\.0 m \(-33 ft\) is below .* 0 m floor"),
        ((1000.0, -0.1), r"^Mach -0\.1 must be >= 0$"),
        ((1000.0, 1.2), r"^Mach 1\.2 is above 1\.0: this tool models subsonic flight$"),
        ((1000.0, 0.5, 45.0), r"^dT_isa 45\.0 K is outside the \+/-40 K range"),
        ((1000.0, 0.5, -40.5), r"^dT_isa -40\.5 K is outside"),
        ((float("nan"), 0.5), r"^altitude nan m is not a finite number$"),
        ((1000.0, float("inf")), r"^Mach inf is not a finite number$"),
    ],
)
def test_check_flight_condition_rejects_scalars(args, pattern):
    with pytest.raises(ValueError, match=pattern):
        check_flight_condition(*args)


def test_check_flight_condition_reports_first_offending_element():
    with pytest.raises(ValueError, match=r"^altitude\[2\] 25000\.0 m \(82021 ft\) is above"):
        check_flight_condition([0.0, 1000.0, 25000.0, 30000.0], 0.5)
    with pytest.raises(ValueError, match=r"^Mach\[1, 0\] 1\.5 is above 1\.0"):
        check_flight_condition(1000.0, np.array([[0.2, 0.3], [1.5, 2.0]]))
    with pytest.raises(ValueError, match=r"^dT_isa\[0\] -50\.0 K"):
        check_flight_condition(1000.0, 0.5, [-50.0, 10.0])


def test_check_flight_condition_accepts_envelope_edges():
    check_flight_condition(0.0, 0.0, -40.0)
    check_flight_condition(20000.0, 1.0, 40.0)
    check_flight_condition(ALT_GRID, 0.8, 0.0)
    check_flight_condition(jnp.array([0.0, 11000.0]), jnp.array([0.0, 0.8]), 15.0)


def test_check_flight_condition_rejects_days_below_the_gas_property_floor():
    with pytest.raises(ValueError, match=r"^static temperature 176\.65 K \(altitude 20000\.0 m, dT_isa -40\.0 K\) "
                                         r"is below the 200 K lower limit of the gas properties$"):
        check_flight_condition(20000.0, 0.8, -40.0)
    with pytest.raises(ValueError, match=r"^static temperature\[1\] 196\.65 K \(altitude 15000\.0 m"):
        check_flight_condition([5000.0, 15000.0], 0.5, [-40.0, -20.0])
    check_flight_condition(11000.0, 0.8, -16.65)  # exactly 200 K
    check_flight_condition(5000.0, 0.8, -40.0)  # cold days are fine lower down


def test_check_flight_condition_rejects_mismatched_shapes_and_tracers():
    with pytest.raises(ValueError, match="do not broadcast"):
        check_flight_condition([0.0, 1000.0, 2000.0], [0.1, 0.2])
    with pytest.raises(TypeError, match="must be a real number"):
        check_flight_condition("high", 0.5)
    with pytest.raises(TypeError, match="eager check"):
        jax.jit(lambda h: check_flight_condition(h, 0.5))(1000.0)


# --- units ----------------------------------------------------------------------


def test_unit_constants():
    assert units.FT == 0.3048
    assert units.LBF == pytest.approx(4.4482216152605, rel=1e-15)
    assert units.LBM == 0.45359237
    assert units.PSI == pytest.approx(6894.757293168361, rel=1e-14)
    assert units.RANKINE == 5.0 / 9.0
    assert units.HP == pytest.approx(745.69987, abs=1e-5)
    assert units.rpm_to_rad_s(60.0) == pytest.approx(2.0 * math.pi, rel=1e-15)
    # A 0.5 lbm/(lbf h) turbofan is 14.16 mg/(N s).
    assert units.tsfc_imperial_to_si(0.5) == pytest.approx(14.1627e-6, rel=1e-4)
    assert units.k_to_rankine(288.15) == pytest.approx(518.67, rel=1e-14)
    for to_si, from_si in [
        (units.ft_to_m, units.m_to_ft),
        (units.rankine_to_k, units.k_to_rankine),
        (units.psi_to_pa, units.pa_to_psi),
        (units.hp_to_w, units.w_to_hp),
        (units.rpm_to_rad_s, units.rad_s_to_rpm),
        (units.tsfc_imperial_to_si, units.tsfc_si_to_imperial),
    ]:
        assert from_si(to_si(3.7)) == pytest.approx(3.7, rel=1e-15)


def test_the_package_states_the_foot_once():
    # one definition of each unit (issue 19): every module takes the foot from units.py
    from pathlib import Path  # noqa: PLC0415

    src = Path(units.__file__).parent
    holders = [p.relative_to(src).as_posix() for p in src.rglob("*.py") if "0.3048" in p.read_text()]
    assert holders == ["units.py"]
    assert atm.FT is units.FT


# --- free stream -----------------------------------------------------------------

# dT_isa >= -15 K keeps the coldest point (20 km) above thermo's 200 K floor.
FT_ALT = np.linspace(0.0, 20000.0, 41)[:, None]
FT_DT = np.array([-15.0, 0.0, 20.0, 40.0])[None, :]
# One compilation serves every accuracy test on this grid (Mach is traced).
_flight_totals = jax.jit(flight_totals)


def _ideal(fs):
    """gamma at Ts [-], cp variation delta = |cp(Tt)-cp(Ts)|/cp(Ts) [-]."""
    g = np.asarray(thermo.gamma(fs.Ts, 0.0))
    cp_s, cp_t = np.asarray(thermo.cp(fs.Ts, 0.0)), np.asarray(thermo.cp(fs.Tt, 0.0))
    return g, np.abs(cp_t - cp_s) / cp_s


def test_troposphere_integrates_to_the_tropopause_pressure():
    # the lapse-rate layer's pressure at its top, against ambiance at 11 km geopotential
    ref = _ambiance_at_geopotential(np.array([11000.0]))
    assert atm.P_TROPOPAUSE == pytest.approx(float(ref.pressure[0]), rel=1e-6)
    assert atm.T_TROPOPAUSE == pytest.approx(float(ref.temperature[0]), rel=1e-9)


def test_flight_totals_default_to_the_standard_day():
    # no ISA deviation given: the statics are ambiance's standard atmosphere
    alt = np.array([0.0, 5000.0, 11000.0, 15000.0])
    fs = flight_totals(alt, 0.5)
    ref = _ambiance_at_geopotential(alt)
    assert _rel(fs.Ts, ref.temperature).max() < 1e-6
    assert _rel(fs.Ps, ref.pressure).max() < 1e-6


def test_flight_totals_at_rest_are_static():
    fs = _flight_totals(FT_ALT, 0.0, FT_DT)
    for leaf in jax.tree.leaves(fs):
        assert leaf.shape == (FT_ALT.size, FT_DT.size)
    # jit may fuse differently from eager isa, hence the last-bit tolerance.
    std = isa(FT_ALT, FT_DT)
    np.testing.assert_allclose(fs.Ts, std.Ts, rtol=1e-15)
    np.testing.assert_allclose(fs.Ps, std.Ps, rtol=1e-15)
    np.testing.assert_allclose(fs.rho, std.rho, rtol=1e-15)
    np.testing.assert_array_equal(fs.V, 0.0)
    np.testing.assert_allclose(fs.Tt, fs.Ts, rtol=1e-12)
    np.testing.assert_allclose(fs.Pt, fs.Ps, rtol=1e-12)


def test_flight_totals_are_consistent_with_thermo():
    fs = _flight_totals(FT_ALT, 0.75, FT_DT)
    R0 = thermo.R(0.0)
    np.testing.assert_allclose(fs.V, 0.75 * np.sqrt(thermo.gamma(fs.Ts, 0.0) * R0 * fs.Ts), rtol=1e-14)
    np.testing.assert_allclose(thermo.h(fs.Tt, 0.0) - thermo.h(fs.Ts, 0.0), fs.V**2 / 2, rtol=1e-10)
    np.testing.assert_allclose(thermo.T_isentropic(fs.Ts, 0.0, fs.Pt / fs.Ps), fs.Tt, rtol=1e-12)


@pytest.mark.parametrize("mach", [0.05, 0.1, 0.2, 0.3])
def test_total_temperature_matches_ideal_gas_at_low_mach(mach):
    # With V^2/2 = M^2 gamma R Ts / 2 and cp - cv = R, the ideal-gas rise
    # (gamma-1)/2 M^2 Ts is exactly V^2/(2 cp(Ts)), while the real gas gives
    # V^2/(2 cp_mean) over Ts..Tt. Air's cp rises monotonically here, so
    # cp_mean lies between cp(Ts) and cp(Tt) and the two rises differ by at most
    # delta = |cp(Tt) - cp(Ts)|/cp(Ts) relative (about delta/2 for a linear cp;
    # measured 0.50 delta, delta <= 4.2e-4 at M 0.3).
    fs = _flight_totals(FT_ALT, mach, FT_DT)
    T_span = np.linspace(float(fs.Ts.min()), float(fs.Tt.max()), 200)
    assert (np.diff(np.asarray(thermo.cp(T_span, 0.0))) > 0).all()
    g, delta = _ideal(fs)
    rise = np.asarray(fs.Tt - fs.Ts)
    rise_ideal = (g - 1.0) / 2.0 * mach**2 * np.asarray(fs.Ts)
    assert (np.abs(rise / rise_ideal - 1.0) <= delta + 1e-9).all()
    tt_ratio_err = np.abs(np.asarray(fs.Tt / fs.Ts) / (1.0 + (g - 1.0) / 2.0 * mach**2) - 1.0)
    assert (tt_ratio_err <= delta * rise_ideal / np.asarray(fs.Ts) + 1e-12).all()


def test_total_pressure_matches_isentropic_ideal_gas_at_mach_08():
    # For cp = cp(Ts) (1 + k (T - Ts)) the energy and entropy errors of the
    # constant-cp relation cancel to first order: expanding in k and
    # d = dT/Ts leaves ln(Pt/Ps) too small by delta * d / 6 relative, with
    # delta = k dT the cp variation (7.6e-5 at sea level, measured 6.0e-5).
    # Twice that estimate covers cp's curvature.
    mach = 0.8
    fs = _flight_totals(FT_ALT, mach, FT_DT)
    g, delta = _ideal(fs)
    ln_pr = np.log(np.asarray(fs.Pt / fs.Ps))
    ln_pr_ideal = g / (g - 1.0) * np.log1p((g - 1.0) / 2.0 * mach**2)
    d = np.asarray((fs.Tt - fs.Ts) / fs.Ts)
    err = np.abs(ln_pr / ln_pr_ideal - 1.0)
    assert (err <= delta * d / 3.0).all()
    pr_ideal = (1.0 + (g - 1.0) / 2.0 * mach**2) ** (g / (g - 1.0))
    assert np.abs(np.asarray(fs.Pt / fs.Ps) / pr_ideal - 1.0).max() < 3e-5


def test_flight_totals_vmap_grad():
    # Shapes (6,) x 3 match the central-difference evaluation below, so
    # _flight_totals compiles once for both.
    alt, mach, dT = jnp.linspace(0.0, 18000.0, 6), jnp.linspace(0.1, 0.9, 6), jnp.full(6, -5.0)
    batched = _flight_totals(alt, mach, dT)
    assert isinstance(batched, atm.FreeStream)
    mapped = jax.jit(jax.vmap(flight_totals))(alt, mach, dT)
    for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(mapped)):
        np.testing.assert_allclose(a, b, rtol=1e-13)

    # Derivatives run through thermo's custom-JVP inverse; check them against
    # central differences. dPt/d(dT_isa) is a cancellation (0.15 Pa/K of a
    # 60 kPa Pt), so its step is large enough to swamp the solver's 1e-12 K
    # jitter in Tt; 1e-6 then leaves an order of margin over the measured 5e-8.
    def fields(fs):
        return jnp.stack([fs.Tt, fs.Pt, fs.V])

    point = jnp.array([7000.0, 0.7, 12.0])
    steps = jnp.array([1e-1, 1e-5, 1e-2])
    exact = jax.jit(jax.jacfwd(lambda x: fields(flight_totals(x[0], x[1], x[2]))))(point)
    shifted = point + jnp.concatenate([jnp.diag(steps), -jnp.diag(steps)])
    vals = fields(_flight_totals(shifted[:, 0], shifted[:, 1], shifted[:, 2]))
    central = (vals[:, :3] - vals[:, 3:]) / (2.0 * steps)
    np.testing.assert_allclose(exact, central, rtol=1e-6)
