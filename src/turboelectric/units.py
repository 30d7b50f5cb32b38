"""Unit conversions for the API edges.

The model works in SI throughout; these constants convert the imperial and
engineering units in which engine decks, STARC-ABL data and pilots' numbers are
usually quoted. Each constant is the SI value of one of the named unit, so
``x_si = x_imperial * CONSTANT`` and ``x_imperial = x_si / CONSTANT``.

The definitions are the exact ones of the 1959 international yard and pound
agreement, so derived constants are computed from them rather than rounded.
The helpers are plain multiplications and work on floats, NumPy and JAX arrays.
"""

import math

FT = 0.3048
"""One international foot [m]."""

INCH = FT / 12.0
"""One inch [m]."""

LBM = 0.45359237
"""One pound mass [kg]."""

G0 = 9.80665
"""Standard acceleration of gravity [m/s^2]; defines the pound force."""

LBF = LBM * G0
"""One pound force [N] (= 4.4482216152605 N)."""

PSI = LBF / INCH**2
"""One pound force per square inch [Pa] (= 6894.757... Pa)."""

RANKINE = 5.0 / 9.0
"""One degree Rankine as a temperature ratio [K/°R]; absolute scales, so no offset."""

HP = 550.0 * FT * LBF
"""One mechanical horsepower, 550 ft lbf/s [W] (= 745.69987 W)."""

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute [rad/s]."""

RAD_S_TO_RPM = 1.0 / RPM
"""Revolutions per minute in one rad/s [rpm per rad/s]: the factor the tables multiply by."""

HOUR = 3600.0
"""One hour [s]."""

TSFC_IMPERIAL = LBM / (LBF * HOUR)
"""One lbm/(lbf h) of thrust-specific fuel consumption [kg/(N s)] (= 2.8325e-5)."""


def ft_to_m(x_ft):
    """Length or altitude from feet [ft] to metres [m]."""
    return x_ft * FT


def m_to_ft(x_m):
    """Length or altitude from metres [m] to feet [ft]."""
    return x_m / FT


def rankine_to_k(t_r):
    """Absolute temperature from degrees Rankine [°R] to kelvin [K]."""
    return t_r * RANKINE


def k_to_rankine(t_k):
    """Absolute temperature from kelvin [K] to degrees Rankine [°R]."""
    return t_k / RANKINE


def psi_to_pa(p_psi):
    """Pressure from pounds force per square inch [psi] to pascal [Pa]."""
    return p_psi * PSI


def pa_to_psi(p_pa):
    """Pressure from pascal [Pa] to pounds force per square inch [psi]."""
    return p_pa / PSI


def hp_to_w(p_hp):
    """Power from mechanical horsepower [hp] to watts [W]."""
    return p_hp * HP


def w_to_hp(p_w):
    """Power from watts [W] to mechanical horsepower [hp]."""
    return p_w / HP


def rpm_to_rad_s(n_rpm):
    """Shaft speed from revolutions per minute [rpm] to angular velocity [rad/s]."""
    return n_rpm * RPM


def rad_s_to_rpm(omega):
    """Shaft speed from angular velocity [rad/s] to revolutions per minute [rpm]."""
    return omega / RPM


def tsfc_imperial_to_si(tsfc):
    """Thrust-specific fuel consumption from [lbm/(lbf h)] to [kg/(N s)]."""
    return tsfc * TSFC_IMPERIAL


def tsfc_si_to_imperial(tsfc):
    """Thrust-specific fuel consumption from [kg/(N s)] to [lbm/(lbf h)]."""
    return tsfc / TSFC_IMPERIAL
