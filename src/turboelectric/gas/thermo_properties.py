"""The working fluid's properties in JAX: mass fractions, molar mass, R, cp, h, s0 and
gamma of a mixture at T and FAR, each a polynomial of the mixture tables of
`thermo_tables` (the physics is told in `turboelectric.gas.thermo`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.gas.thermo_tables import (
    _DY_FUEL_NP,
    _H_MIX_NP,
    _MW,
    _S_MIX_NP,
    _T_MID,
    _Y_AIR_NP,
    R_UNIVERSAL,
    T_REF,
)

# underscore names are the kernels the inverse solves of thermo_inverse evaluate
__all__ = ["mass_fractions", "molar_mass", "R", "cp", "h", "s0", "gamma", "_f64", "_h_cp", "_s_cp", "_x"]

# Mass fractions: Y = (Y_AIR + FAR*DY_FUEL)/(1 + FAR) = Y_AIR + x*(DY_FUEL - Y_AIR).
_Y_AIR = jnp.asarray(_Y_AIR_NP)
_DY_FUEL = jnp.asarray(_DY_FUEL_NP)
_INV_M_AIR = float(np.sum(_Y_AIR_NP / _MW))  # [mol/kg]
_INV_M_DELTA = float(np.sum(_DY_FUEL_NP / _MW)) - _INV_M_AIR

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
