"""Power management: the one power lever (PLA) to the speed commands of both GTFs and the
tail fan (paper §IV.B, Fig. 3).

PLA [deg] runs from flight idle, PLA_IDLE_DEG = 51°, to maximum, PLA_MAX_DEG = 80° (§V.B.1).
- GTF: the corrected-fan-speed command Nfc_cmd [% of design] is linear in PLA between its
  idle and maximum values, each a table on the envelope's flight conditions (altitude rows
  × Mach), interpolated there with the edges held.
- Tail fan: its corrected-speed command is the tail-fan Nc at which it absorbs the shaft
  power the extraction schedule gives at the GTF power level this PLA would command
  (`control.schedules`): the tail fan follows the power the GTFs hand it.

Offsets. For the optimized power split of the mission (§V.E: "reducing the PLA to the tail
fan by two degrees and increasing the PLA to the geared turbofans by two degrees") the
caller passes PLA + GTF_PLA_OFFSET_DEG to `gtf_nfc_command` and PLA + TAILFAN_PLA_OFFSET_DEG
to `tailfan_nc_command`. The pilot's PLA is checked at the edge (`check_pla`, eager); the
command functions, being traceable, clip whatever PLA they get into 51..80° silently, so an
offset lever near a stop stays at the stop instead of running off the schedule.

Altitude idle. With NASA's generic maps the envelope's lowest power setting (60 % Nfc) is
not an operable idle everywhere: at 35,000 ft and M 0.78 the worn engine's LPC has no
margin left there even with the VBV fully open (a 900 nmi mission's top-of-descent chop
put it 5 % past its surge line for a minute), and at 37,500–40,000 ft the idle EGT exceeds
the limit. Real FADECs schedule a raised flight idle at altitude; here `operable_idle`
finds, at each flight condition, the lowest envelope power setting from which every
setting up to maximum meets the LPC and fan stall-margin floors (new and end-of-life
engine, the schedules' `SM_LPC_unmet`, `SM_fan_unmet`, `tailfan_SM_unmet`), keeps the
steady HPC margin at SM_HPC_IDLE_FLOOR_PCT or more and the end-of-life steady EGT within
its limit, and
`gtf_nfc_demand` (what the closed loop flies) never commands less. The lever's map itself
(`gtf_nfc_command`) is unchanged, so the 726-point envelope study still starts from every
one of its points: below the floor the lever has a dead band, as an idle stop has.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.schedules import Schedules, schedule_at
from turboelectric.errors import InputError, LimitError
from turboelectric.systems.envelope import flight_condition_weights, to_grid
from turboelectric.systems.input_checks import first_bad

PLA_IDLE_DEG = 51.0  # flight idle [P §V.B.1]
PLA_MAX_DEG = 80.0  # maximum [P §V.A, §V.B.1]
GTF_PLA_OFFSET_DEG = 2.0  # optimized power split [P §V.E]
TAILFAN_PLA_OFFSET_DEG = -2.0
# *assumed*: an idle must leave the HPC the steady margin the schedules keep on the LPC (15 %:
# the 10 % floor plus 5 points for an acceleration). No schedule can raise it (bleed lowers
# it); at altitude and low power the generic HPC map leaves less, and the idle moves up.
SM_HPC_IDLE_FLOOR_PCT = 15.0


def check_pla(pla) -> None:
    """Reject a PLA [deg] outside PLA_IDLE_DEG..PLA_MAX_DEG or not finite, naming the value
    and the range. Eager (plain numpy): call it at the API edge, never under jit."""
    v = np.asarray(pla, float)
    first_bad("PLA", v, ~np.isfinite(v) | (v < PLA_IDLE_DEG) | (v > PLA_MAX_DEG),
              f"deg is not within the power lever's {PLA_IDLE_DEG:g}..{PLA_MAX_DEG:g}° "
              f"(flight idle {PLA_IDLE_DEG:g}° to maximum {PLA_MAX_DEG:g}°)", LimitError)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PowerManagement:
    """Speed commands at the two lever stops on the envelope's flight conditions.

    alt_m (n_alt,) [m]; mach (n_alt, n_mach) [-]; gtf_nfc_idle_pct, gtf_nfc_max_pct GTF
    corrected-fan-speed commands at 51° and 80° [% of design Nfc]; tailfan_nc_idle_pct,
    tailfan_nc_max_pct the tail-fan corrected speeds the schedules give at those GTF
    levels [% of design Nc] (for reference and fault modes: `tailfan_nc_command` reads
    the schedules and lands on them at the stops).
    """

    alt_m: jax.Array
    mach: jax.Array
    gtf_nfc_idle_pct: jax.Array
    gtf_nfc_max_pct: jax.Array
    tailfan_nc_idle_pct: jax.Array
    tailfan_nc_max_pct: jax.Array
    gtf_nfc_floor_pct: jax.Array


def operable_idle(sched: Schedules, steady_sets, EGT_max) -> np.ndarray:
    """The altitude idle (module notes): (n_alt, n_mach) [% Nfc], the lowest envelope
    power setting from which every setting up to maximum is operable in all of
    `steady_sets` (ScheduleSteady of each health): LPC margin floor met, steady EGT ≤
    EGT_max [K], the fans' nozzle floors met, steady HPC margin ≥ SM_HPC_IDLE_FLOOR_PCT.
    A condition with no operable setting gets the maximum."""
    ok = np.ones(np.shape(to_grid(steady_sets[0].SM_LPC_unmet)), bool)
    for st in steady_sets:
        for unmet in (st.SM_LPC_unmet, st.SM_fan_unmet, st.tailfan_SM_unmet):
            ok &= ~np.asarray(to_grid(unmet), bool)
        ok &= np.asarray(to_grid(st.gtf.outputs.SM_HPC)) >= SM_HPC_IDLE_FLOOR_PCT
        ok &= np.asarray(to_grid(st.gtf.outputs.EGT)) <= float(EGT_max)
    # operable from level p upwards: a cumulative AND from the top
    from_top = np.flip(np.logical_and.accumulate(np.flip(ok, axis=-1), axis=-1), axis=-1)
    nfc = np.asarray(sched.nfc_pct)
    first = np.argmax(from_top, axis=-1)
    return np.where(from_top.any(axis=-1), nfc[first], nfc[-1])


def build_power_management(sched: Schedules, gtf_nfc_idle_pct=None, gtf_nfc_max_pct=None,
                           gtf_nfc_floor_pct=None) -> PowerManagement:
    """Lever-stop commands on the schedules' flight conditions. gtf_nfc_idle_pct and
    gtf_nfc_max_pct [% Nfc]: scalars or (n_alt, n_mach) tables; by default the schedules'
    lowest and highest Nfc (flight idle = the envelope's lowest power, maximum = 100 %).
    gtf_nfc_floor_pct: the altitude idle (`operable_idle`), by default the idle."""
    shape = sched.mach.shape
    idle = jnp.broadcast_to(jnp.asarray(sched.nfc_pct[0] if gtf_nfc_idle_pct is None else gtf_nfc_idle_pct,
                                        float), shape)
    top = jnp.broadcast_to(jnp.asarray(sched.nfc_pct[-1] if gtf_nfc_max_pct is None else gtf_nfc_max_pct,
                                       float), shape)
    if not bool(jnp.all(top > idle)):
        raise InputError("gtf_nfc_max_pct must exceed gtf_nfc_idle_pct at every flight condition")
    alt = jnp.broadcast_to(sched.alt_m[:, None], shape)
    tail_nc = jax.vmap(lambda a, m, n: schedule_at(sched, a, m, n).tailfan_nc_pct)
    flat = lambda v: v.reshape(-1)  # noqa: E731
    return PowerManagement(
        alt_m=sched.alt_m, mach=sched.mach, gtf_nfc_idle_pct=idle, gtf_nfc_max_pct=top,
        tailfan_nc_idle_pct=tail_nc(flat(alt), flat(sched.mach), flat(idle)).reshape(shape),
        tailfan_nc_max_pct=tail_nc(flat(alt), flat(sched.mach), flat(top)).reshape(shape),
        gtf_nfc_floor_pct=idle if gtf_nfc_floor_pct is None else jnp.broadcast_to(
            jnp.asarray(gtf_nfc_floor_pct, float), shape))


@jax.jit
def lever_fraction(pla_deg):
    """Fraction of the lever travel from flight idle [-], the PLA clipped to 51..80°."""
    pla = jnp.clip(jnp.asarray(pla_deg, float), PLA_IDLE_DEG, PLA_MAX_DEG)
    return (pla - PLA_IDLE_DEG) / (PLA_MAX_DEG - PLA_IDLE_DEG)


@jax.jit
def gtf_nfc_command(pm: PowerManagement, pla_deg, alt_m, mach):
    """GTF corrected-fan-speed command [% of design Nfc] at PLA [deg] (clipped to 51..80°),
    altitude [m], Mach [-]. Traceable; vmap it for many points."""
    idx, w = flight_condition_weights(pm.alt_m, pm.mach, alt_m, mach)
    idle = jnp.dot(w, pm.gtf_nfc_idle_pct[idx[:, 0], idx[:, 1]])
    top = jnp.dot(w, pm.gtf_nfc_max_pct[idx[:, 0], idx[:, 1]])
    return idle + lever_fraction(pla_deg) * (top - idle)


@jax.jit
def gtf_nfc_demand(pm: PowerManagement, pla_deg, alt_m, mach):
    """What the closed loop commands: the lever's Nfc (`gtf_nfc_command`), never below the
    altitude idle at (alt, Mach) (module notes). Traceable."""
    idx, w = flight_condition_weights(pm.alt_m, pm.mach, alt_m, mach)
    floor = jnp.dot(w, pm.gtf_nfc_floor_pct[idx[:, 0], idx[:, 1]])
    return jnp.maximum(gtf_nfc_command(pm, pla_deg, alt_m, mach), floor)


@jax.jit
def tailfan_nc_command(pm: PowerManagement, sched: Schedules, pla_deg, alt_m, mach):
    """Tail-fan corrected-speed command [% of design Nc] at PLA [deg] (clipped to 51..80°):
    the scheduled tail-fan Nc at the GTF level this PLA commands. Traceable."""
    return schedule_at(sched, alt_m, mach, gtf_nfc_command(pm, pla_deg, alt_m, mach)).tailfan_nc_pct
