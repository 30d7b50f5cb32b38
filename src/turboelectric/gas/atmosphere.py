"""ISA standard atmosphere and free-stream flight conditions.

The atmosphere is the ICAO / ISO 2533 standard atmosphere up to 20 km
geopotential altitude: a -6.5 K/km troposphere to the 11 km tropopause and an
isothermal layer above it. Altitudes are geopotential; convert geometric
(tape-measure) heights with :func:`geometric_to_geopotential`. At the flight
altitudes of interest the difference is small (0.3 % at 20 km) but not
negligible at the accuracy the engine model is validated to.

Two gas models meet here on purpose:

* the atmosphere (``isa``) uses the ISA's own dry-air constants, R = 287.05287
  J/(kg K) and gamma = 1.4, because those define the standard and any other
  choice would shift the tabulated pressures and densities;
* the free-stream totals (``flight_totals``) use the real-gas air of
  :mod:`turboelectric.gas.thermo`, so that the inlet sees stagnation conditions
  consistent with the enthalpy and entropy the rest of the cycle is built on.
  Its R(0) differs from the ISA value by 4e-6 relative and its gamma from 1.4
  by up to 1e-3 over 200-330 K (speeds of sound by up to 5e-4): negligible for
  the atmosphere, but mixing the two inside the cycle would show as a small
  enthalpy imbalance.

``isa`` and ``flight_totals`` are pure JAX (jit, vmap and grad safe, and they
broadcast their arguments). They do not validate their inputs, which cannot be
done under tracing; call :func:`check_flight_condition` at the API edge.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import InputError, LimitError
from turboelectric.gas import thermo
from turboelectric.units import FT


# ISO 2533 / ICAO 1993 primary constants.
G0 = 9.80665
"""Standard acceleration of gravity [m/s^2]."""
R_AIR = 287.05287
"""Specific gas constant of ISA dry air [J/(kg K)]."""
GAMMA_AIR = 1.4
"""Ratio of specific heats the ISA uses for the speed of sound [-]."""
T0 = 288.15
"""Sea-level standard temperature [K]."""
P0 = 101325.0
"""Sea-level standard pressure [Pa]."""
LAPSE_RATE = -0.0065
"""Troposphere temperature gradient [K/m] (geopotential)."""
H_TROPOPAUSE = 11000.0
"""Geopotential altitude of the tropopause [m]."""
EARTH_RADIUS = 6356766.0
"""Nominal Earth radius ISO 2533 uses to relate geopotential and geometric height [m]."""

T_TROPOPAUSE = T0 + LAPSE_RATE * H_TROPOPAUSE
"""Standard temperature of the isothermal layer [K] (216.65 K)."""
_PRESSURE_EXPONENT = -G0 / (LAPSE_RATE * R_AIR)
P_TROPOPAUSE = P0 * (T_TROPOPAUSE / T0) ** _PRESSURE_EXPONENT
"""Troposphere pressure at the tropopause [Pa] (22632.04 Pa, integrated)."""
P_ISOTHERMAL_BASE = 22632.0
"""Base pressure of the isothermal layer [Pa]: the standard's published Table D value
(ICAO Doc 7488, five digits), which is what ISA tables and tools agree on above 11 km. It
sits 1.8e-6 below the integrated troposphere value, a 0.04 Pa step at 11 km; altitude is
never a Newton unknown here, so the step costs nothing and keeps us on the standard."""

# Flight envelope enforced at the API edge.
ALT_MIN = 0.0
"""Lowest accepted geopotential altitude [m]."""
ALT_MAX = 20000.0
"""Ceiling of the atmosphere model [m]: above it the ISA warms at 1 K/km, not modelled."""
MACH_MAX = 1.0
"""Highest accepted flight Mach number [-]: the inlet and nozzle models are subsonic."""
DT_ISA_MAX = 40.0
"""Largest accepted |ISA deviation| [K], covering hot- and cold-day design cases."""


@dataclasses.dataclass(frozen=True)
class Atmosphere:
    """Static state of the ambient air.

    Attributes:
        Ts: static temperature [K]
        Ps: static pressure [Pa]
        rho: density [kg/m^3]
        a: speed of sound [m/s], ISA ideal gas with gamma = 1.4
    """

    Ts: jax.Array
    Ps: jax.Array
    rho: jax.Array
    a: jax.Array


jax.tree_util.register_dataclass(Atmosphere, data_fields=["Ts", "Ps", "rho", "a"], meta_fields=[])


@dataclasses.dataclass(frozen=True)
class FreeStream:
    """Free-stream static and total conditions seen by the aircraft.

    Attributes:
        Ts: static temperature [K]
        Ps: static pressure [Pa]
        Tt: total temperature [K], real-gas air
        Pt: total pressure [Pa], real-gas isentropic stagnation
        V: flight speed [m/s]
        rho: static density [kg/m^3] (ISA)
        mach: flight Mach number [-]
    """

    Ts: jax.Array
    Ps: jax.Array
    Tt: jax.Array
    Pt: jax.Array
    V: jax.Array
    rho: jax.Array
    mach: jax.Array


jax.tree_util.register_dataclass(
    FreeStream, data_fields=["Ts", "Ps", "Tt", "Pt", "V", "rho", "mach"], meta_fields=[]
)


def geometric_to_geopotential(z_m):
    """Geopotential altitude [m] of a geometric height z_m [m] (ISO 2533, r = 6356766 m)."""
    return EARTH_RADIUS * z_m / (EARTH_RADIUS + z_m)


def geopotential_to_geometric(alt_m):
    """Geometric height [m] of a geopotential altitude alt_m [m] (ISO 2533, r = 6356766 m)."""
    return EARTH_RADIUS * alt_m / (EARTH_RADIUS - alt_m)


@jax.jit
def isa(alt_m, dT_isa=0.0) -> Atmosphere:
    """ISA atmosphere at a geopotential altitude, optionally on a non-standard day.

    Args:
        alt_m: geopotential (pressure) altitude [m], 0 to 20000 m; broadcasts.
        dT_isa: ISA deviation [K], added to the standard temperature at the same
            pressure altitude; broadcasts.

    Returns:
        Atmosphere with Ts = T_std(alt) + dT_isa [K], Ps = P_std(alt) [Pa]
        (unchanged by dT_isa: the deviation defines a hot or cold day at a given
        pressure altitude), rho = Ps / (R_air Ts) [kg/m^3] and
        a = sqrt(1.4 R_air Ts) [m/s], the ISA's ideal-gas speed of sound.

    Outside 0-20 km the troposphere lapse continues below sea level and the
    isothermal layer continues above 20 km; neither is ISA, which is why
    :func:`check_flight_condition` rejects them. The layers are joined through
    min/max rather than a branch so both stay finite everywhere and gradients
    never pick up a NaN from the unused layer.
    """
    alt = jnp.asarray(alt_m, dtype=float)
    dT = jnp.asarray(dT_isa, dtype=float)
    alt_trop = jnp.minimum(alt, H_TROPOPAUSE)
    alt_strat = jnp.maximum(alt - H_TROPOPAUSE, 0.0)
    T_std = T0 + LAPSE_RATE * alt_trop
    P_trop = P0 * (T_std / T0) ** _PRESSURE_EXPONENT
    P_strat = P_ISOTHERMAL_BASE * jnp.exp(-G0 * alt_strat / (R_AIR * T_TROPOPAUSE))
    Ps = jnp.where(alt <= H_TROPOPAUSE, P_trop, P_strat)
    Ts, Ps = jnp.broadcast_arrays(T_std + dT, Ps)
    rho = Ps / (R_AIR * Ts)
    a = jnp.sqrt(GAMMA_AIR * R_AIR * Ts)
    return Atmosphere(Ts=Ts, Ps=Ps, rho=rho, a=a)


def _first_offender(values: np.ndarray, bad: np.ndarray) -> tuple[str, float]:
    """Index suffix ("" for scalars, "[i, j]" for arrays) and value of the first bad element."""
    if values.ndim == 0:
        return "", float(values)
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    return "[" + ", ".join(str(i) for i in index) + "]", float(values[index])


def _as_checked_array(name: str, value, unit: str) -> np.ndarray:
    if isinstance(value, jax.core.Tracer):
        raise TypeError(
            f"{name} is a traced JAX value: check_flight_condition is an eager check for "
            "the API edge; call it before jit/vmap/grad, not inside"
        )
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a real number or array of real numbers, got {value!r}") from err
    bad = ~np.isfinite(arr)
    if bad.any():
        idx, v = _first_offender(arr, bad)
        raise InputError(f"{name}{idx} {v}{unit} is not a finite number")
    return arr


def check_flight_condition(alt_m, mach, dT_isa=0.0) -> None:
    """Reject flight conditions outside the models' validity, naming the culprit.

    Args:
        alt_m: geopotential altitude [m], must lie in 0-20000 m.
        mach: flight Mach number [-], must lie in 0-1.
        dT_isa: ISA deviation [K], |dT_isa| <= 40 K.

    The static temperature T_std(alt) + dT_isa must also stay at or above the
    gas properties' 200 K floor (thermo.T_MIN), which rules out the colder
    half of the +/-40 K range between 11 and 20 km.

    Scalars and arrays are accepted; the three must broadcast together. For
    arrays the message reports the first offending element and its index.

    Raises:
        InputError (a ValueError): an input is non-finite or the shapes do not
            broadcast; LimitError (an InputError) for a value out of range.
        TypeError: an input is not numeric, or is a JAX tracer (this check is
            eager: it cannot run under jit).
    """
    alt = _as_checked_array("altitude", alt_m, " m")
    mn = _as_checked_array("Mach", mach, "")
    dT = _as_checked_array("dT_isa", dT_isa, " K")
    try:
        np.broadcast_shapes(alt.shape, mn.shape, dT.shape)
    except ValueError as err:
        raise InputError(
            f"altitude shape {alt.shape}, Mach shape {mn.shape} and dT_isa shape "
            f"{dT.shape} do not broadcast together"
        ) from err

    # Checked in this order so the message is about the first input a user
    # would look at, not whichever numpy happened to flag.
    checks = (
        (alt, alt > ALT_MAX,
         lambda i, v: f"altitude{i} {v} m ({v / FT:.0f} ft) is above the atmosphere "
                      f"model's {ALT_MAX:.0f} m ceiling"),
        (alt, alt < ALT_MIN,
         lambda i, v: f"altitude{i} {v} m ({v / FT:.0f} ft) is below the atmosphere "
                      f"model's {ALT_MIN:.0f} m floor (sea level)"),
        (mn, mn < 0.0, lambda i, v: f"Mach{i} {v} must be >= 0"),
        (mn, mn > MACH_MAX,
         lambda i, v: f"Mach{i} {v} is above {MACH_MAX}: this tool models subsonic flight"),
        (dT, np.abs(dT) > DT_ISA_MAX,
         lambda i, v: f"dT_isa{i} {v} K is outside the +/-{DT_ISA_MAX:.0f} K range of "
                      "ISA deviations the tool accepts"),
    )
    for values, bad, message in checks:
        if bad.any():
            raise LimitError(message(*_first_offender(values, bad)))

    # A cold day in the isothermal layer (dT_isa < -16.65 K) falls below the
    # range of the NASA polynomials behind flight_totals, so the gas, not the
    # atmosphere, sets this limit.
    shape = np.broadcast_shapes(alt.shape, mn.shape, dT.shape)
    alt_b, dT_b = np.broadcast_to(alt, shape), np.broadcast_to(dT, shape)
    Ts = np.asarray(isa(alt_b, dT_b).Ts)
    cold = Ts < thermo.T_MIN - 1e-9  # [K] so that a day exactly at the floor passes
    if cold.any():
        idx, T_bad = _first_offender(Ts, cold)
        where = tuple(int(i) for i in np.argwhere(cold)[0])
        raise LimitError(
            f"static temperature{idx} {T_bad:.2f} K (altitude {float(alt_b[where])} m, "
            f"dT_isa {float(dT_b[where])} K) is below the {thermo.T_MIN:.0f} K lower "
            "limit of the gas properties"
        )


@jax.jit
def flight_totals(alt_m, mach, dT_isa=0.0) -> FreeStream:
    """Free-stream static and total conditions at a flight condition.

    Args:
        alt_m: geopotential (pressure) altitude [m]; broadcasts.
        mach: flight Mach number [-]; broadcasts.
        dT_isa: ISA deviation [K]; broadcasts.

    Returns:
        FreeStream, every field broadcast to the common shape. Ts, Ps and rho
        come from :func:`isa` (ISA constants). The flow uses the real-gas air of
        :mod:`turboelectric.gas.thermo` (FAR = 0): V = mach * a with
        a = sqrt(gamma(Ts) R Ts) [m/s]; Tt [K] from the energy balance
        h(Tt) = h(Ts) + V^2/2; Pt [Pa] from isentropic stagnation,
        s0(Tt) - s0(Ts) = R ln(Pt/Ps).

    The speed of sound here is thermo's, not the ISA's sqrt(1.4 R_air Ts): a
    Mach number is a statement about the flow, and the flow is thermo's gas, so
    Tt and Pt are exactly consistent with the enthalpy and entropy the engine
    stations use. The two speeds of sound differ by up to 5e-4 relative.

    No input checks (this runs under jit); call :func:`check_flight_condition`
    first. Below thermo's 200 K floor the property polynomials extrapolate.
    """
    amb = isa(alt_m, dT_isa)
    Ts, Ps, rho, mach = jnp.broadcast_arrays(amb.Ts, amb.Ps, amb.rho, jnp.asarray(mach, dtype=float))
    R_gas = thermo.R(0.0)
    V = mach * jnp.sqrt(thermo.gamma(Ts, 0.0) * R_gas * Ts)
    Tt = thermo.T_from_h(thermo.h(Ts, 0.0) + 0.5 * V**2, 0.0)
    Pt = Ps * jnp.exp((thermo.s0(Tt, 0.0) - thermo.s0(Ts, 0.0)) / R_gas)
    return FreeStream(Ts=Ts, Ps=Ps, Tt=Tt, Pt=Pt, V=V, rho=rho, mach=mach)
