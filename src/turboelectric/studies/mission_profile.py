"""The mission's waypoint table: reading and checking it (a user's table is refused with
its row and column), the time grid the mission is flown on (the controller's step around
fast lever moves, a coarser one elsewhere: the reasons are `studies.mission`'s notes) and
the closed loop's profile from it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import DT, Profile
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, check_pla
from turboelectric.errors import InputError
from turboelectric.studies.tables import TableError, read_table
from turboelectric.systems.envelope import flight_conditions
from turboelectric.units import FT

__all__ = ["COLUMNS", "DT_COARSE", "FAST_LEVER_DEG_S", "FINE_WINDOW_S", "PROFILE_FILE", "ProfileError", "Waypoints",
           "mission_profile", "phase_at", "read_waypoints", "sample_times"]

PROFILE_FILE = Path(__file__).parent / "data" / "mission_900nmi.csv"
COLUMNS = ("t_s", "alt_ft", "mach", "PLA_deg", "GTF_PLA_offset_deg", "tailfan_PLA_offset_deg", "phase")
DT_COARSE = 0.05
FINE_WINDOW_S = 30.0
FAST_LEVER_DEG_S = 1.0

@dataclass(frozen=True)
class Waypoints:
    """The mission table in SI: t_s [s], alt_m [m], mach [-], pla_deg, offset_gtf_deg,
    offset_tailfan_deg [deg] (the optimized case's), phase (name of the segment starting
    at each row)."""

    t_s: np.ndarray
    alt_m: np.ndarray
    mach: np.ndarray
    pla_deg: np.ndarray
    offset_gtf_deg: np.ndarray
    offset_tailfan_deg: np.ndarray
    phase: tuple[str, ...]


class ProfileError(InputError):
    """A mission table that cannot be flown as written (the message names row and column)."""


def read_waypoints(path: Path | str = PROFILE_FILE) -> Waypoints:
    """Read and check a mission table (CSV; lines starting with '#' are comments).

    Read as studies.tables reads (a byte-order mark and spaces after commas are fine).
    Checked, each error naming the file, the line in it, the column and the text written
    there: the header holds exactly COLUMNS; numbers parse and are finite; times start at
    0 and increase strictly; altitude within 0..40,000 ft and Mach within 0..0.85 (the
    envelope the controller is scheduled on); PLA and PLA + offset within the lever's
    51..80°."""
    try:
        table = read_table(path, "mission profile")
    except TableError as err:
        raise ProfileError(str(err)) from None
    path = table.path
    missing = [c for c in COLUMNS if c not in table.columns]
    extra = [c for c in table.columns if c not in COLUMNS]
    if missing or extra:
        raise ProfileError(f"mission profile {path}: header must be {','.join(COLUMNS)}"
                           + (f"; missing {', '.join(missing)}" if missing else "")
                           + (f"; unknown {', '.join(extra)}" if extra else ""))
    data = {c: [] for c in COLUMNS}
    for row in table.rows:
        for c in COLUMNS:
            if c == "phase":
                data[c].append(row.fields[c])
                continue
            try:
                data[c].append(table.number(row, c))
            except TableError as err:
                raise ProfileError(f"mission profile {err}") from None
    if len(data["t_s"]) < 2:
        raise ProfileError(f"mission profile {path}: needs at least two rows, has {len(data['t_s'])}")
    a = {c: np.asarray(v, float) for c, v in data.items() if c != "phase"}
    alt_max_ft = float(flight_conditions()[0].max() / FT)
    mach_max = float(flight_conditions()[1].max())

    def bad(column, mask, limit):
        if mask.any():
            row = table.rows[int(np.flatnonzero(mask)[0])]
            raise ProfileError(f"mission profile {table.where(row, column)}: {row.fields[column]} {limit}")

    bad("t_s", (np.arange(a["t_s"].size) == 0) & (a["t_s"][0] != 0.0), "must be 0 (the mission starts at its first row)")
    bad("t_s", np.concatenate([[False], np.diff(a["t_s"]) <= 0.0]), "does not increase on the row before")
    bad("alt_ft", (a["alt_ft"] < 0.0) | (a["alt_ft"] > alt_max_ft),
        f"ft is outside the envelope's 0..{alt_max_ft:,.0f} ft")
    bad("mach", (a["mach"] < 0.0) | (a["mach"] > mach_max), f"is outside the envelope's Mach 0..{mach_max:g}")
    lever = f"deg is outside the power lever's {PLA_IDLE_DEG:g}..{PLA_MAX_DEG:g}°"
    bad("PLA_deg", (a["PLA_deg"] < PLA_IDLE_DEG) | (a["PLA_deg"] > PLA_MAX_DEG), lever)
    for off in ("GTF_PLA_offset_deg", "tailfan_PLA_offset_deg"):
        total = a["PLA_deg"] + a[off]
        bad(off, (total < PLA_IDLE_DEG - 1e-9) | (total > PLA_MAX_DEG + 1e-9),
            f"deg puts PLA + offset outside the power lever's {PLA_IDLE_DEG:g}..{PLA_MAX_DEG:g}°")
    return Waypoints(t_s=a["t_s"], alt_m=a["alt_ft"] * FT, mach=a["mach"], pla_deg=a["PLA_deg"],
                     offset_gtf_deg=a["GTF_PLA_offset_deg"], offset_tailfan_deg=a["tailfan_PLA_offset_deg"],
                     phase=tuple(data["phase"]))


def sample_times(wp: Waypoints, dt_fine: float = DT, dt_coarse: float = DT_COARSE) -> tuple[np.ndarray, np.ndarray]:
    """(t, h): the start time and length [s] of every sample of the mission; h = dt_fine
    within FINE_WINDOW_S after each waypoint where the lever starts moving faster than
    FAST_LEVER_DEG_S, dt_coarse elsewhere (each interval's step evened out to fit it)."""
    rate = np.abs(np.diff(wp.pla_deg)) / np.diff(wp.t_s)
    starts = wp.t_s[:-1][rate > FAST_LEVER_DEG_S]
    end = float(wp.t_s[-1])
    edges = np.unique(np.concatenate([[0.0, end], starts, np.minimum(starts + FINE_WINDOW_S, end)]))
    fine = np.zeros(edges.size - 1, bool)
    for s in starts:
        fine |= (edges[:-1] >= s) & (edges[:-1] < s + FINE_WINDOW_S)
    t, h = [], []
    for a, b, f in zip(edges[:-1], edges[1:], fine):
        n = max(1, int(np.ceil((b - a) / (dt_fine if f else dt_coarse) - 1e-9)))
        t.append(a + (b - a) * np.arange(n) / n)
        h.append(np.full(n, (b - a) / n))
    return np.concatenate(t), np.concatenate(h)


def phase_at(wp: Waypoints, t) -> np.ndarray:
    """The phase name at each time (the segment of the last waypoint at or before it)."""
    k = np.clip(np.searchsorted(wp.t_s, t, side="right") - 1, 0, len(wp.phase) - 1)
    return np.asarray(wp.phase)[k]


def mission_profile(wp: Waypoints, offsets=None, t=None, h=None) -> Profile:
    """The closed loop's Profile of the table at its samples (sample_times unless given).
    offsets: (GTF, tail-fan) lever offsets [deg] at each waypoint, interpolated like the
    table (`lever_trims`); None flies the lever alone."""
    if t is None:
        t, h = sample_times(wp)
    f = lambda v: jnp.asarray(np.interp(t, wp.t_s, v))  # noqa: E731
    zero = jnp.zeros(t.size)
    p = Profile(pla_deg=f(wp.pla_deg), alt_m=f(wp.alt_m), mach=f(wp.mach), dT_isa=zero,
                pla_offset_gtf_deg=zero if offsets is None else f(offsets[0]),
                pla_offset_tailfan_deg=zero if offsets is None else f(offsets[1]),
                connected=jnp.ones((t.size, 2)), dt_s=jnp.asarray(h))
    check_pla(p.pla_deg + p.pla_offset_gtf_deg)
    check_pla(p.pla_deg + p.pla_offset_tailfan_deg)
    return p
