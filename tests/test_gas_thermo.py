"""Gas properties against Cantera 3.2 and against themselves (inverses, derivatives).

Two Cantera oracles, because Cantera ships no NASA 9-coefficient data for CO2 and H2O:

* "same data": a Cantera ideal gas whose species carry our NASA9 coefficients. It
  checks what the module computes from the data (mixture rules, composition, reference
  states, entropy terms, isentropic steps) to near rounding.
* Cantera's own data: nasa_gas.yaml (McBride, Gordon & Reno 1993, NASA TM-4513,
  7-coefficient fits) for the mixture, and airNASA9.yaml (the CEA 9-coefficient set)
  for N2 and O2. The 1993 and 2002 fits differ by up to 0.4 % in cp (CO2 near 1250 K),
  so the nasa_gas.yaml tolerances are those database differences, not 1e-4.
"""

import json
from importlib import resources

import cantera as ct
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.gas import thermo as th

T_GRID = np.linspace(200.0, 2500.0, 116)  # 20 K steps; 298.15 K is not on it
FAR_GRID = np.linspace(0.0, 0.05, 6)
R_CT = ct.gas_constant * 1e-3  # [J/mol/K]


def _json():
    return json.loads(resources.files("turboelectric.gas").joinpath("data/nasa9.json").read_text())


def _same_data_species():
    data = _json()
    out = []
    for name in th.SPECIES:
        sp = data["species"][name]
        yaml = {
            "name": name,
            "composition": {k: int(v) for k, v in sp["elements"].items()},
            "thermo": {
                "model": "NASA9",
                "reference-pressure": data["reference_pressure_Pa"],
                "temperature-ranges": [200.0, 1000.0, 6000.0],
                "data": sp["coeffs"],
            },
        }
        out.append(ct.Species.from_yaml(json.dumps(yaml)))
    return out


@pytest.fixture(scope="module")
def gas_same():
    return ct.Solution(thermo="ideal-gas", species=_same_data_species())


@pytest.fixture(scope="module")
def gas_nasa7():
    sp = {s.name: s for s in ct.Species.list_from_file("nasa_gas.yaml")}
    return ct.Solution(thermo="ideal-gas", species=[sp[n] for n in th.SPECIES])


def _mole_fractions(far):
    y = np.asarray(th.mass_fractions(far))
    mw = np.array([_json()["species"][s]["molar_mass_g_per_mol"] for s in th.SPECIES])
    n = y / mw
    return n / n.sum()


def _cantera_table(gas, far, X=None):
    """Cantera mixture values over T_GRID: dh, cp, s0 (all per kg), standard entropy.

    s0 is Cantera's mixture entropy with its mixing term -R sum X ln X removed and its
    pressure term taken back to the 1 bar standard state. nasa_gas.yaml is labelled with
    a 1 atm reference pressure, but its entropies are the TM-4513 1 bar values (N2:
    191.609 J/mol/K at 298.15 K, as in the 2002 tables), so it is evaluated at its own
    labelled reference pressure, where the pressure term vanishes.
    """
    y = np.asarray(th.mass_fractions(far))
    p = gas.reference_pressure
    if X is None:
        gas.TPY = th.T_REF, p, y
    else:
        gas.TPX = th.T_REF, p, X
    h_ref = gas.enthalpy_mass
    out = {"dh": [], "cp": [], "s0": []}
    for T in T_GRID:
        gas.TP = T, p
        x = gas.X[gas.X > 0]
        r_mix = ct.gas_constant / gas.mean_molecular_weight
        out["dh"].append(gas.enthalpy_mass - h_ref)
        out["cp"].append(gas.cp_mass)
        out["s0"].append(gas.entropy_mass + r_mix * np.sum(x * np.log(x)))
    return {k: np.array(v) for k, v in out.items()}


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b) / np.abs(b)))


# ---------------------------------------------------------------------------- data ---


def test_json_provenance_and_form():
    data = _json()
    for key in ("source", "reference", "form", "fields", "R_universal_J_per_mol_K",
                "atomic_weights_g_per_mol"):
        assert key in data
    assert "TP-2002-211556" in data["reference"]
    for name in th.SPECIES:
        sp = data["species"][name]
        assert sp["T_ranges_K"] == [[200.0, 1000.0], [1000.0, 6000.0]]
        assert [len(row) for row in sp["coeffs"]] == [9, 9]


@pytest.mark.parametrize("name,source", [("N2", "airNASA9.yaml"), ("O2", "airNASA9.yaml"),
                                         ("Ar", "nasa_gas.yaml")])
def test_species_data_match_cantera_nasa9(name, source):
    # Our extracted coefficients against an independent copy of the same database.
    ours = {s.name: s for s in _same_data_species()}[name].thermo
    ref = {s.name: s for s in ct.Species.list_from_file(source)}[name].thermo
    for T in T_GRID:
        assert ours.cp(T) == pytest.approx(ref.cp(T), rel=1e-6)
        dh_o, dh_r = ours.h(T) - ours.h(th.T_REF), ref.h(T) - ref.h(th.T_REF)
        assert dh_o == pytest.approx(dh_r, rel=1e-6, abs=1e-3)
        assert ours.s(T) == pytest.approx(ref.s(T), rel=1e-6)


# ------------------------------------------------------------------- composition ---


def test_air_composition_renormalised():
    x = _mole_fractions(0.0)
    ref = np.array([th.AIR_MOLE_FRACTIONS.get(s, 0.0) for s in th.SPECIES])
    np.testing.assert_allclose(x, ref / ref.sum(), rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("far", [0.0, 0.013, 0.05])
def test_mass_fractions_conserve_elements(far):
    data = _json()
    aw = data["atomic_weights_g_per_mol"]
    y = np.asarray(th.mass_fractions(far))
    assert y.sum() == pytest.approx(1.0, abs=1e-15)
    assert np.all(y >= 0.0)
    mw = np.array([data["species"][s]["molar_mass_g_per_mol"] for s in th.SPECIES])
    moles = (1.0 + far) * y / mw  # per gram of air
    atoms = {el: sum(moles[i] * data["species"][s]["elements"].get(el, 0.0)
                     for i, s in enumerate(th.SPECIES)) for el in ("C", "H", "O")}
    air = np.asarray(th.mass_fractions(0.0))
    atoms_air = {el: sum(air[i] / mw[i] * data["species"][s]["elements"].get(el, 0.0)
                         for i, s in enumerate(th.SPECIES)) for el in ("C", "H", "O")}
    n = th.FUEL_N_CARBON
    fuel_moles = far / (n * aw["C"] + 2 * n * aw["H"])
    assert atoms["C"] == pytest.approx(atoms_air["C"] + n * fuel_moles, rel=1e-13)
    assert atoms["H"] == pytest.approx(2 * n * fuel_moles, rel=1e-13, abs=1e-20)
    assert atoms["O"] == pytest.approx(atoms_air["O"], rel=1e-13)


def test_R_and_molar_mass_vs_cantera(gas_nasa7):
    for far in FAR_GRID:
        gas_nasa7.TPY = 300.0, ct.one_atm, np.asarray(th.mass_fractions(far))
        r_ct = ct.gas_constant / gas_nasa7.mean_molecular_weight
        # Cantera's atomic weights and CODATA 2018 R_u differ from CEA's by ~1e-5.
        assert float(th.R(far)) == pytest.approx(r_ct, rel=3e-5)
        assert float(th.molar_mass(far)) == pytest.approx(gas_nasa7.mean_molecular_weight * 1e-3,
                                                           rel=3e-5)
        assert float(th.R(far) * th.molar_mass(far)) == pytest.approx(th.R_UNIVERSAL, rel=1e-15)


# -------------------------------------------------------------------- properties ---


def test_h_is_zero_at_reference():
    assert np.all(np.asarray(th.h(th.T_REF, FAR_GRID)) == 0.0)
    assert float(th.h(298.15, 0.0)) == 0.0


def test_continuous_at_range_break():
    below, above = np.nextafter(1000.0, 0.0), 1000.0
    for f in (th.h, th.s0):
        lo, hi = np.asarray(f(below, FAR_GRID)), np.asarray(f(above, FAR_GRID))
        np.testing.assert_allclose(hi, lo, rtol=1e-13)


def test_mixture_vs_cantera_same_data(gas_same):
    # Molar and dimensionless so that molar masses and R_u conventions drop out.
    for far in FAR_GRID:
        ct_tab = _cantera_table(gas_same, far, X=_mole_fractions(far))
        m = float(th.molar_mass(far))
        scale = m / th.R_UNIVERSAL  # per kg -> per mol, / R
        m_ct = gas_same.mean_molecular_weight
        to_dimless = m_ct / ct.gas_constant
        assert _rel(th.cp(T_GRID, far) * scale, ct_tab["cp"] * to_dimless) < 1e-12
        assert _rel(th.h(T_GRID, far) * scale, ct_tab["dh"] * to_dimless) < 1e-7
        # h, s0: the upper range is shifted < 5e-8 RT to be continuous at 1000 K.
        assert _rel(th.s0(T_GRID, far) * scale, ct_tab["s0"] * to_dimless) < 1e-9


def test_mixture_vs_cantera_nasa_gas(gas_nasa7):
    # Tolerances: measured 1993-vs-2002 database spread (2.9e-3, 1.0e-3, 1.4e-4) + margin.
    worst = {"dh": 0.0, "cp": 0.0, "s0": 0.0}
    for far in FAR_GRID:
        ct_tab = _cantera_table(gas_nasa7, far)
        worst["dh"] = max(worst["dh"], _rel(th.h(T_GRID, far), ct_tab["dh"]))
        worst["cp"] = max(worst["cp"], _rel(th.cp(T_GRID, far), ct_tab["cp"]))
        worst["s0"] = max(worst["s0"], _rel(th.s0(T_GRID, far), ct_tab["s0"]))
    assert worst["cp"] < 4e-3, worst
    assert worst["dh"] < 1.5e-3, worst
    assert worst["s0"] < 2e-4, worst


def test_full_entropy_at_one_bar(gas_same):
    # Cantera's s at P = 1 bar includes -R sum X ln X; ours is s0 plus that term.
    for far in (0.0, 0.03):
        X = _mole_fractions(far)
        gas_same.TPX = 1500.0, 1.0e5, X
        x = X[X > 0]
        mix = -th.R_UNIVERSAL * np.sum(x * np.log(x))  # [J/mol/K]
        ours = float(th.s0(1500.0, far) * th.molar_mass(far)) + mix
        ours_ct_units = ours * R_CT / th.R_UNIVERSAL  # Cantera scales s/R by its R_u
        assert gas_same.entropy_mole * 1e-3 == pytest.approx(ours_ct_units, rel=1e-9)


def test_gamma_vs_cantera(gas_nasa7):
    gas_nasa7.TPY = 300.0, ct.one_atm, np.asarray(th.mass_fractions(0.0))
    assert float(th.gamma(300.0, 0.0)) == pytest.approx(gas_nasa7.cp / gas_nasa7.cv, rel=1e-4)
    assert float(th.gamma(300.0, 0.0)) == pytest.approx(1.40, abs=2e-3)


def test_broadcasting_shapes():
    T = jnp.linspace(300.0, 2000.0, 7)[:, None]
    far = jnp.linspace(0.0, 0.05, 3)[None, :]
    for f in (th.h, th.cp, th.s0, th.gamma):
        assert f(T, far).shape == (7, 3)
    assert th.T_from_h(th.h(T, far), far).shape == (7, 3)
    assert th.T_isentropic(T, far, 2.0).shape == (7, 3)
    assert th.mass_fractions(far).shape == (1, 3, 5)
    assert th.R(far).shape == (1, 3)


# ---------------------------------------------------------------------- inverses ---


def test_T_from_h_and_s0_invert():
    T = np.linspace(200.0, 2500.0, 2301)[:, None]
    far = FAR_GRID[None, :]
    T_h = np.asarray(jax.jit(th.T_from_h)(th.h(T, far), far))
    T_s = np.asarray(jax.jit(th.T_from_s0)(th.s0(T, far), far))
    assert np.max(np.abs(T_h - T)) < 1e-9
    assert np.max(np.abs(T_s - T)) < 1e-9


def test_T_isentropic_vs_cantera(gas_same, gas_nasa7):
    for far in (0.0, 0.025, 0.05):
        for T1, PR in ((288.15, 30.0), (800.0, 1.0 / 12.0), (1700.0, 0.2), (400.0, 1.0)):
            P1 = 1.0e5
            T2 = float(th.T_isentropic(T1, far, PR))
            # same data: 1e-8 covers the 1000 K continuity shift of s0 (~2e-6 K there).
            for gas, tol in ((gas_same, 1e-8), (gas_nasa7, 2e-3)):
                # By mole fractions: Cantera's molar masses would shift X by ~1e-5.
                gas.TPX = T1, P1, _mole_fractions(far)
                gas.SP = gas.entropy_mass, P1 * PR
                assert T2 == pytest.approx(gas.T, rel=tol)
    assert float(th.T_isentropic(600.0, 0.02, 1.0)) == pytest.approx(600.0, abs=1e-9)


# ------------------------------------------------------------------- derivatives ---


@pytest.mark.parametrize("T,far", [(250.0, 0.0), (999.9, 0.02), (1000.0, 0.05), (2400.0, 0.037)])
def test_T_from_h_gradients(T, far):
    h = th.h(T, far)
    dT_dh, dT_dfar = jax.grad(th.T_from_h, argnums=(0, 1))(h, far)
    c = float(th.cp(T, far))
    # cp jumps by ~2e-9 at the 1000 K break in the published fits; T_from_h(h(1000))
    # may land on either side of it.
    assert float(dT_dh) == pytest.approx(1.0 / c, rel=1e-8)
    eps_h, eps_f = 10.0, 1e-6
    fd_h = (th.T_from_h(h + eps_h, far) - th.T_from_h(h - eps_h, far)) / (2 * eps_h)
    assert float(dT_dh) == pytest.approx(float(fd_h), rel=1e-7)
    # Central differences also at FAR = 0: the formulas extend smoothly below it.
    fd_f = (th.T_from_h(h, far + eps_f) - th.T_from_h(h, far - eps_f)) / (2 * eps_f)
    assert float(dT_dfar) == pytest.approx(float(fd_f), rel=1e-6)
    dh_dfar = jax.grad(th.h, argnums=1)(T, far)
    assert float(dT_dfar) == pytest.approx(-float(dh_dfar) / c, rel=1e-8)
    # Second derivative: d2T/dh2 = -cp'/cp^3.
    d2 = jax.grad(jax.grad(th.T_from_h))(h, far)
    assert float(d2) == pytest.approx(-float(jax.grad(th.cp)(T, far)) / c**3, rel=1e-9)


def test_T_from_s0_and_isentropic_gradients():
    T, far = 900.0, 0.015
    s = th.s0(T, far)
    dT_ds, dT_df = jax.grad(th.T_from_s0, argnums=(0, 1))(s, far)
    assert float(dT_ds) == pytest.approx(T / float(th.cp(T, far)), rel=1e-12)
    eps = 1e-6
    fd_f = (th.T_from_s0(s, far + eps) - th.T_from_s0(s, far - eps)) / (2 * eps)
    assert float(dT_df) == pytest.approx(float(fd_f), rel=1e-6)
    g = jax.grad(th.T_isentropic, argnums=(0, 1, 2))(400.0, far, 3.0)
    for i, step in enumerate((1e-3, 1e-6, 1e-5)):
        args_p = [400.0, far, 3.0]
        args_m = [400.0, far, 3.0]
        args_p[i] += step
        args_m[i] -= step
        fd = (th.T_isentropic(*args_p) - th.T_isentropic(*args_m)) / (2 * step)
        assert float(g[i]) == pytest.approx(float(fd), rel=1e-6)


def test_jit_vmap_jacfwd_agree():
    hs = th.h(jnp.linspace(300.0, 2200.0, 9), 0.02)
    far = jnp.full(9, 0.02)
    T_v = jax.jit(jax.vmap(th.T_from_h))(hs, far)
    np.testing.assert_allclose(T_v, th.T_from_h(hs, far), rtol=0, atol=1e-12)
    J = jax.jacfwd(th.T_from_h)(hs, far)
    np.testing.assert_allclose(jnp.diag(J), 1.0 / th.cp(T_v, far), rtol=1e-12)
    assert float(jnp.max(jnp.abs(J - jnp.diag(jnp.diag(J))))) == 0.0
    g_rev = jax.vmap(jax.grad(th.T_from_h, argnums=1))(hs, far)
    g_fwd = jax.vmap(jax.jacfwd(th.T_from_h, argnums=1))(hs, far)
    np.testing.assert_allclose(g_rev, g_fwd, rtol=1e-13)


# ------------------------------------------------------------------- check_state ---


def test_check_state_accepts_range():
    th.check_state(np.array([200.0, 2500.0]), np.array([0.0, 0.05]), where="anywhere")
    th.check_state(1000.0, 0.02)


def test_check_state_messages():
    with pytest.raises(ValueError, match=r"^T = 2612\.0 K at burner exit is outside the "
                                         r"gas-property range 200-2500 K$"):
        th.check_state(2612.0, 0.03, where="burner exit")
    with pytest.raises(ValueError, match=r"T = 150\.0 K is outside"):
        th.check_state(np.array([300.0, 150.0, 400.0]), 0.0)
    with pytest.raises(ValueError, match=r"FAR = 0\.06 at HPT inlet .* 0-0\.05"):
        th.check_state(1500.0, 0.06, where="HPT inlet")
    with pytest.raises(ValueError, match=r"FAR = -0\.001"):
        th.check_state(1500.0, -0.001)
    with pytest.raises(ValueError, match=r"T = nan K"):
        th.check_state(float("nan"), 0.0)
    # of several values outside, the one farthest outside: 100 K is 100 K below, 2510 K 10 K above
    with pytest.raises(ValueError, match=r"^T = 100\.0 K is outside"):
        th.check_state(np.array([2510.0, 100.0, 300.0]), 0.0)
    with pytest.raises(ValueError, match=r"^T = 2700\.0 K is outside"):
        th.check_state(np.array([190.0, 2700.0]), 0.0)


def test_check_state_refuses_tracers():
    with pytest.raises(TypeError, match="eager"):
        jax.jit(lambda T: th.check_state(T, 0.0))(300.0)


def test_flow_station_corrected_flow_and_air_part():
    # the standard-day corrected flow W·sqrt(Tt/288.15 K)/(Pt/101,325 Pa), and the air part
    # of a stream carrying fuel W/(1 + FAR): the definitions maps and nozzles are read with
    from turboelectric.gas.station import FlowStation

    st = FlowStation.from_WTP(10.0, 400.0, 2.0e5, 0.02)
    assert float(st.Wc()) == pytest.approx(10.0 * np.sqrt(400.0 / 288.15) / (2.0e5 / 101325.0), rel=1e-12)
    assert float(st.Wc(T_ref=400.0, P_ref=2.0e5)) == pytest.approx(10.0, rel=1e-12)
    assert float(st.W_air) == pytest.approx(10.0 / 1.02, rel=1e-12)
