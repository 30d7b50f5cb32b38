"""The flight envelope of the studies: 66 flight conditions × 11 power settings = 726 points.

*assumed* (the paper's Fig. 5 is not in its text, SPEC §3.1): a single-aisle envelope from
sea level to 40,000 ft and Mach 0 to 0.85, with the usual lower Mach numbers at low
altitude (speed limit near 340 kt below 10,000 ft) and higher ones at altitude; the cruise
box (35,000–37,500 ft, M 0.72–0.80) is on the grid. Power settings are corrected-fan-speed
targets from idle to maximum until the PLA schedule exists.

The same points as a grid, for tables scheduled on them (the PWLM, the control schedules):
altitude rows (n_alt,), each with its own six Mach numbers (n_alt, n_mach), and power
settings ascending (n_power,). `to_grid` / `from_grid` move a per-point array between the
flat envelope order and that grid; `corner_weights` interpolates on it: linear in power,
linear in Mach within each of the two bracketing altitude rows, linear in altitude between
them (eight grid points, weights summing to one; at a grid node one weight is exactly 1);
outside the grid the nearest edge is held, never extrapolated.
"""

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.units import FT


# altitude [ft] → six Mach numbers
_FLIGHT_CONDITIONS_FT = {
    0: (0.0, 0.10, 0.20, 0.30, 0.40, 0.50),
    2_500: (0.10, 0.20, 0.30, 0.40, 0.50, 0.55),
    5_000: (0.15, 0.25, 0.35, 0.45, 0.55, 0.60),
    10_000: (0.25, 0.35, 0.45, 0.55, 0.60, 0.65),
    15_000: (0.30, 0.40, 0.50, 0.60, 0.65, 0.70),
    20_000: (0.35, 0.45, 0.55, 0.65, 0.70, 0.75),
    25_000: (0.40, 0.50, 0.60, 0.70, 0.75, 0.80),
    30_000: (0.45, 0.55, 0.65, 0.72, 0.78, 0.82),
    35_000: (0.55, 0.65, 0.72, 0.75, 0.78, 0.80),
    37_500: (0.60, 0.70, 0.75, 0.78, 0.80, 0.85),
    40_000: (0.65, 0.70, 0.75, 0.78, 0.80, 0.85),
}

# corrected fan speed targets, % of the design (top-of-climb) value, idle → maximum
POWER_SETTINGS_NFC_PCT = np.linspace(60.0, 100.0, 11)


def flight_conditions() -> tuple[np.ndarray, np.ndarray]:
    """The 66 (altitude [m], Mach [-]) flight conditions."""
    alt = [a * FT for a, machs in _FLIGHT_CONDITIONS_FT.items() for _ in machs]
    mach = [m for machs in _FLIGHT_CONDITIONS_FT.values() for m in machs]
    return np.asarray(alt, float), np.asarray(mach, float)


def envelope_points() -> dict[str, np.ndarray]:
    """The 726 operating points as flat arrays: alt_m [m], mach [-], nfc_pct [%], ordered
    flight condition by flight condition, power settings from maximum down to idle."""
    alt, mach = flight_conditions()
    nfc = POWER_SETTINGS_NFC_PCT[::-1]
    return {"alt_m": np.repeat(alt, nfc.size), "mach": np.repeat(mach, nfc.size),
            "nfc_pct": np.tile(nfc, alt.size)}


def grid_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The envelope as a grid: altitude rows alt_m (n_alt,) [m], their Mach numbers
    (n_alt, n_mach) [-], power settings nfc_pct (n_power,) ascending [% of design Nfc]."""
    alt, mach = flight_conditions()
    alts = np.unique(alt)
    return alts, mach.reshape(alts.size, -1), POWER_SETTINGS_NFC_PCT.copy()


def to_grid(v):
    """A per-point array with leading axis in `envelope_points` order (726, ...) reshaped to
    (n_alt, n_mach, n_power, ...) with power ascending."""
    alts, mach, nfc = grid_axes()
    shape = jnp.shape(v)
    # envelope order: altitude rows, Mach within a row, power from maximum down: flip power
    return jnp.reshape(v, mach.shape + (nfc.size,) + shape[1:])[:, :, ::-1]


def from_grid(v):
    """Inverse of `to_grid`: (n_alt, n_mach, n_power, ...) back to envelope order (726, ...)."""
    shape = jnp.shape(v)
    return jnp.reshape(jnp.asarray(v)[:, :, ::-1], (-1,) + shape[3:])


@jax.jit
def bracket(grid, q):
    """Index i of the cell [grid[i], grid[i+1]] around q and the weight of grid[i+1] [-],
    clipped so that a query outside the grid holds the edge value."""
    # compare-all: a grid of a dozen nodes is one vector compare; the default binary search
    # is a while loop, which on XLA:CPU costs microseconds per lookup inside a time loop
    i = jnp.clip(jnp.searchsorted(grid, q, method="compare_all") - 1, 0, grid.shape[0] - 2)
    w = jnp.clip((q - grid[i]) / (grid[i + 1] - grid[i]), 0.0, 1.0)
    return i, w


@jax.jit
def flight_condition_weights(alt_grid, mach_grid, alt_m, mach):
    """The four (alt row, Mach) grid indices around a flight condition, shape (4, 2), and
    their weights (4,); edges held (see the module notes)."""
    ia, wa = bracket(alt_grid, alt_m)
    idx, wts = [], []
    for da, fa in ((0, 1.0 - wa), (1, wa)):
        im, wm = bracket(mach_grid[ia + da], mach)
        for dm, fm in ((0, 1.0 - wm), (1, wm)):
            idx.append(jnp.stack([ia + da, im + dm]))
            wts.append(fa * fm)
    return jnp.stack(idx), jnp.stack(wts)


@jax.jit
def corner_weights(alt_grid, mach_grid, power_grid, alt_m, mach, power_pct):
    """The eight (alt row, Mach, power) grid indices around a query, shape (8, 3), and their
    weights (8,); edges held (see the module notes)."""
    fc_idx, fc_w = flight_condition_weights(alt_grid, mach_grid, alt_m, mach)
    ip, wp = bracket(power_grid, power_pct)
    idx, wts = [], []
    for k in range(4):
        for dp, fp in ((0, 1.0 - wp), (1, wp)):
            idx.append(jnp.concatenate([fc_idx[k], jnp.atleast_1d(ip + dp)]))
            wts.append(fc_w[k] * fp)
    return jnp.stack(idx), jnp.stack(wts)


def outside_envelope(alt_m: float, mach: float, nfc_pct: float | None = None) -> str | None:
    """Why a point lies outside the 726-point envelope (None when it is inside): above or
    below its altitudes, outside the Mach range flown at its altitude (interpolated
    between the altitude rows), or a power setting outside its corrected-fan-speed range.
    Eager, for messages at the API edge."""
    alts, machs, nfc = grid_axes()
    alt_ft = alt_m / FT
    if not alts[0] <= alt_m <= alts[-1]:
        return f"altitude {alt_ft:,.0f} ft is outside the envelope's {alts[0] / FT:,.0f}..{alts[-1] / FT:,.0f} ft"
    lo, hi = np.interp(alt_m, alts, machs[:, 0]), np.interp(alt_m, alts, machs[:, -1])
    if not lo - 1e-9 <= mach <= hi + 1e-9:
        return f"Mach {mach:g} is outside the envelope's Mach {lo:.2f}..{hi:.2f} at {alt_ft:,.0f} ft"
    if nfc_pct is not None and not nfc[0] - 1e-9 <= nfc_pct <= nfc[-1] + 1e-9:
        return f"Nfc {nfc_pct:g} % is outside the envelope's power settings {nfc[0]:g}..{nfc[-1]:g} %"
    return None
