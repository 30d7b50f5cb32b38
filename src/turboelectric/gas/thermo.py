"""Ideal-gas properties of air and lean kerosene combustion products, in JAX.

The working fluid is a frozen-composition ideal-gas mixture fixed by one number, the
fuel-air ratio FAR [kg fuel / kg air], 0 <= FAR <= 0.05. It is dry air plus the
complete lean combustion products of a kerosene-type fuel CnH2n:

    CnH2n + 1.5 n O2 -> n CO2 + n H2O,     n = FUEL_N_CARBON = 12 (C12H24).

Dry air is N2 0.78084, O2 0.209476, Ar 0.00934, CO2 0.000314 by mole. These sum to
0.99997 (neon, helium, ... are left out), so they are renormalised to 1.

Species properties are the NASA Glenn 9-coefficient polynomials of McBride, Zehe &
Gordon, NASA/TP-2002-211556 (the CEA database), ranges 200-1000 K and 1000-6000 K,
read from data/nasa9.json (written by tools/extract_nasa9.py). Enthalpy is
evaluated as H(T) - H(298.15 K) with the polynomial re-expanded about 298.15 K, so:

* h is the sensible enthalpy of every species, exactly 0.0 at T_REF = 298.15 K; with
  fuel entering at 298.15 K a burner balance with the lower heating value (water as
  vapour) at 298.15 K is exact: W_out*h_out = W_in*h_in + Wf*LHV*eta;
* the upper range's constant is set so that h is continuous at 1000 K, and b2 of the
  upper range is shifted likewise for s0. The published fits jump there by < 5e-8 RT
  (~1e-7 K worth of enthalpy): small, but it leaves values of h that no T reaches.

Every mass-specific property is linear in the mass fractions, and the mass fractions
are affine in x = FAR/(1+FAR). So each property is stored as two coefficient tables,
air and the change per unit x (from a kilogram of fuel's products, less the oxygen they
used), and a mixture evaluates a single polynomial: cheap inside engine Jacobians.

All functions are pure JAX (jit, vmap, grad), broadcast T against FAR and run in
float64; each is jitted itself, so an eager call is one dispatch. Only check_state is
eager Python, meant for the API edge.
"""

from __future__ import annotations

import json
from importlib import resources
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import LimitError

__all__ = [
    "SPECIES",
    "FUEL_N_CARBON",
    "AIR_MOLE_FRACTIONS",
    "T_REF",
    "P_REF",
    "T_MIN",
    "T_MAX",
    "FAR_MAX",
    "R_UNIVERSAL",
    "mass_fractions",
    "molar_mass",
    "R",
    "cp",
    "h",
    "s0",
    "gamma",
    "T_from_h",
    "T_from_s0",
    "T_isentropic",
    "check_state",
]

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

# Mass fractions: Y = (Y_AIR + FAR*DY_FUEL)/(1 + FAR) = Y_AIR + x*(DY_FUEL - Y_AIR).
_Y_AIR = jnp.asarray(_Y_AIR_NP)
_DY_FUEL = jnp.asarray(_DY_FUEL_NP)
_INV_M_AIR = float(np.sum(_Y_AIR_NP / _MW))  # [mol/kg]
_INV_M_DELTA = float(np.sum(_DY_FUEL_NP / _MW)) - _INV_M_AIR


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
_INV_T_REF = 1.0 / T_REF  # XLA keeps x/const as a true division


def _f64(v):
    return jnp.asarray(v, dtype=jnp.float64)


def _x(FAR):
    return FAR / (1.0 + FAR)


def _coeffs(tables, T, FAR):
    """Mixture coefficients at the polynomial range of each T, from the numpy tables.

    One select over the eight coefficients together: indexing a JAX table coefficient by
    coefficient put two selects and four slices per coefficient into every compiled
    plant (about 70 thermodynamic evaluations per GTF residual), which the compiler then
    had to fold away again.
    """
    air, delta = tables
    hi = (T >= _T_MID)[..., None]
    x = _x(FAR)[..., None]
    c = jnp.where(hi, air[1] + x * delta[1], air[0] + x * delta[0])
    return [c[..., k] for k in range(air.shape[1])]


def _h_cp(T, FAR):
    c = _coeffs(_H_MIX_NP, T, FAR)
    inv_T = 1.0 / T
    d = T - T_REF
    poly = d * (c[2] + d * (c[3] + d * (c[4] + d * (c[5] + d * c[6]))))
    dpoly = c[2] + d * (2.0 * c[3] + d * (3.0 * c[4] + d * (4.0 * c[5] + d * 5.0 * c[6])))
    h_val = c[0] * d * inv_T * _INV_T_REF + c[1] * jnp.log1p(d * _INV_T_REF) + poly + c[7]
    cp_val = c[0] * inv_T**2 + c[1] * inv_T + dpoly
    return h_val, cp_val


def _s_of(c, T, inv_T, ln_T):
    poly = T * (c[3] + T * (c[4] / 2 + T * (c[5] / 3 + T * (c[6] / 4))))
    return -0.5 * c[0] * inv_T**2 - c[1] * inv_T + c[2] * ln_T + poly + c[7]


def _s_cp(T, FAR, ln_T=None):
    # cp from the s table: same NASA numbers as the h table, without the re-expansion.
    # ln_T may be passed in: the f64 logarithm costs more than the rest together on CPU.
    c = _coeffs(_S_MIX_NP, T, FAR)
    inv_T = 1.0 / T
    if ln_T is None:
        ln_T = jnp.log(T)
    cp_val = c[0] * inv_T**2 + c[1] * inv_T + c[2] + T * (c[3] + T * (c[4] + T * (c[5] + T * c[6])))
    return _s_of(c, T, inv_T, ln_T), cp_val


@jax.jit
def mass_fractions(FAR):
    """Species mass fractions [-] in the order of SPECIES, shape FAR.shape + (5,).

    FAR: fuel-air ratio [kg fuel/kg air].
    """
    x = _x(_f64(FAR))[..., None]
    return _Y_AIR + x * (_DY_FUEL - _Y_AIR)


@jax.jit
def molar_mass(FAR):
    """Mixture molar mass [kg/mol]. FAR: fuel-air ratio [kg fuel/kg air]."""
    return 1.0 / (_INV_M_AIR + _x(_f64(FAR)) * _INV_M_DELTA)


@jax.jit
def R(FAR):
    """Specific gas constant R_u/M [J/kg/K]. FAR: fuel-air ratio [kg fuel/kg air]."""
    return R_UNIVERSAL * (_INV_M_AIR + _x(_f64(FAR)) * _INV_M_DELTA)


@jax.jit
def cp(T, FAR):
    """Specific heat at constant pressure [J/kg/K].

    T: temperature [K]; FAR: fuel-air ratio [kg fuel/kg air]; broadcast together.
    """
    T, FAR = _f64(T), _f64(FAR)
    return _h_cp(T, FAR)[1]


@jax.jit
def h(T, FAR):
    """Sensible specific enthalpy [J/kg], zero at T_REF = 298.15 K for every FAR.

    T: temperature [K]; FAR: fuel-air ratio [kg fuel/kg air]; broadcast together.
    Heats of formation are left out, so fuel energy enters through its lower heating
    value at 298.15 K: W_out*h_out = W_in*h_in + Wf*LHV*eta.
    """
    T, FAR = _f64(T), _f64(FAR)
    return _h_cp(T, FAR)[0]


@jax.jit
def s0(T, FAR):
    """Standard-state mixture entropy sum_i Y_i s_i°(T) at P_REF = 1 bar [J/kg/K].

    T: temperature [K]; FAR: fuel-air ratio [kg fuel/kg air]; broadcast together.
    The entropy of the mixture at pressure P [Pa] is
    s0 - R*ln(P/P_REF) - (R_u/M)*sum_i X_i ln X_i; the mixing term is constant for a
    frozen composition, so it is left out: it cancels in every isentropic step and in
    every entropy difference at fixed FAR.
    """
    T, FAR = _f64(T), _f64(FAR)
    return _s_cp(T, FAR)[0]


@jax.jit
def gamma(T, FAR):
    """Ratio of specific heats cp/cv [-]. T [K]; FAR [kg fuel/kg air]."""
    T, FAR = _f64(T), _f64(FAR)
    c = cp(T, FAR)
    return c / (c - R(FAR))


# ---------------------------------------------------------------------------------------
# Inverses. A fitted polynomial guess (< 1 K off) and a fixed number of Newton steps:
# Newton's error contracts as e -> (cp'/2cp) e^2 with cp'/2cp ~ 1e-4 /K, so 1 K becomes
# 1e-4 K, then rounding (~1e-12 K), in two steps. The iterations are invisible to
# autodiff: jax.custom_jvp gives dT = (dh - dh/dFAR dFAR)/cp at the converged T, exact
# to every order because the rule calls the solver itself for T.
# ---------------------------------------------------------------------------------------

_N_NEWTON = 2
_GUESS_T = (150.0, 3000.0)  # [K] guess fit interval, wider than T_MIN..T_MAX
_GUESS_SPLIT = 1000.0  # [K] the guess is two fits, each overlapping the other by 100 K
_T_CLIP = (50.0, 6000.0)  # [K] keeps iterates finite for any input under jit
_H_SCALE = 1.0e6  # [J/kg] keeps the guess's powers of u near 1
_S_SCALE = 1.0e3  # [J/kg/K]
_GUESS_DEG = 4  # in u; quadratic in x


def _s0_ref(FAR):
    # s0(T_REF, FAR) is affine in x; the T_from_s0 guess fits s0 - s0_ref.
    return _S_REF_AIR + _x(FAR) * _S_REF_DELTA


_S_REF_AIR = float(_s_np(_S_MIX_NP[0][0], T_REF))
_S_REF_DELTA = float(_s_np(_S_MIX_NP[1][0], T_REF))


def _u_h(T, FAR):
    return _np_mix(_h_np, _H_MIX_NP, T, FAR) / _H_SCALE


def _u_s(T, FAR):
    return (_np_mix(_s_np, _S_MIX_NP, T, FAR) - _s0_ref(FAR)) / _S_SCALE


def _fit_piece(u_of, target_of, T_lo, T_hi):
    TT, FF = np.meshgrid(np.linspace(T_lo, T_hi, 800), np.linspace(0.0, FAR_MAX, 11))
    u = u_of(TT, FF)
    X = FF / (1.0 + FF)
    cols = [u**i * X**j for j in range(3) for i in range(_GUESS_DEG + 1)]
    A = np.stack([c.ravel() for c in cols], axis=1)
    coef, *_ = np.linalg.lstsq(A, target_of(TT).ravel(), rcond=None)
    return coef.reshape(3, _GUESS_DEG + 1)  # [power of x, power of u]


def _fit_guess(u_of, target_of):
    lo = _fit_piece(u_of, target_of, _GUESS_T[0], _GUESS_SPLIT + 100.0)
    hi = _fit_piece(u_of, target_of, _GUESS_SPLIT - 100.0, _GUESS_T[1])
    split = float(u_of(np.array(_GUESS_SPLIT), np.array(0.5 * FAR_MAX)))
    return np.stack([lo, hi]), split


_GUESS_H = _fit_guess(_u_h, lambda T: T)
_GUESS_S = _fit_guess(_u_s, np.log)


def _guess(table, u, FAR):
    coef, split = table
    hi = (u >= split)[..., None]
    x = _x(FAR)[..., None]
    # the quadratic in x first, all five powers of u at once (one select, few slices)
    b = jnp.where(hi, coef[1, 0] + x * (coef[1, 1] + x * coef[1, 2]), coef[0, 0] + x * (coef[0, 1] + x * coef[0, 2]))
    out = b[..., _GUESS_DEG]
    for i in range(_GUESS_DEG - 1, -1, -1):
        out = out * u + b[..., i]
    return out


def _solve_h(h_t, FAR):
    T = jnp.clip(_guess(_GUESS_H, h_t / _H_SCALE, FAR), *_T_CLIP)
    for _ in range(_N_NEWTON):
        hv, c = _h_cp(T, FAR)
        T = jnp.clip(T - (hv - h_t) / c, *_T_CLIP)
    return T


def _solve_s0(s_t, FAR):
    # Newton in ln T: ds0/dlnT = cp, and s0 is nearly linear in ln T.
    ln_clip = tuple(np.log(_T_CLIP))
    lnT = jnp.clip(_guess(_GUESS_S, (s_t - _s0_ref(FAR)) / _S_SCALE, FAR), *ln_clip)
    for _ in range(_N_NEWTON):
        sv, c = _s_cp(jnp.exp(lnT), FAR, lnT)
        lnT = jnp.clip(lnT - (sv - s_t) / c, *ln_clip)
    return jnp.exp(lnT)


def _is_zero(t):
    return type(t) is jax.custom_derivatives.SymbolicZero


@jax.custom_jvp
def _T_from_h(h_t, FAR):
    return _solve_h(h_t, FAR)


def _T_from_h_jvp(primals, tangents):
    h_t, FAR = primals
    dh, dF = tangents
    T = _T_from_h(h_t, FAR)
    c = _h_cp(T, FAR)[1]
    dT = jnp.zeros_like(T)
    if not _is_zero(dh):
        dT = dT + dh / c
    if not _is_zero(dF):
        dT = dT - jax.jvp(lambda F: _h_cp(T, F)[0], (FAR,), (dF,))[1] / c
    return T, dT


_T_from_h.defjvp(_T_from_h_jvp, symbolic_zeros=True)


@jax.custom_jvp
def _T_from_s0(s_t, FAR):
    return _solve_s0(s_t, FAR)


def _T_from_s0_jvp(primals, tangents):
    s_t, FAR = primals
    ds, dF = tangents
    T = _T_from_s0(s_t, FAR)
    dTds = T / _s_cp(T, FAR)[1]  # ds0/dT = cp/T
    dT = jnp.zeros_like(T)
    if not _is_zero(ds):
        dT = dT + ds * dTds
    if not _is_zero(dF):
        dT = dT - jax.jvp(lambda F: _s_cp(T, F)[0], (FAR,), (dF,))[1] * dTds
    return T, dT


_T_from_s0.defjvp(_T_from_s0_jvp, symbolic_zeros=True)


@jax.jit
def T_from_h(h, FAR):
    """Temperature [K] at which the sensible enthalpy equals h [J/kg].

    FAR: fuel-air ratio [kg fuel/kg air]; broadcast against h. Converged to rounding
    (~1e-12 K) for 150-3000 K. Derivatives are exact: dT/dh = 1/cp [K kg/J],
    dT/dFAR = -(dh/dFAR)/cp [K].
    """
    h_t, FAR = jnp.broadcast_arrays(_f64(h), _f64(FAR))
    return _T_from_h(h_t, FAR)


@jax.jit
def T_from_s0(s0, FAR):
    """Temperature [K] at which the standard-state entropy equals s0 [J/kg/K].

    FAR: fuel-air ratio [kg fuel/kg air]; broadcast against s0. Converged to rounding
    for 150-3000 K; exact derivatives dT/ds0 = T/cp [K^2 kg/J],
    dT/dFAR = -(ds0/dFAR) T/cp [K].
    """
    s_t, FAR = jnp.broadcast_arrays(_f64(s0), _f64(FAR))
    return _T_from_s0(s_t, FAR)


@jax.jit
def T_isentropic(T1, FAR, PR):
    """Temperature [K] after an isentropic change of pressure by the ratio PR = P2/P1 [-].

    T1: start temperature [K]; FAR: fuel-air ratio [kg fuel/kg air]. Solves
    s0(T2) = s0(T1) + R*ln(PR); the mixing term of the entropy cancels.
    """
    T1, FAR, PR = _f64(T1), _f64(FAR), _f64(PR)
    return T_from_s0(s0(T1, FAR) + R(FAR) * jnp.log(PR), FAR)


def _worst(v, lo, hi):
    bad = ~((v >= lo) & (v <= hi))  # NaN counts as bad
    if not bad.any():
        return None
    vb = v[bad]
    # Report the value farthest outside; NaN first, as it is the least recoverable.
    if np.isnan(vb).any():
        return float("nan")
    return float(vb[np.argmax(np.maximum(lo - vb, vb - hi))])


def check_state(T, FAR, where=""):
    """Raise LimitError if T [K] or FAR [kg fuel/kg air] is outside the property range.

    Eager Python for the API edge (not for use under jit). Limits: T_MIN..T_MAX
    = 200..2500 K, 0..FAR_MAX = 0..0.05. `where` names the station in the message,
    e.g. "T = 2612.0 K at burner exit is outside the gas-property range 200-2500 K".
    """
    try:
        T_np = np.asarray(T, dtype=np.float64).ravel()
        F_np = np.asarray(FAR, dtype=np.float64).ravel()
    except jax.errors.TracerArrayConversionError as exc:
        raise TypeError("check_state is an eager check; call it outside jit/vmap/grad") from exc
    at = f" at {where}" if where else ""
    bad = _worst(T_np, T_MIN, T_MAX)
    if bad is not None:
        raise LimitError(f"T = {bad} K{at} is outside the gas-property range "
                         f"{T_MIN:g}-{T_MAX:g} K")
    bad = _worst(F_np, 0.0, FAR_MAX)
    if bad is not None:
        raise LimitError(f"FAR = {bad}{at} is outside the gas-property range "
                         f"0-{FAR_MAX:g} (kg fuel/kg air)")
