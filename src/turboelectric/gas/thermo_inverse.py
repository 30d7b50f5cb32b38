"""The working fluid's inverse solves in JAX: the temperature of a given enthalpy or
standard-state entropy, and of an isentropic change of pressure, with exact derivatives.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.gas.thermo_properties import R, _f64, _h_cp, _s_cp, _x, s0
from turboelectric.gas.thermo_tables import _H_MIX_NP, _S_MIX_NP, FAR_MAX, T_REF, _h_np, _np_mix, _s_np

__all__ = ["T_from_h", "T_from_s0", "T_isentropic"]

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

