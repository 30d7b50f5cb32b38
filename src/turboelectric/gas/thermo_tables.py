"""The working fluid's data, in numpy at import: its constants, the NASA Glenn
9-coefficient polynomials of its species (data/nasa9.json), and the coefficient tables
of a mixture built from them (air, and the change per unit x = FAR/(1+FAR)).

Why the tables have the form they have is told in `turboelectric.gas.thermo`.
"""

from __future__ import annotations

import json
from importlib import resources
from math import comb

import numpy as np

# underscore names are the tables the property and inverse modules evaluate
__all__ = ["SPECIES", "FUEL_N_CARBON", "AIR_MOLE_FRACTIONS", "T_REF", "P_REF", "T_MIN", "T_MAX", "FAR_MAX",
           "R_UNIVERSAL", "_T_MID", "_MW", "_Y_AIR_NP", "_DY_FUEL_NP", "_H_MIX_NP", "_S_MIX_NP", "_h_np",
           "_s_np", "_np_mix"]

SPECIES = ("N2", "O2", "Ar", "CO2", "H2O")
FUEL_N_CARBON = 12
AIR_MOLE_FRACTIONS = {"N2": 0.78084, "O2": 0.209476, "Ar": 0.00934, "CO2": 0.000314}

T_REF = 298.15  # [K] zero of h
P_REF = 1.0e5  # [Pa] standard-state pressure of s0
T_MIN, T_MAX = 200.0, 2500.0  # [K] range check_state accepts
FAR_MAX = 0.05  # [-] always lean: stoichiometric C12H24/air is 0.068
_T_MID = 1000.0  # [K] break between the two polynomial ranges


def _load():
    text = resources.files("turboelectric.gas").joinpath("data/nasa9.json").read_text()
    data = json.loads(text)
    r_u = float(data["R_universal_J_per_mol_K"])
    aw = data["atomic_weights_g_per_mol"]
    mw = np.array([data["species"][s]["molar_mass_g_per_mol"] for s in SPECIES]) * 1e-3
    raw = np.array([data["species"][s]["coeffs"] for s in SPECIES], dtype=np.float64)
    for s in SPECIES:
        if data["species"][s]["T_ranges_K"] != [[200.0, _T_MID], [_T_MID, 6000.0]]:
            raise ValueError(f"nasa9.json: {s} does not use the 200/1000/6000 K ranges")
    return r_u, aw, mw, raw


R_UNIVERSAL, _ATOMIC_WEIGHTS, _MW, _RAW = _load()  # [J/mol/K], [g/mol], [kg/mol], (5,2,9)


def _np_s_R(a, T):
    return (-a[..., 0] / T**2 / 2 - a[..., 1] / T + a[..., 2] * np.log(T) + a[..., 3] * T
            + a[..., 4] * T**2 / 2 + a[..., 5] * T**3 / 3 + a[..., 6] * T**4 / 4 + a[..., 8])


def _compositions():
    x_air = np.array([AIR_MOLE_FRACTIONS.get(s, 0.0) for s in SPECIES])
    x_air /= x_air.sum()
    y_air = x_air * _MW / np.dot(x_air, _MW)
    n = FUEL_N_CARBON
    m_fuel = n * (_ATOMIC_WEIGHTS["C"] + 2.0 * _ATOMIC_WEIGHTS["H"]) * 1e-3
    moles = {"O2": -1.5 * n, "CO2": float(n), "H2O": float(n)}
    dy_fuel = np.array([moles.get(s, 0.0) for s in SPECIES]) * _MW / m_fuel
    # Products minus consumed O2 must weigh exactly one kilogram of fuel.
    assert abs(dy_fuel.sum() - 1.0) < 1e-12
    return y_air, dy_fuel


_Y_AIR_NP, _DY_FUEL_NP = _compositions()


def _h_np(tab, T):
    d = T - T_REF
    poly = sum(tab[..., 1 + k] * d**k for k in range(1, 6))
    return tab[..., 0] * d / (T * T_REF) + tab[..., 1] * np.log1p(d / T_REF) + poly + tab[..., 7]


def _s_np(tab, T):
    return (-0.5 * tab[..., 0] / T**2 - tab[..., 1] / T + tab[..., 2] * np.log(T)
            + tab[..., 3] * T + tab[..., 4] * T**2 / 2 + tab[..., 5] * T**3 / 3
            + tab[..., 6] * T**4 / 4 + tab[..., 7])


def _species_tables():
    """Per-species mass-specific tables, each (5 species, 2 ranges, 8).

    h table [c0, c1, e1..e5, K]: h = c0*d/(T*T_REF) + c1*ln(1 + d/T_REF)
    + sum_k e_k d^k + K, d = T - T_REF. This is H(T) - H(T_REF) of the NASA form with
    its polynomial part re-expanded about T_REF, so h(T_REF) is exactly 0 in floating
    point and b1 (the heat of formation) never enters. cp = dh/dT from the same numbers.
    s table [c0, c1, c2, c3..c6, b2]: the NASA S/R form times R_u/M.
    """
    a = _RAW * (R_UNIVERSAL / _MW)[:, None, None]
    # Polynomial part of H in powers of T: a3 T + a4 T^2/2 + ... + a7 T^5/5.
    p = np.zeros(a.shape[:2] + (6,))
    for m in range(1, 6):
        p[..., m] = a[..., m + 1] / m
    e = np.zeros_like(p)
    for k in range(1, 6):
        e[..., k] = sum(p[..., m] * comb(m, k) * T_REF ** (m - k) for m in range(k, 6))
    h_tab = np.concatenate([a[..., :2], e[..., 1:], np.zeros(a.shape[:2] + (1,))], axis=-1)
    # Offset of the upper range: its own H(T_REF) - H_lo(T_REF) would be the published
    # value; this one makes h exactly continuous at 1000 K instead (differs < 5e-8 RT).
    h_tab[:, 1, 7] = _h_np(h_tab[:, 0], _T_MID) - _h_np(h_tab[:, 1], _T_MID)
    s_tab = np.concatenate([a[..., :7], a[..., 8:9]], axis=-1)
    s_tab[:, 1, 7] += (_np_s_R(_RAW[:, 0], _T_MID) - _np_s_R(_RAW[:, 1], _T_MID)) * R_UNIVERSAL / _MW
    return h_tab, s_tab


def _mix_tables(tab):
    air = np.einsum("i,ikc->kc", _Y_AIR_NP, tab)
    return air, np.einsum("i,ikc->kc", _DY_FUEL_NP, tab) - air


def _np_mix(evaluate, tables, T, FAR):
    # Import-time numpy twin of the JAX path: eager jnp would compile every op (seconds).
    air, delta = tables
    k = (T >= _T_MID).astype(int)
    x = (FAR / (1.0 + FAR))[..., None]
    return evaluate(air[k] + x * delta[k], T)


# Mixture tables (2 ranges, 8): air, and the change per unit x of the fuel increment.
_H_SPEC, _S_SPEC = _species_tables()
_H_MIX_NP = _mix_tables(_H_SPEC)
_S_MIX_NP = _mix_tables(_S_SPEC)
