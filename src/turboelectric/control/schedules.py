"""Open-loop schedules of the STARC-ABL propulsion system (paper §IV.B, Fig. 7), as tables on
the 726-point envelope grid: altitude rows × their six Mach numbers × corrected fan speed
Nfc 60..100 % of design (ascending, `systems.envelope.grid_axes`).

Tables [unit], per GTF unless said:
  VBV               LPC bleed fraction [-]
  VAFN              bypass nozzle area ratio [-]
  P_LP_ext_W        generator power taken from the LP spool [W]
  tailfan_power_W   shaft power both motors deliver to the tail fan [W]
  tailfan_nc_pct    tail-fan corrected speed that absorbs that power [% of design Nc]
  tailfan_VAFN      tail-fan nozzle area ratio [-]

The steady states they are read from, with the procedure that solves them (variable
geometry by rule, the stall-margin floors, the T4 ceiling, the tail fan's power):
`control.schedule_points`, with the rules in `control.schedule_rules` and the root finders
of the floors and the ceiling in `control.schedule_floors`. Their public names are
re-exported here, so that `control.schedules` serves every caller.

Lookup: `schedule_at` interpolates every table on (alt, Mach, Nfc) (`systems.envelope.
corner_weights`), edges held; it is traceable (jit, vmap, grad).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.schedule_floors import (SM_FAN_FLOOR_TOL_PCT, SM_LPC_FLOOR_TOL_PCT, T4_CEILING_TOL_K,
                                                   raise_to_floor)
from turboelectric.control.schedule_points import (SM_FAN_FLOOR_PCT, SM_LPC_FLOOR_PCT, T4_MAX_K, ScheduleSteady,
                                                   extraction_for_rated_motor, motor_power_for_extraction,
                                                   solve_schedule_points)
from turboelectric.control.schedule_rules import (TAILFAN_VAFN_CLOSED_MACH, TAILFAN_VAFN_STATIC, VBV_IDLE_NFC_PCT,
                                                  VBV_IDLE_OPENING, VBV_IDLE_TAPER_END_NFC_PCT,
                                                  scheduled_tailfan_VAFN, scheduled_VBV)
from turboelectric.systems.envelope import corner_weights, grid_axes, to_grid
from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.operating import baseline_starc_inputs
from turboelectric.systems.parameters import NEW_ENGINE, GTFDesignInputs, GTFHealth
from turboelectric.systems.tailfan import TailFanDesign
from turboelectric.units import FT, HP

__all__ = [
    # the tables and their lookup
    "Schedules", "TABLES", "ScheduledValues", "schedules_from_steady", "build_schedules", "schedule_at",
    "scheduled_starc_inputs", "schedule_table", "schedules_figure", "plot_schedules",
    # re-exported: the steady solve the tables are read from (control.schedule_points), its
    # rules (control.schedule_rules) and its floors and ceiling (control.schedule_floors)
    "T4_MAX_K", "SM_LPC_FLOOR_PCT", "SM_FAN_FLOOR_PCT", "ScheduleSteady", "motor_power_for_extraction",
    "extraction_for_rated_motor", "solve_schedule_points",
    "VBV_IDLE_OPENING", "VBV_IDLE_NFC_PCT", "VBV_IDLE_TAPER_END_NFC_PCT", "TAILFAN_VAFN_STATIC",
    "TAILFAN_VAFN_CLOSED_MACH", "scheduled_VBV", "scheduled_tailfan_VAFN",
    "T4_CEILING_TOL_K", "SM_LPC_FLOOR_TOL_PCT", "SM_FAN_FLOOR_TOL_PCT", "raise_to_floor",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Schedules:
    """The schedule tables on the envelope grid.

    alt_m (n_alt,) [m]; mach (n_alt, n_mach) [-]; nfc_pct (n_power,) ascending [% of
    design Nfc]; tables (n_alt, n_mach, n_power): VBV [-], VAFN [-], P_LP_ext_W [W] per
    GTF, tailfan_power_W [W] both motors, tailfan_nc_pct [% of design Nc], tailfan_VAFN
    [-]; nfc_design_rpm the GTF's design corrected fan speed [rpm] (for the paper's axes);
    vbv_idle_opening [-], SM_LPC_floor_pct [%] (nan: none) and T4_max_K [K] the build
    settings.
    """

    alt_m: jax.Array
    mach: jax.Array
    nfc_pct: jax.Array
    VBV: jax.Array
    VAFN: jax.Array
    P_LP_ext_W: jax.Array
    tailfan_power_W: jax.Array
    tailfan_nc_pct: jax.Array
    tailfan_VAFN: jax.Array
    nfc_design_rpm: jax.Array
    vbv_idle_opening: jax.Array
    T4_max_K: jax.Array
    SM_LPC_floor_pct: jax.Array


TABLES = ("VBV", "VAFN", "P_LP_ext_W", "tailfan_power_W", "tailfan_nc_pct", "tailfan_VAFN")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ScheduledValues:
    """The schedules at one operating point: VBV [-], VAFN [-], P_LP_ext_W [W] per GTF,
    tailfan_power_W [W], tailfan_nc_pct [% of design Nc], tailfan_VAFN [-]."""

    VBV: jax.Array
    VAFN: jax.Array
    P_LP_ext_W: jax.Array
    tailfan_power_W: jax.Array
    tailfan_nc_pct: jax.Array
    tailfan_VAFN: jax.Array


def schedules_from_steady(steady: ScheduleSteady) -> Schedules:
    """The schedule tables read off solved steady states."""
    alts, mach, nfc = grid_axes()
    return Schedules(
        alt_m=jnp.asarray(alts), mach=jnp.asarray(mach), nfc_pct=jnp.asarray(nfc),
        VBV=to_grid(steady.VBV), VAFN=to_grid(steady.VAFN),
        P_LP_ext_W=to_grid(steady.gtf.outputs.P_LP_ext), tailfan_power_W=to_grid(steady.tailfan_power_W),
        tailfan_nc_pct=to_grid(steady.tailfan.outputs.Nc_pct), tailfan_VAFN=to_grid(steady.tailfan_VAFN),
        nfc_design_rpm=steady.nfc_design_rpm, vbv_idle_opening=steady.vbv_idle_opening,
        T4_max_K=steady.T4_max_K, SM_LPC_floor_pct=steady.SM_LPC_floor_pct)


def build_schedules(design_gtf: GTFDesign, design_tailfan: TailFanDesign, health: GTFHealth = NEW_ENGINE,
                    vbv_idle_opening: float = VBV_IDLE_OPENING, **kwargs) -> Schedules:
    """Build the schedules (procedure: `control.schedule_points`); kwargs go to
    `solve_schedule_points`."""
    return schedules_from_steady(solve_schedule_points(design_gtf, design_tailfan, health, vbv_idle_opening,
                                                       **kwargs))


@jax.jit
def schedule_at(sched: Schedules, alt_m, mach, nfc_pct) -> ScheduledValues:
    """Every schedule at one operating point (alt_m [m], mach [-], nfc_pct [% Nfc]),
    interpolated on the grid with its edges held. Traceable; vmap it for many points."""
    idx, w = corner_weights(sched.alt_m, sched.mach, sched.nfc_pct, alt_m, mach, nfc_pct)
    pick = lambda table: jnp.dot(w, table[idx[:, 0], idx[:, 1], idx[:, 2]])  # noqa: E731
    return ScheduledValues(**{name: pick(getattr(sched, name)) for name in TABLES})


@partial(jax.jit, static_argnames=("p",))
def scheduled_starc_inputs(sched: Schedules, alt_m, mach, nfc_pct, dT_isa=0.0, health1: GTFHealth = NEW_ENGINE,
                           health2: GTFHealth = NEW_ENGINE, connected=(1.0, 1.0),
                           p: GTFDesignInputs = GTFDesignInputs()):
    """STARCInputs with both GTFs at nfc_pct [%] on the schedules: their VBV and VAFN, the
    tail fan's nozzle, and the scheduled extraction as the network's first guess; p the
    GTF's design inputs (its HP offtake and extraction cap: `GTFDesign.inputs`).
    Traceable."""
    sc = schedule_at(sched, alt_m, mach, nfc_pct)
    base = baseline_starc_inputs(alt_m, mach, nfc_pct, dT_isa, health1=health1, health2=health2, connected=connected,
                                 tailfan_VAFN=sc.tailfan_VAFN, P_LP_ext_guess=sc.P_LP_ext_W, p=p)
    return dataclasses.replace(base, gtf1=dataclasses.replace(base.gtf1, VBV=sc.VBV, VAFN=sc.VAFN),
                               gtf2=dataclasses.replace(base.gtf2, VBV=sc.VBV, VAFN=sc.VAFN))


def schedule_table(sched: Schedules) -> list[dict]:
    """One row per grid point (altitude rows, Mach, Nfc ascending), SI with the paper's
    English units beside them, for a CSV."""
    tables = {name: np.asarray(getattr(sched, name)) for name in TABLES}
    alts, machs, nfcs = (np.asarray(v) for v in (sched.alt_m, sched.mach, sched.nfc_pct))
    nfc_rpm = float(sched.nfc_design_rpm) / 100.0
    rows = []
    for ia, alt in enumerate(alts):
        for im, mach in enumerate(machs[ia]):
            for ip, nfc in enumerate(nfcs):
                t = {k: float(v[ia, im, ip]) for k, v in tables.items()}
                rows.append({
                    "alt_m": float(alt), "alt_ft": float(alt) / FT, "mach": float(mach),
                    "Nfc_pct": float(nfc), "Nfc_rpm": float(nfc) * nfc_rpm,
                    "VBV": t["VBV"], "VAFN": t["VAFN"],
                    "P_LP_ext_W": t["P_LP_ext_W"], "P_LP_ext_hp": t["P_LP_ext_W"] / HP,
                    "tailfan_power_W": t["tailfan_power_W"], "tailfan_power_hp": t["tailfan_power_W"] / HP,
                    "tailfan_Nc_pct": t["tailfan_nc_pct"], "tailfan_VAFN": t["tailfan_VAFN"],
                })
    return rows


# Altitude rows drawn in the figure [ft], each at its lowest and highest Mach number.
_PLOT_ALTITUDES_FT = (0.0, 10_000.0, 20_000.0, 30_000.0, 35_000.0, 40_000.0)


def schedules_figure(sched: Schedules):
    """Fig. 7 of the paper from the tables, a matplotlib Figure: (a) one GTF's extraction
    [hp], (b) the tail fan's shaft power [hp], against corrected fan speed [rpm], for
    altitude rows at their lowest (solid) and highest (dashed) Mach number."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 (plotting only here)
    from matplotlib.figure import Figure  # noqa: PLC0415

    alts = np.asarray(sched.alt_m) / FT
    machs = np.asarray(sched.mach)
    rpm = np.asarray(sched.nfc_pct) * float(sched.nfc_design_rpm) / 100.0
    P_ext = np.asarray(sched.P_LP_ext_W) / HP
    P_tail = np.asarray(sched.tailfan_power_W) / HP

    fig = Figure(figsize=(10.0, 4.2))
    FigureCanvasAgg(fig)
    ax_a, ax_b = fig.subplots(1, 2, sharex=True)
    colors = [f"C{i}" for i in range(len(_PLOT_ALTITUDES_FT))]
    for color, alt_ft in zip(colors, _PLOT_ALTITUDES_FT):
        ia = int(np.argmin(np.abs(alts - alt_ft)))
        for im, style in ((0, "-"), (machs.shape[1] - 1, "--")):
            label = f"{alts[ia]:,.0f} ft, M {machs[ia, im]:.2f}"
            ax_a.plot(rpm, P_ext[ia, im], style, color=color, label=label)
            ax_b.plot(rpm, P_tail[ia, im], style, color=color, label=label)
    ax_a.set_title("(a) power extraction, one GTF")
    ax_a.set_ylabel("extraction [hp]")
    ax_b.set_title("(b) tail-fan shaft power, both motors")
    ax_b.set_ylabel("tail-fan power [hp]")
    for ax in (ax_a, ax_b):
        ax.set_xlabel("corrected fan speed [rpm]")
        ax.grid(True, lw=0.4)
    ax_b.legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    return fig


def plot_schedules(sched: Schedules, path) -> Path:
    """`schedules_figure` written to `path` atomically (a temporary file beside it, then
    renamed); the format follows the suffix."""
    fig = schedules_figure(sched)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png")
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a figure is for reading
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
