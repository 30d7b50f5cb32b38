"""Working-fluid properties: air and lean kerosene combustion products.

gas/ is the lowest layer of turboelectric and imports nothing from the layers above it
(maps, components, ...). thermo.py is the face of the frozen-composition ideal-gas mixture
as a function of temperature and fuel-air ratio, on NASA Glenn 9-coefficient polynomials
stored in data/nasa9.json: its tables (thermo_tables.py), properties
(thermo_properties.py) and inverse solves (thermo_inverse.py).
"""

from turboelectric.gas.thermo import (
    FAR_MAX,
    FUEL_N_CARBON,
    P_REF,
    SPECIES,
    T_MAX,
    T_MIN,
    T_REF,
    R,
    T_from_h,
    T_from_s0,
    T_isentropic,
    check_state,
    cp,
    gamma,
    h,
    mass_fractions,
    molar_mass,
    s0,
)

__all__ = [
    "FAR_MAX",
    "FUEL_N_CARBON",
    "P_REF",
    "SPECIES",
    "T_MAX",
    "T_MIN",
    "T_REF",
    "R",
    "T_from_h",
    "T_from_s0",
    "T_isentropic",
    "check_state",
    "cp",
    "gamma",
    "h",
    "mass_fractions",
    "molar_mass",
    "s0",
]
