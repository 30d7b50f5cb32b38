"""A fleet through the FAA takeoff (and, where asked, the cruise step of
`studies.montecarlo_cruise`, in the same blocks), block by block: the cases of a Monte Carlo study flown
in blocks of BLOCK cases side by side, each block trimmed in one program, flown in one
(the closed loop of BLOCK lanes, `control.closed_loop_runs.fly_lanes`) and reduced to one
row of figures per case at once, so that ten thousand cases never hold their time series
together.

Why blocks of a fixed size, numbered from the first case flown: the cases flown side by
side share the chord solver's Jacobian refreshes and the quiet-step holding (a step is held
only when every lane may hold), so a case's last digits depend on its neighbours. With the
blocks fixed by position in the flight order, a case has the same neighbours however the
work is split (one process, or any number of Dask workers, each handed whole blocks), and
the results are the same to the last bit. (The flight order sorts every case drawn, so a
case's neighbours, and its last digits, can change with the number of cases.)

Why the cases are flown sorted (`flight_order`): the lanes of a block iterate in lockstep,
so a block costs what its slowest case costs, and one case that moves at idle (a hot day
whose EGT limiter holds the fuel below the trim's) keeps the whole block from holding its
quiet steps before the lever's step. Cases of one band of ISA deviation and of nearby
fields side by side share their transients' shape; the order is fixed by the samples
alone (never by the split of the work), so the results stay the same whatever the split.

The requirement a case is held to is the takeoff study's (`studies.takeoff`): 95 % of
rated takeoff thrust within 5 s of the lever's step from idle to maximum, the rated thrust
that of the all-new system at maximum power on the same day and at the same field, in
steady state (`rated_thrust` of the takeoff study, at the case's ambient); the stall
margins' floor and the limits are the controller's.

A case that does not converge (its trim, or a step of its flight) is an outcome: its row
says so (`failure`), its figures are NaN in the table, and the study counts it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import numpy as np

from turboelectric.control.closed_loop import (
    ACTIVE_NAMES,
    DT,
    RECORDED_COLUMN,
    TAILFAN_ACTIVE_NAMES,
    TAILFAN_RECORDED_COLUMN,
    WIDE_BATCH,
    ClosedLoopResult,
    fly_lanes,
    lane_rows,
    limit_violations,
    prepare_lanes,
    trim,
)
from turboelectric.control.closed_loop_trims import prepare_trims, trim_batch, trim_batch_shapes
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG
from turboelectric.errors import InputError
from turboelectric.studies.montecarlo_inputs import FleetSamples
from turboelectric.studies.takeoff import STEP_TIME_S, takeoff_profile
from turboelectric.studies.takeoff_metrics import time_to_fraction

__all__ = ["BLOCK", "CASE_FIGURES", "DT_ISA_BAND_K", "N_STEPS", "PROGRAMS", "RATED_FIRST_STEP_PCT", "RATED_SEARCH_PCT",
           "RATED_SECANTS", "RATED_TOL", "WINDOW_S", "Nominal", "first_unconverged_s", "flight_figures", "flight_order",
           "fly_blocks", "fly_trimmed", "in_case_order", "masked", "nominal_trims", "outcomes", "prepare_programs",
           "rows_per_lane", "stand_ins", "takeoff_rows"]

BLOCK = WIDE_BATCH  # cases side by side (module notes)
# How long after the lever's step a case is flown: the requirement's 5 s and one more, so
# that a slow case's t95 is still measured; the takeoff study's longer run adds only the
# settled seconds at full power, which cost a fleet as much as the acceleration.
WINDOW_S = 6.0
# the rated thrust's search for the corner below the maximum lever's Nfc [%]: its first
# step, how far below it may go, the secant iterations and the tolerance on the nearest
# limit (a fraction of it: 1e-6 of an EGT limit is a thousandth of a kelvin)
RATED_FIRST_STEP_PCT = 3.0
RATED_SEARCH_PCT = 20.0
RATED_SECANTS = 5
RATED_TOL = 1e-6
N_STEPS = int(round((STEP_TIME_S + WINDOW_S) / DT))

# the width of the bands of ISA deviation the cases are flown in (`flight_order`) [K]
DT_ISA_BAND_K = 5.0

# the figures of each case, in the per-case table's order
CASE_FIGURES = ("t95_s", "SM_LPC_min_pct", "SM_HPC_min_pct", "SM_fan_min_pct", "SM_tailfan_min_pct", "EGT_max_K",
                "N_H_max_rad_s", "Ps3_max_Pa", "Fn_rated_N")


@dataclass(frozen=True)
class Nominal:
    """The nominal case's trims every case starts its Newton from: the system Newton's
    unknowns at idle (the takeoff's first sample) and at maximum power (the rated thrust),
    both of the all-new system at sea-level static on a standard day; and, where the fleet
    flies the cruise step too, at its cruise lever (`montecarlo_cruise`), else None."""

    z_idle: np.ndarray
    z_max: np.ndarray
    z_cruise: np.ndarray | None = None


def nominal_trims(system, ctrl, cruise: bool = False) -> Nominal:
    """The Nominal starts, from the eager trim (`control.closed_loop_runs.trim`); with
    cruise, the cruise step's too (`montecarlo_cruise`: its cases are flown with it)."""
    idle = trim(system, ctrl, takeoff_profile(duration_s=2 * DT, step_time_s=10.0, pla_from=PLA_IDLE_DEG))[2]
    top = trim(system, ctrl, takeoff_profile(duration_s=2 * DT, step_time_s=0.0, pla_from=PLA_MAX_DEG))[2]
    z_cruise = None
    if cruise:
        from turboelectric.studies.montecarlo_cruise import nominal_cruise_z  # noqa: PLC0415 (a cycle: it imports us)

        z_cruise = nominal_cruise_z(system, ctrl)
    return Nominal(z_idle=np.asarray(idle.newton.x), z_max=np.asarray(top.newton.x), z_cruise=z_cruise)


def flight_order(samples: FleetSamples) -> np.ndarray:
    """The order the cases are flown in (module notes): by band of ISA deviation
    (DT_ISA_BAND_K wide), within a band by field elevation, ties by case number."""
    return np.lexsort((np.arange(samples.n), samples.elevation_m, np.floor(samples.dT_isa_K / DT_ISA_BAND_K)))


def in_case_order(cols: dict, order: np.ndarray) -> dict:
    """The columns of cases flown in `order` (`flight_order`; their `case` column the
    position flown), back in case order, `case` the case number."""
    case = np.asarray(order)[cols["case"]]
    back = np.argsort(case, kind="stable")
    return {k: (case if k == "case" else np.asarray(v))[back] for k, v in cols.items()}


def rows_per_lane(rows: dict, **held) -> dict:
    """One case's rows (`lane_rows`) for every lane, (lanes, steps) each, the columns named
    in `held` at each lane's own value (one per lane) over the whole run: a block's rows
    without a profile built per case, the same numbers (a profile's constant column is
    its value repeated)."""
    lanes = len(next(iter(held.values())))
    out = {k: np.repeat(np.asarray(v)[None], lanes, axis=0) for k, v in rows.items()}
    for k, v in held.items():
        out[k] = np.repeat(np.asarray(v, float)[:, None], out[k].shape[1], axis=1)
    return out


@functools.cache
def _takeoff_row_template() -> dict:
    return lane_rows(takeoff_profile(duration_s=N_STEPS * DT), N_STEPS)


def takeoff_rows(elevation_m: np.ndarray, dT_isa_K: np.ndarray) -> dict:
    """The takeoff profile of each case (lane) at its field and day, as the loop takes its
    rows: (lanes, N_STEPS) each."""
    return rows_per_lane(_takeoff_row_template(), alt_m=elevation_m, dT_isa=dT_isa_K)


# the compiled programs every block runs (`prepare_programs`)
PROGRAMS = ("trims", "flight")


def prepare_programs(system, ctrl, program: str) -> str:
    """Compile, without running, one of the PROGRAMS a block runs, for BLOCK cases: the
    batched trims (every trim of a block, the cruise step's too) or the flight (the loop
    of BLOCK lanes over N_STEPS steps, the cruise step's too). Workers that compile one
    each while the nominal trims are solved, and find the others' in the compilation
    cache on disk, start flying sooner than if each compiled both. Returns `program`."""
    if program == "trims":
        prepare_trims(system, ctrl, BLOCK)
    elif program == "flight":
        start = trim_batch_shapes(system, ctrl, BLOCK)
        strong = lambda v: jax.ShapeDtypeStruct(v.shape, v.dtype)  # noqa: E731  (numpy arrays fly, never weakly typed)
        states, bases = jax.tree_util.tree_map(strong, (start.state, start.base))
        prepare_lanes(system, ctrl, states, bases, takeoff_rows(np.zeros(BLOCK), np.zeros(BLOCK)),
                      chunk_steps=N_STEPS)
    else:
        raise InputError(f"program {program!r} is not one of {', '.join(PROGRAMS)}")
    return program


def stand_ins(trimmed: np.ndarray) -> np.ndarray:
    """Which case each lane flies: its own where its trim converged, else the first
    converged lane's (its own row is a failure either way): a lane of NaNs would make the
    chord refresh every lane's Jacobian at every iteration and keep the block from ever
    holding a quiet step."""
    trimmed = np.asarray(trimmed, bool)
    return np.where(trimmed, np.arange(trimmed.size), int(np.argmax(trimmed)) if trimmed.any() else 0)


def _padded(samples: FleetSamples, start: int) -> FleetSamples:
    """The block of cases from `start`, the last case repeated to fill it."""
    idx = np.minimum(np.arange(start, start + BLOCK), samples.n - 1)
    return samples.take(idx)


def _limit_excess(ctrl, o):
    """How far a steady state of both GTFs (equal health) lies beyond the nearest of the
    FADEC's maxima, as a fraction of it (negative: inside every one)."""
    L = jax.tree_util.tree_map(lambda v: np.asarray(v)[0], ctrl.gtf_limits)
    g = o.gtf1
    return np.max([np.asarray(g.EGT) / L.EGT_max, np.asarray(g.N_L) / L.N_L_max, np.asarray(g.N_H) / L.N_H_max,
                   np.asarray(g.Ps3) / L.Ps3_max], axis=0) - 1.0


def _rated(system, ctrl, nominal: Nominal, alt, dT):
    """The rated takeoff thrust of each case's day and field: the all-new system in steady
    state at maximum lever, or, where that lies beyond a FADEC maximum (a hot day, a high
    field), at the corrected fan speed that puts it on the nearest maximum, where the
    closed loop settles there: the flat rating's corner. Found by secant iterations on
    Nfc, every case of the block at once, each trim started from the last. Returns the
    steady states and how far each lies from its corner (0 where it is rated at maximum
    lever; beyond RATED_TOL: not found, which the case's row says)."""
    new = jax.tree_util.tree_map(lambda v: np.full(BLOCK, float(v)), system.health.new)
    at = dict(alt_m=alt, mach=np.zeros(BLOCK), dT_isa=dT, health1=new, health2=new)
    top = trim_batch(system, ctrl, nominal.z_max, pla_deg=np.full(BLOCK, PLA_MAX_DEG), **at)
    g0 = _limit_excess(ctrl, top.outputs)
    inside = (g0 <= 0.0) & np.asarray(top.converged)
    if inside.all():
        return top, np.zeros(BLOCK)
    x0 = x_top = np.asarray(top.outputs.gtf1.Nfc_pct, float)
    x1 = x0 - RATED_FIRST_STEP_PCT
    m = trim_batch(system, ctrl, top.z, nfc_pct=x1, **at)
    g1 = _limit_excess(ctrl, m.outputs)
    for _ in range(RATED_SECANTS):
        slope = (g1 - g0) / np.where(x1 == x0, 1.0, x1 - x0)
        x2 = np.clip(x1 - g1 / np.where(slope > 0.0, slope, np.inf), x_top - RATED_SEARCH_PCT, x_top)
        x0, g0, x1 = x1, g1, np.where(np.abs(g1) < RATED_TOL, x1, x2)
        m = trim_batch(system, ctrl, m.z, nfc_pct=x1, **at)
        g1 = _limit_excess(ctrl, m.outputs)
    rated = jax.tree_util.tree_map(lambda a, b: np.where(inside.reshape((-1,) + (1,) * (np.ndim(a) - 1)), a, b),
                                   top, m)
    return rated, np.where(inside, 0.0, g1)


def fly_trimmed(system, ctrl, start, rows_of) -> tuple[dict, np.ndarray]:
    """Fly a block from its trims (a TrimBatch of BLOCK cases); rows_of(lanes) gives the
    rows of the cases flown in each lane (`stand_ins`: a lane whose trim failed flies a
    converged neighbour's case). Returns the records and which trims converged."""
    trimmed = np.asarray(start.converged)
    stand_in = stand_ins(trimmed)
    flown_from = jax.tree_util.tree_map(lambda v: np.asarray(v)[stand_in], (start.state, start.base))
    return fly_lanes(system, ctrl, *flown_from, rows_of(stand_in), chunk_steps=N_STEPS), trimmed


def flight_figures(ctrl, rec: dict, prefix: str = "") -> tuple[dict, np.ndarray, list]:
    """The figures every flight of a block reports after the lever's step (stall margins'
    minima, peak EGT, N_H and Ps3, which regulators took control), each name with
    `prefix`; whether each lane's flight converged; and each lane's limits exceeded ("" for
    none, or for a flight that did not converge)."""
    t = DT * np.arange(N_STEPS)
    after = t >= STEP_TIME_S
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    g, tf = rec["gtf"], rec["tailfan"]  # (lanes, steps, 2, signals), (lanes, steps, signals)
    out = {
        f"{prefix}SM_LPC_min_pct": g[:, after][..., col["SM_LPC"]].min(axis=(1, 2)),
        f"{prefix}SM_HPC_min_pct": g[:, after][..., col["SM_HPC"]].min(axis=(1, 2)),
        f"{prefix}SM_fan_min_pct": g[:, after][..., col["SM_fan"]].min(axis=(1, 2)),
        f"{prefix}SM_tailfan_min_pct": tf[:, after, tcol["SM_fan"]].min(axis=1),
        f"{prefix}EGT_max_K": g[..., col["EGT"]].max(axis=(1, 2)),
        f"{prefix}N_H_max_rad_s": g[..., col["N_H"]].max(axis=(1, 2)),
        f"{prefix}Ps3_max_Pa": g[..., col["Ps3"]].max(axis=(1, 2)),
    }
    # which regulator took the fuel flow from the speed loop (index 0), on either GTF,
    # and the tail fan's from its Nc loop
    for k, name in enumerate(ACTIVE_NAMES[1:], start=1):
        out[f"{prefix}GTF_{name}_took_control"] = (rec["active"] == k).any(axis=(1, 2))
    for k, name in enumerate(TAILFAN_ACTIVE_NAMES[1:], start=1):
        out[f"{prefix}tailfan_{name}_took_control"] = (rec["tailfan_active"] == k).any(axis=1)
    flown = np.asarray(rec["converged"]).astype(bool).all(axis=1)
    exceeded = []
    for j in range(BLOCK):
        lane = jax.tree_util.tree_map(lambda v, j=j: v[j], rec)
        result = ClosedLoopResult(t=t, records=lane, failed=np.asarray(not flown[j]), fail_time=np.asarray(0.0),
                                  fail_residual=np.asarray(0.0))
        exceeded.append(", ".join(f"{v.engine} {v.quantity}" for v in limit_violations(result, ctrl))
                        if flown[j] else "")
    return out, flown, exceeded


def first_unconverged_s(rec: dict, j: int) -> float:
    """When lane j's flow balance first failed [s]."""
    return float(DT * np.argmax(~np.asarray(rec["converged"][j]).astype(bool)))


def outcomes(checks, rec: dict, flown, finite) -> np.ndarray:
    """Each lane's failure ("" for none): the first of `checks` ((ok per lane, reason of
    lane j), in order) it fails, else its flight's (`flight_figures`' flown), else a figure
    that is not a finite number."""
    out = []
    for j in range(BLOCK):
        reason = next((why(j) for ok, why in checks if not ok[j]), "")
        if not reason and not flown[j]:
            reason = f"flow balance did not converge at t = {first_unconverged_s(rec, j):.3f} s"
        if not reason and not finite[j]:
            reason = "a figure of the run is not a finite number"
        out.append(reason)
    return np.array(out, dtype=object)


def masked(out: dict, names, failure: np.ndarray) -> dict:
    """`out` with the figures `names` NaN where the case failed: no figure is made of them."""
    bad = failure != ""
    return out | {name: np.where(bad, np.nan, np.asarray(out[name], float)) for name in names}


def _block_figures(system, ctrl, nominal: Nominal, block: FleetSamples) -> dict:
    """Every case's figures and outcome for one block of BLOCK cases (module notes), with
    the cruise step's (`montecarlo_cruise`) where the nominal trims include its start."""
    alt, dT = block.elevation_m, block.dT_isa_K
    h1, h2 = block.health(system.health)
    zeros = np.zeros(BLOCK)
    start = trim_batch(system, ctrl, nominal.z_idle, alt_m=alt, mach=zeros, dT_isa=dT,
                       pla_deg=np.full(BLOCK, PLA_IDLE_DEG), health1=h1, health2=h2)
    rated, rated_miss = _rated(system, ctrl, nominal, alt, dT)
    rec, trimmed = fly_trimmed(system, ctrl, start, lambda lanes: takeoff_rows(alt[lanes], dT[lanes]))
    t = DT * np.arange(N_STEPS)
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    g, tf = rec["gtf"], rec["tailfan"]
    total = g[:, :, :, col["Fn"]].sum(axis=2) + tf[:, :, tcol["Fn"]]
    Fn_rated = np.asarray(rated.outputs.Fn_total)
    figs, flown, exceeded = flight_figures(ctrl, rec)
    out = {"t95_s": np.array([time_to_fraction(t, total[j], 0.95 * Fn_rated[j], STEP_TIME_S) for j in range(BLOCK)]),
           **figs, "Fn_rated_N": Fn_rated}
    finite = np.all([np.isfinite(np.asarray(out[k], float)) | (k == "t95_s") for k in CASE_FIGURES], axis=0)
    failure = outcomes([
        (trimmed, lambda j: f"trim at idle did not converge (residual {float(start.residual_norm[j]):.2e})"),
        (np.asarray(rated.converged),
         lambda j: f"rated-thrust trim did not converge (residual {float(rated.residual_norm[j]):.2e})"),
        (np.abs(rated_miss) <= RATED_TOL,
         lambda j: f"rated-thrust corner not found (nearest limit missed by {rated_miss[j]:.2e} of it)")],
        rec, flown, finite)
    out = masked(out | {"limits_exceeded": np.array(exceeded, dtype=object), "failure": failure}, CASE_FIGURES,
                 failure)
    if nominal.z_cruise is not None:
        from turboelectric.studies.montecarlo_cruise import cruise_block_figures  # noqa: PLC0415 (a cycle, as above)

        out |= cruise_block_figures(system, ctrl, nominal.z_cruise, block)
    return out


def fly_blocks(system, ctrl, nominal: Nominal, samples: FleetSamples, blocks, progress=None) -> dict:
    """The figures of the cases of `blocks` (block numbers: block b holds cases b*BLOCK to
    (b+1)*BLOCK - 1), as columns in case order, with a `case` column; progress(cases done)
    after each block."""
    parts, done = [], 0
    for b in blocks:
        start = int(b) * BLOCK
        if not 0 <= start < samples.n:
            raise InputError(f"block {b} holds no case of the {samples.n} drawn "
                             f"(blocks 0..{-(-samples.n // BLOCK) - 1})")
        n = min(BLOCK, samples.n - start)
        figs = _block_figures(system, ctrl, nominal, _padded(samples, start))
        parts.append({"case": np.arange(start, start + n), **{k: v[:n] for k, v in figs.items()}})
        done += n
        if progress is not None:
            progress(done)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
