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

thermo.py is the public face of the gas properties; the parts live beside it, one job
each: the data and the mixture tables (thermo_tables, numpy at import), the properties
(thermo_properties), the inverse solves (thermo_inverse). The range check is here.
"""

from __future__ import annotations

import jax
import numpy as np

from turboelectric.errors import LimitError
from turboelectric.gas.thermo_inverse import T_from_h, T_from_s0, T_isentropic
from turboelectric.gas.thermo_properties import R, cp, gamma, h, mass_fractions, molar_mass, s0
from turboelectric.gas.thermo_tables import (
    AIR_MOLE_FRACTIONS,
    FAR_MAX,
    FUEL_N_CARBON,
    P_REF,
    R_UNIVERSAL,
    SPECIES,
    T_MAX,
    T_MIN,
    T_REF,
)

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
