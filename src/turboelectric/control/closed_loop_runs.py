"""Flying the closed loop: the trim at a profile's first sample, the whole profile as one
traceable scan (`run_closed_loop`, to jit, vmap or differentiate), and the eager entries
the studies use (`run_cases` / `simulate_cases` / `simulate_closed_loop`), which fly every
run of the package through one compiled program of CASE_BATCH cases by CHUNK_STEPS steps
(notes at CASE_BATCH).
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control import fadec
from turboelectric.control.closed_loop_records import ClosedLoopResult, check_closed_loop, recorded_at
from turboelectric.control.closed_loop_step import (
    DT,
    ControllerDesign,
    LoopState,
    Profile,
    TailFanSensed,
    gtf_sensed,
    make_loop_step,
    profile_rows,
)
from turboelectric.control.ems import ems_init
from turboelectric.control.power_management import check_pla, gtf_nfc_command, gtf_nfc_demand
from turboelectric.control.schedules import schedule_at, scheduled_starc_inputs
from turboelectric.errors import InputError
from turboelectric.solvers.batches import pad_last, stack
from turboelectric.solvers.kept import kept
from turboelectric.solvers.scan import packed_scan
from turboelectric.solvers.starc_steady import STARCSteadyError, plant_unknowns, solve_starc_steady
from turboelectric.solvers.transient import initial_carry
from turboelectric.systems.starc_abl import STARCDesign, STARCInputs

__all__ = [
    "RECORD_CHUNK",
    "CASE_BATCH",
    "CHUNK_STEPS",
    "WIDE_BATCH",
    "QUIET_RTOL",
    "QUIET_ATOL",
    "trim",
    "steady_loop_state",
    "run_closed_loop",
    "fly_lanes",
    "lane_rows",
    "prepare_lanes",
    "run_cases",
    "simulate_cases",
    "simulate_closed_loop",
]

RECORD_CHUNK = 2048  # steps per batch of the recorded signals' evaluation (run_closed_loop)


def trim(system: STARCDesign, ctrl: ControllerDesign, profile: Profile, health=None):
    """Steady state at the profile's first sample, on the schedules and commands of its
    PLA: (LoopState, base STARCInputs, the STARC steady state). Eager (runs the system
    Newton). With packs on the buses (ctrl.ems) they idle there, at their initial SOC.
    health: the (GTF1, GTF2) pair, by default the system's new engines."""
    health = system.health.pair("new") if health is None else health

    r = jax.tree_util.tree_map(lambda v: np.asarray(v)[0], profile_rows(profile))
    alt, mach = r["alt_m"], r["mach"]
    nfc = gtf_nfc_demand(ctrl.power, r["pla_deg"] + r["pla_offset_gtf_deg"], alt, mach)
    # the loop's tail-fan command in steady state (closed_loop_step.control_step)
    nc = schedule_at(ctrl.schedules, alt, mach,
                     gtf_nfc_demand(ctrl.power, r["pla_deg"] + r["pla_offset_tailfan_deg"], alt, mach)).tailfan_nc_pct

    def solve(level, tf_nc, z0=None):
        base = scheduled_starc_inputs(ctrl.schedules, alt, mach, level, r["dT_isa"], health1=health[0],
                                      health2=health[1], connected=r["connected"], p=system.gtf.inputs)
        return solve_starc_steady(system, base, gtf_nfc_pct=[float(level), float(level)], tf_nc_pct=float(tf_nc),
                                  z0=z0)

    try:
        ss = solve(nfc, nc)
    except STARCSteadyError:
        # The parts-alone start is poor at some points (35,000 ft at the raised altitude
        # idle, 68 % Nfc); march there from a setting that solves, warm-starting each step.
        ss = None
        for start in (gtf_nfc_command(ctrl.power, r["pla_deg"] + r["pla_offset_gtf_deg"], alt, mach), 100.0):
            if abs(float(start) - float(nfc)) < 1e-9:
                continue
            try:
                z = solve(start, schedule_at(ctrl.schedules, alt, mach, start).tailfan_nc_pct).newton.x
                for f in np.linspace(0.0, 1.0, 6)[1:]:
                    level = start + f * (nfc - start)
                    tf = schedule_at(ctrl.schedules, alt, mach, level).tailfan_nc_pct + f * (
                        nc - schedule_at(ctrl.schedules, alt, mach, nfc).tailfan_nc_pct)
                    ss = solve(level, tf, z)
                    z = ss.newton.x
                break
            except STARCSteadyError:
                ss = None
        if ss is None:
            raise
    state = steady_loop_state(ss.inputs, ss.states, ss.newton.x, ss.outputs)
    if ctrl.ems is not None:
        o = ss.outputs
        P_gen_bus = jnp.stack([o.string1.P_inverter_in, o.string2.P_inverter_in])
        state = dataclasses.replace(state, battery=ems_init(ctrl.ems, P_gen_bus))
    return state, ss.inputs, ss


def steady_loop_state(inputs: STARCInputs, states, z, outputs) -> LoopState:
    """The loop's state in equilibrium at a solved steady state (the system Newton's
    inputs with fuel flows and torques filled in, spool speeds, unknowns z, outputs): every
    controller at its steady command, the plant's carry from the state. Traceable."""
    o = outputs
    g = gtf_sensed(o.gtf1, o.gtf2)
    fadecs = jax.vmap(fadec.fadec_init)(jnp.stack([o.gtf1.Wf, o.gtf2.Wf]), g)
    tau = inputs.tailfan.tau_motor_1 + inputs.tailfan.tau_motor_2
    tfc = fadec.tailfan_init(tau, o.tailfan.Nc_pct, o.tailfan.N)
    return LoopState(plant=initial_carry(states, plant_unknowns(z)), fadecs=fadecs, tailfan=tfc,
                     measured_gtf=g, measured_tailfan=TailFanSensed(Nc_pct=o.tailfan.Nc_pct, N=o.tailfan.N))


def run_closed_loop(system: STARCDesign, ctrl: ControllerDesign, state0: LoopState, base: STARCInputs,
                    profile: Profile, dt: float = DT, method: str = "euler", batch_axis=None,
                    differentiable: bool = False) -> ClosedLoopResult:
    """Traceable: the closed loop over the whole profile in one scan (jit with method
    static; the system and the controller may be closed over as constants). Use
    `simulate_closed_loop` for the eager entry with trim and checks. Forward-mode
    derivatives (jax.jvp, jax.jacfwd) go through it as it is; with differentiable=True
    each step's solve differentiates by the implicit function theorem, so reverse mode
    (jax.grad of a whole run) does too (`solvers.chord.chord_solve_implicit`).

    Inside the loop the plant computes only what the controllers measure; the recorded
    signals (thrust, stall margins, T4, ...) come afterwards from one batched evaluation
    of the plant at every step's solved state and inputs, which costs a fraction of
    computing them step by step (the surge-line lookups of the stall margins alone
    doubled a step's cost). That evaluation runs in chunks of RECORD_CHUNK steps, so a
    long run (a mission of 10^5 steps) never holds the plant's intermediates for all
    its steps at once."""
    step = make_loop_step(system, ctrl, base, dt, method=method, batch_axis=batch_axis, differentiable=differentiable)
    n = profile.pla_deg.shape[0]
    rows = profile_rows(profile)
    _, rec = packed_scan(step, state0, rows)

    # Padded to whole chunks (the last step repeated): lax.map evaluates a remainder with
    # a program of its own, which was a second copy of the whole plant to compile.
    chunk = min(n, RECORD_CHUNK)
    at_steps = jax.tree_util.tree_map(lambda v: pad_last(v, n + -n % chunk),
                                      (rec.pop("x"), rec["t_states"], rec["commands"], rows))
    out = jax.lax.map(lambda a: recorded_at(system, base, *a, flows=True), at_steps, batch_size=chunk)
    rec["gtf"], rec["tailfan"] = out[0][:n], out[1][:n]
    rec["strings"], rec["engines"] = jax.tree_util.tree_map(lambda v: v[:n], (out[2], out[3]))
    bad = ~rec["converged"]
    k = jnp.argmax(bad)
    failed = jnp.any(bad)
    h = jnp.full(n, dt) if profile.dt_s is None else profile.dt_s
    t = jnp.concatenate([jnp.zeros(1), jnp.cumsum(h)])
    return ClosedLoopResult(t=t[:n], records=rec, failed=failed, fail_time=jnp.where(failed, t[k], t[n]),
                            fail_residual=jnp.where(failed, rec["worst_residual"][k], 0.0))


# Every closed-loop run of the package (a takeoff, an envelope step, the mission) goes
# through one compiled program: CASE_BATCH cases side by side, CHUNK_STEPS steps per call,
# the carry handed from call to call. A run's length and its number of cases then never
# ask for a new compilation (each had cost half a minute), and a long run is a few dozen
# calls of it. Fewer cases are padded with copies of the last (the chord solver refreshes
# the Jacobian for all cases together, so a copy changes nothing), a shorter run with
# more steps on its last sample, whose records are dropped (not steps of zero length:
# the FADEC differentiates the HP speed over the sample).
CASE_BATCH = 3
CHUNK_STEPS = 2048
# Hundreds of cases (a fleet, a Monte Carlo) are cheaper per case-step in a wider program
# of their own, which a caller asks for (run_cases(lanes=WIDE_BATCH)): each kernel's launch
# is paid once for more lanes (benchmarks/bench_step_cost.py, cost per lane-step against the
# width). It is one more program to compile, so the studies' few cases keep CASE_BATCH.
WIDE_BATCH = 16


# A step whose inputs equal the last step's, taken from a state that the last step did not
# move (every controller and plant state within QUIET_RTOL of itself), would only
# reproduce that state: it is held instead (state and records repeated, no plant
# evaluated). Taxi, cruise and every settled stretch of a run are such steps; in the
# mission, about half of the flight. A state that still creeps (slower than QUIET_RTOL
# per step) is stepped until it stops.
QUIET_RTOL = 1e-9
QUIET_ATOL = 1e-9


def _settled(old: LoopState, new: LoopState):
    pick = lambda st: jax.tree_util.tree_leaves(  # noqa: E731
        (st.plant.s, st.plant.x, st.fadecs, st.tailfan, st.measured_gtf, st.measured_tailfan, st.battery))
    def still(a, b):
        a, b = jnp.asarray(a, float), jnp.asarray(b, float)
        return jnp.all(jnp.abs(b - a) <= QUIET_RTOL * jnp.abs(a) + QUIET_ATOL)

    return jnp.all(jnp.stack([still(a, b) for a, b in zip(pick(old), pick(new), strict=True)]))


def _holding_quiet_steps(step, state0: LoopState, row0: dict, batch_axis=None):
    """step(state, row) -> (state, out) made to hold quiet steps (notes above); returns the
    held step over the carry (state, last row, last out, settled) and that carry's start.
    With cases side by side (batch_axis), a step is held only when every case holds, so
    the branch is taken for all of them or none (a branch on a batched flag would run
    both)."""
    out_shape = jax.eval_shape(step, state0, row0)[1]
    out0 = jax.tree_util.tree_map(lambda v: jnp.zeros(v.shape, v.dtype), out_shape)

    def held_step(carry, row):
        state, last_row, last_out, settled = carry
        same = jnp.all(jnp.stack([jnp.all(a == b) for a, b in zip(jax.tree_util.tree_leaves(row),
                                                                  jax.tree_util.tree_leaves(last_row), strict=True)]))
        hold = settled & same
        if batch_axis is not None:
            hold = jax.lax.psum(hold.astype(jnp.int32), batch_axis) == jax.lax.psum(1, batch_axis)

        def skip():
            return state, {**last_out, "iterations": jnp.zeros_like(last_out["iterations"]),
                           "jacobians": jnp.zeros_like(last_out["jacobians"])}

        new, out = jax.lax.cond(hold, skip, lambda: step(state, row))
        return (new, row, out, hold | _settled(state, new)), out

    return held_step, (state0, row0, out0, jnp.asarray(False))


def _run_chunk(system: STARCDesign, ctrl: ControllerDesign, states: LoopState, bases: STARCInputs, rows: dict,
               method: str = "euler"):
    def one(state0, base, r):
        step = make_loop_step(system, ctrl, base, DT, method=method, batch_axis="case")
        held, carry0 = _holding_quiet_steps(step, state0, jax.tree_util.tree_map(lambda v: v[0], r), "case")
        (state, *_), rec = packed_scan(held, carry0, r)
        # the recorded signals at each step's solved state (run_closed_loop's notes)
        # the strings' power flows too: every run's energy balance (studies.hybrid_energy)
        rec["gtf"], rec["tailfan"], rec["strings"], rec["engines"] = jax.vmap(partial(recorded_at, system, base,
                                                                                     flows=True))(
            rec.pop("x"), rec["t_states"], rec["commands"], r)
        return state, rec

    return jax.vmap(one, axis_name="case")(states, bases, rows)


_chunk = kept(jax.jit(_run_chunk, static_argnames=("method",)))


def lane_rows(profile: Profile, n_pad: int) -> dict:
    """A case's profile rows as the compiled loop takes them: strong float64, every sample's
    length given, n_pad long (the last row repeated)."""
    row = profile_rows(profile)
    n = int(profile.pla_deg.shape[0])
    row["dt_s"] = np.full(n, DT) if profile.dt_s is None else profile.dt_s
    return {k: pad_last(np.asarray(v, float), n_pad) for k, v in row.items()}


def fly_lanes(system: STARCDesign, ctrl: ControllerDesign, states: LoopState, bases: STARCInputs, rows: dict, *,
              chunk_steps: int = CHUNK_STEPS, method: str = "euler", progress=None) -> dict:
    """Fly cases side by side, already stacked (a leading lane axis on every leaf; rows as
    `lane_rows` makes them, every lane as long, a whole number of chunk_steps): the
    compiled loop of that many lanes by chunk_steps steps, called until the rows end.
    progress(steps done) after every call. Returns the records, numpy, (lanes, steps, ...)."""
    n = int(rows["pla_deg"].shape[1])
    if n % chunk_steps:
        raise InputError(f"rows of {n} steps are not a whole number of chunks of {chunk_steps} steps")
    chunks = []
    for k in range(0, n, chunk_steps):
        part = jax.tree_util.tree_map(lambda v, k=k: v[:, k:k + chunk_steps], rows)
        states, rec = _chunk(system, ctrl, states, bases, part, method=method)
        chunks.append(jax.tree_util.tree_map(np.asarray, rec))
        if progress is not None:
            progress(k + chunk_steps)
    return jax.tree_util.tree_map(lambda *v: np.concatenate(v, axis=1), *chunks)


def prepare_lanes(system: STARCDesign, ctrl: ControllerDesign, states, bases, rows: dict, *,
                  chunk_steps: int = CHUNK_STEPS, method: str = "euler") -> None:
    """Compile, without flying, the program `fly_lanes` flies these lanes with (states and
    bases may be jax.ShapeDtypeStruct leaves, as numpy arrays of those shapes would be)."""
    part = jax.tree_util.tree_map(lambda v: jax.ShapeDtypeStruct((v.shape[0], chunk_steps) + v.shape[2:], v.dtype),
                                  rows)
    _chunk.prepare(system, ctrl, states, bases, part, method=method)


def run_cases(system: STARCDesign, ctrl: ControllerDesign, states0: list, bases: list, profiles: list,
              method: str = "euler", progress=None, lanes: int = CASE_BATCH) -> list[ClosedLoopResult]:
    """Fly each (trimmed state, base inputs, profile) in the compiled closed loop of
    `lanes` cases by CHUNK_STEPS steps (notes above: CASE_BATCH, or WIDE_BATCH for many
    cases); profiles of one call may differ in length. Eager. progress(done, total) is told
    after every call. Returns a ClosedLoopResult per case, records as numpy arrays."""
    if isinstance(lanes, bool) or not isinstance(lanes, (int, np.integer)) or lanes < 1:
        raise InputError(f"lanes {lanes!r} is not a whole number of cases side by side (1 or more)")
    width = int(lanes)
    groups = [list(range(g, min(g + width, len(profiles)))) for g in range(0, len(profiles), width)]
    length = [int(p.pla_deg.shape[0]) for p in profiles]
    # each group flies its longest profile in whole chunks, every lane of it
    pads = [-(-max(length[i] for i in group) // CHUNK_STEPS) * CHUNK_STEPS for group in groups]
    total, before = width * sum(pads), 0
    results = []
    for group, n_pad in zip(groups, pads, strict=True):
        picked = group + [group[-1]] * (width - len(group))
        rows = stack([lane_rows(profiles[i], n_pad) for i in picked])
        told = None if progress is None else (
            # lane-steps flown so far, of all the groups' (padded lanes included)
            lambda done, before=before: progress(before + done * width, total))
        rec = fly_lanes(system, ctrl, stack([states0[i] for i in picked]), stack([bases[i] for i in picked]), rows,
                        method=method, progress=told)
        before += width * n_pad
        for j, i in enumerate(group):
            n = length[i]
            r = jax.tree_util.tree_map(lambda v, j=j, n=n: v[j, :n], rec)
            h = np.asarray(rows["dt_s"][j, :n])
            t = np.concatenate([[0.0], np.cumsum(h)])
            bad = ~r["converged"].astype(bool)
            failed = bool(bad.any())
            k = int(np.argmax(bad))
            results.append(ClosedLoopResult(t=t[:n], records=r, failed=np.asarray(failed),
                                            fail_time=np.asarray(t[k] if failed else t[n]),
                                            fail_residual=np.asarray(r["worst_residual"][k] if failed else 0.0)))
    return results


def simulate_cases(system: STARCDesign, ctrl: ControllerDesign, profiles: list, healths: list,
                   method: str = "euler", check: bool = True, lanes: int = CASE_BATCH) -> list[ClosedLoopResult]:
    """Trim each case at its first sample and fly them together (`run_cases`, `lanes` side
    by side); health a (GTF1, GTF2) pair per case (None: the system's new engines). Inputs
    are checked eagerly."""
    for p in profiles:
        check_pla(p.pla_deg)
    trims = [trim(system, ctrl, p, h)[:2] for p, h in zip(profiles, healths, strict=True)]
    results = run_cases(system, ctrl, [s for s, _ in trims], [b for _, b in trims], profiles, method=method,
                        lanes=lanes)
    if check:
        for r in results:
            check_closed_loop(r)
    return results


def simulate_closed_loop(system: STARCDesign, ctrl: ControllerDesign, profile: Profile,
                         health=None, dt: float = DT, method: str = "euler",
                         check: bool = True) -> ClosedLoopResult:
    """Trim at the first sample, then fly the profile (one case of `simulate_cases`).
    Inputs are checked eagerly. dt is the controller's sample time DT (a profile with
    its own dt_s sets the length of each sample); health as `trim`'s."""
    if dt != DT:
        raise InputError(f"the closed loop runs at the controller's sample time {DT} s, not dt = {dt}; give the "
                         "profile a dt_s to take other step lengths")
    return simulate_cases(system, ctrl, [profile], [health], method=method, check=check)[0]
