"""Design of the scheduled PI gains of the paper's Fig. 8 set-point loop, for the GTF
(Nfc error [%] → fuel flow Wf [kg/s]) and the tail fan (Nc error [%] → total motor torque
[N·m]), at every node of the piecewise linear model.

The loop of one node, what it must achieve (LoopSpec) and its responses are
`control.pi_loop`'s; their check in python-control is `control.loop_analysis`'s; the tail
fan's linear model is `control.tailfan_linear`'s. Their public names are re-exported here,
so that `control.gain_design` serves every caller.

Design rule, the same at every node:
1. The plant is the node's linear model from the input to the controlled speed,
   G(s) = C[y] (sI − A)⁻¹ B[:, u] + D[y, u]; its poles are the spool (or shaft) modes.
2. The PI zero Ki/Kp sits on the slowest plant pole. The cancellation leaves a loop that
   falls as an integrator (−20 dB/decade, phase near −90°) through its crossover, so the
   closed loop is first-order-like and does not overshoot: the paper's "critically
   damped" response.
3. Kp puts the loop gain at 0 dB at the target crossover ωc.
4. If GM, PM, closed-loop stability or the step overshoot miss their requirement (with a
   small guard) at that ωc, ωc is lowered by bisection on log ωc until all of them hold.

The tail fan's plant comes from its own linearization (`build_tailfan_plant`) on the 66
flight conditions × shaft-power levels; its gains are looked up on the measured corrected
speed Nc, which is what the tail-fan controller has at run time.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from types import MappingProxyType

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.loop_analysis import LoopReport, loop_report
from turboelectric.control.pi_loop import (GTF_LOOP, TAILFAN_LOOP, _W_GRID, LoopSpec, _closed_loop, _fixed_loop,
                                           _loop_phase, _margins, _plant_response, _step, pade_coefficients,
                                           slowest_pole)
from turboelectric.control.tailfan_linear import (TAILFAN_LINEAR_INPUTS, TAILFAN_LINEAR_OUTPUTS, _linearize_tailfan,
                                                  tailfan_linear_fn)
from turboelectric.errors import ConvergenceError
from turboelectric.gas.station import T_STD
from turboelectric.solvers.linearize import LinearModel
from turboelectric.solvers.pwlm import PWLM, corner_weights
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.envelope import bracket as _bracket
from turboelectric.systems.envelope import corner_weights as envelope_corner_weights
from turboelectric.systems.envelope import flight_conditions
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs, inlet_state

__all__ = [
    # the PI gains of every node
    "GainTable", "GainDesignError", "design_gains", "check_gains", "scheduled_gains",
    # the FADEC's schedule
    "FADEC_REGULATED", "FADEC_COLUMN", "FADEC_COLUMNS", "FADECTable", "fadec_table", "scheduled_fadec",
    # the tail fan's plant and gains
    "TAILFAN_POWER_LEVELS_PCT", "TailFanPlant", "build_tailfan_plant", "TailFanGainTable", "design_tailfan_gains",
    "scheduled_tailfan_gains",
    # re-exported: the loop and its responses (control.pi_loop), their check in python-control
    # (control.loop_analysis), the tail fan's linear model (control.tailfan_linear)
    "LoopSpec", "GTF_LOOP", "TAILFAN_LOOP", "pade_coefficients", "slowest_pole",
    "LoopReport", "loop_report",
    "TAILFAN_LINEAR_INPUTS", "TAILFAN_LINEAR_OUTPUTS", "tailfan_linear_fn",
]

_BISECTIONS = 24


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GainTable:
    """Designed gains and what the design achieved, each on the plant grid (n_alt, n_mach,
    n_power).

    Kp proportional gain [input unit per %] (GTF: kg/s per % Nfc; tail fan: N·m per % Nc);
    Ki integral gain [input unit per %·s]; wc loop crossover [rad/s]; gm_db gain margin
    [dB]; pm_deg phase margin [deg]; w180 phase-crossover frequency [rad/s];
    overshoot_pct closed-loop step overshoot [%]; rise_time_s 10–90 % rise time of the
    linear closed loop [s]; meets_spec all requirements held with their guards [bool].
    """

    Kp: jax.Array
    Ki: jax.Array
    wc: jax.Array
    gm_db: jax.Array
    pm_deg: jax.Array
    w180: jax.Array
    overshoot_pct: jax.Array
    rise_time_s: jax.Array
    meets_spec: jax.Array


class GainDesignError(ConvergenceError):
    """Some node's loop misses a requirement even at the lowest crossover; the message names it."""


def _evaluate(plant, loop1, zero, wc, spec: LoopSpec):
    """Gains for crossover wc and every requirement's value, all nodes at once. loop1 is the
    loop at Kp = 1 on _W_GRID as (gain [dB], phase [deg]): Kp only shifts the gain."""
    A, b, c, d = plant
    L_c = (1j * wc + zero) / (1j * wc) * _plant_response(A, b, c, d, wc[:, None])[:, 0] * _fixed_loop(wc, spec)
    Kp = 1.0 / jnp.abs(L_c)
    Ki = Kp * zero
    gm, pm, w180 = _margins(loop1[0] + 20.0 * jnp.log10(Kp)[:, None], loop1[1], spec)
    A_cl, B_cl, C_cl = jax.vmap(partial(_closed_loop, spec=spec))(A, b, c, d, Kp, Ki)
    stable = jnp.max(jnp.real(jnp.linalg.eigvals(A_cl)), axis=-1) < 0.0
    overshoot, rise = jax.vmap(_step)(A_cl, B_cl, C_cl, wc)
    ok = (stable & (gm >= spec.gm_min_db + spec.gm_guard_db) & (pm >= spec.pm_min_deg + spec.pm_guard_deg)
          & (overshoot <= spec.overshoot_max_pct - spec.overshoot_guard_pct))
    return dict(Kp=Kp, Ki=Ki, wc=wc, gm_db=gm, pm_deg=pm, w180=w180, overshoot_pct=overshoot,
                rise_time_s=rise, meets_spec=ok)


@partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _design(models: LinearModel, spec: LoopSpec, u_index: int, y_index: int, search: bool):
    grid_shape = models.A.shape[:-2]
    n = models.A.shape[-1]
    A = models.A.reshape(-1, n, n)
    b = models.B[..., :, u_index].reshape(-1, n)
    c = models.C[..., y_index, :].reshape(-1, n)
    d = models.D[..., y_index, u_index].reshape(-1)
    plant = (A, b, c, d)
    zero = slowest_pole(A)
    w = jnp.asarray(_W_GRID)
    L1 = (1j * w + zero[:, None]) / (1j * w) * _plant_response(A, b, c, d, w[None]) * _fixed_loop(w, spec)
    loop1 = (20.0 * jnp.log10(jnp.abs(L1)), _loop_phase(L1))

    def bisect(_, bracket):
        lo, hi = bracket
        mid = jnp.sqrt(lo * hi)
        ok = _evaluate(plant, loop1, zero, mid, spec)["meets_spec"]
        return jnp.where(ok, mid, lo), jnp.where(ok, hi, mid)

    wc = jnp.full(zero.shape, spec.wc_target)
    if search:
        ok_target = _evaluate(plant, loop1, zero, wc, spec)["meets_spec"]
        lo, _ = jax.lax.fori_loop(0, _BISECTIONS, bisect, (jnp.full(zero.shape, spec.wc_min), wc))
        wc = jnp.where(ok_target, wc, lo)
    out = _evaluate(plant, loop1, zero, wc, spec)
    return GainTable(**{k: v.reshape(grid_shape) for k, v in out.items()})


def design_gains(plant: PWLM, spec: LoopSpec = GTF_LOOP, *, u_index: int = 0, y_index: int = 0,
                 check: bool = True) -> GainTable:
    """PI gains at every node of `plant` by the module's design rule, from input u_index
    (GTF: 0, Wf) to output y_index (GTF: 0, Nfc_pct). With check=True a node that misses a
    requirement even at spec.wc_min raises GainDesignError."""
    table = _design(plant.models, spec, u_index, y_index, False)
    # The bisection runs only when some node misses at the target. Decided on the host: a
    # lax.cond around the bisection's fori_loop never returned on XLA's CPU runtime here
    # (jax 0.10.2, twice), while the fori_loop alone runs.
    if not bool(np.all(np.asarray(table.meets_spec))):
        table = _design(plant.models, spec, u_index, y_index, True)
    if check:
        check_gains(table, plant, spec)
    return table


def check_gains(table: GainTable, plant: PWLM, spec: LoopSpec = GTF_LOOP) -> None:
    """Raise GainDesignError for the first node whose loop misses a requirement."""
    ok = np.asarray(table.meets_spec)
    if ok.all():
        return
    i = np.unravel_index(int(np.argmin(ok)), ok.shape)
    v = {k: float(np.asarray(getattr(table, k))[i]) for k in ("wc", "gm_db", "pm_deg", "overshoot_pct")}
    raise GainDesignError(
        f"no PI crossover down to {spec.wc_min:g} rad/s meets the loop requirements at alt "
        f"{float(plant.alt_m[i[0]]):.0f} m, Mach {float(plant.mach[i[0], i[1]]):.3f}, power "
        f"{float(plant.power_pct[i[2]]):.1f} %: at wc {v['wc']:.3g} rad/s GM {v['gm_db']:.2f} dB "
        f"(≥ {spec.gm_min_db:g}), PM {v['pm_deg']:.1f}° (≥ {spec.pm_min_deg:g}), overshoot "
        f"{v['overshoot_pct']:.2f} % (≤ {spec.overshoot_max_pct:g}); {ok.size - ok.sum()} of "
        f"{ok.size} nodes fail. Lower spec.wc_min or relax the lags of the spec.")


def scheduled_gains(table: GainTable, pwlm: PWLM, alt_m, mach, power_pct):
    """(Kp, Ki) at (alt_m [m], mach [-], power_pct [% Nfc]), interpolated as the PWLM is
    (`solvers.pwlm.corner_weights`); traceable."""
    idx, w = corner_weights(pwlm, alt_m, mach, power_pct)
    pick = lambda v: jnp.dot(w, v[idx[:, 0], idx[:, 1], idx[:, 2]])  # noqa: E731
    return pick(table.Kp), pick(table.Ki)


# ---------------------------------------------------------------- FADEC schedule

# What the FADEC's regulators act on, each a row of the GTF linear model: ("x", i) a state
# (N_L, N_H), ("y", i) a LINEAR_OUTPUTS entry. The set-point loop's Nfc comes first.
FADEC_REGULATED = (("y", 0), ("x", 0), ("x", 1), ("y", 7), ("y", 6))  # Nfc_pct, N_L, N_H, Ps3, EGT
# columns of FADECTable.values
FADEC_COLUMNS = ("Kp", "Ki", "scale_Nfc", "scale_N_L", "scale_N_H", "scale_Ps3", "scale_EGT", "b_Ndot")
FADEC_COLUMN = MappingProxyType({k: i for i, k in enumerate(FADEC_COLUMNS)})


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class FADECTable:
    """Everything a GTF FADEC schedules on (alt, Mach, Nfc), stacked so that one lookup
    serves a sample: values (n_alt, n_mach, n_power, 8) in FADEC_COLUMNS order, on the
    PWLM's grid axes.

    Kp, Ki: the set-point loop's gains. scale_y: the limiter on output y uses Kp·scale_y
    and Ki·scale_y, with scale_y = |G_Nfc(jωc)| / |G_y(jωc)| at the node's designed
    crossover ωc, so every limit loop crosses over where the set-point loop does.
    b_Ndot: ∂(dN_H/dt)/∂Wf at once [rad/s² per kg/s] (the linear model's B), the gain of
    the integral-type acceleration regulators.

    Why the scale is read at the crossover and not at zero frequency: at high altitude
    and low power the EGT's steady gain from fuel is negative (the spools speed up, more
    air passes, the turbine runs cooler: 192 of the 726 nodes), while its gain at the
    loop's frequencies is positive and large (fuel heats the gas at once). A limiter
    scaled by the steady gain flips sign there and drives fuel away from its limit.
    """

    values: jax.Array
    alt_m: jax.Array
    mach: jax.Array
    power_pct: jax.Array


def _rows(models: LinearModel, kind: str, i: int):
    n = models.A.shape[-1]
    if kind == "x":
        return jnp.broadcast_to(jnp.eye(n)[i], models.A.shape[:-1]), jnp.zeros(models.A.shape[:-2])
    return models.C[..., i, :], models.D[..., i, 0]


@jax.jit
def _fadec_values(models: LinearModel, Kp, Ki, wc):
    grid_shape = models.A.shape[:-2]
    n = models.A.shape[-1]
    A = models.A.reshape(-1, n, n)
    b = models.B[..., :, 0].reshape(-1, n)
    mags = []
    for kind, i in FADEC_REGULATED:
        c, d = _rows(models, kind, i)
        G = _plant_response(A, b, c.reshape(-1, n), d.reshape(-1), wc.reshape(-1, 1))[:, 0]
        mags.append(jnp.abs(G))
    scale = [mags[0] / m for m in mags]
    cols = [Kp.reshape(-1), Ki.reshape(-1), *scale, models.B[..., 1, 0].reshape(-1)]
    return jnp.stack(cols, axis=-1).reshape(grid_shape + (len(FADEC_COLUMNS),))


def fadec_table(pwlm: PWLM, gains: GainTable) -> FADECTable:
    """The FADEC's schedule from the PWLM and the designed set-point gains (see FADECTable).
    Raises GainDesignError where a limiter could not be scaled (a regulated output with no
    response at the crossover) or where fuel does not accelerate the HP spool."""
    values = _fadec_values(pwlm.models, gains.Kp, gains.Ki, gains.wc)
    v = np.asarray(values)
    bad = ~np.isfinite(v).all(axis=-1) | (v[..., -1] <= 0.0)
    if bad.any():
        i = tuple(int(k) for k in np.argwhere(bad)[0])
        raise GainDesignError(
            f"FADEC schedule undefined at alt {float(pwlm.alt_m[i[0]]):.0f} m, Mach "
            f"{float(pwlm.mach[i[0], i[1]]):.3f}, power {float(pwlm.power_pct[i[2]]):.1f} %: "
            f"{dict(zip(FADEC_COLUMNS, v[i].tolist()))}")
    return FADECTable(values=values, alt_m=pwlm.alt_m, mach=pwlm.mach, power_pct=pwlm.power_pct)


def scheduled_fadec(table: FADECTable, alt_m, mach, power_pct):
    """FADEC_COLUMNS values (8,) at (alt_m [m], mach [-], power_pct [% Nfc]), interpolated
    as the PWLM is; traceable, one gather for the lot."""
    idx, w = envelope_corner_weights(table.alt_m, table.mach, table.power_pct, alt_m, mach, power_pct)
    # jnp: the indices are traced in the closed loop (scheduled_tailfan_gains' note)
    return jnp.tensordot(w, jnp.asarray(table.values)[idx[:, 0], idx[:, 1], idx[:, 2]], axes=1)


# ---------------------------------------------------------------- tail fan

# shaft-power levels [% of the highest shaft power the flight condition allows]
TAILFAN_POWER_LEVELS_PCT = np.linspace(10.0, 100.0, 10)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanPlant:
    """Tail-fan linear models on (altitude, Mach, power level): plant.models with input
    total motor torque and outputs TAILFAN_LINEAR_OUTPUTS, plant.power_pct the levels [% of
    the flight condition's top shaft power]; nc_pct each node's corrected speed [%];
    dNc_dN ∂Nc_pct/∂N [% per rad/s]; P_shaft [W]."""

    plant: PWLM
    nc_pct: jax.Array
    dNc_dN: jax.Array
    P_shaft: jax.Array


def build_tailfan_plant(design: TailFanDesign, levels_pct=TAILFAN_POWER_LEVELS_PCT) -> TailFanPlant:
    """Solve and linearize the tail fan at the 66 flight conditions × shaft-power levels.

    The top level is the motors' 2.6 MW, or less where that would spin the fan past its
    speed limit N_max (high altitude, high Mach): there the speed limiter, not the Nc loop,
    holds the fan, so the grid stops at the power that N_max takes.
    """
    alt, mach = flight_conditions()
    cond = TailFanInputs(alt_m=jnp.asarray(alt), mach=jnp.asarray(mach))
    at_limit = solve_tailfan(design, cond, N=float(design.N_max))
    P_top = np.minimum(float(design.P_des), np.asarray(at_limit.outputs.P_motors))
    levels = np.asarray(levels_pct, float)
    k = levels.size
    pts = TailFanInputs(alt_m=jnp.asarray(np.repeat(alt, k)), mach=jnp.asarray(np.repeat(mach, k)))
    steady = solve_tailfan(design, pts, P_shaft=jnp.asarray(np.outer(P_top, levels / 100.0).ravel()))
    models = _linearize_tailfan(design, steady)
    n_alt = np.unique(alt).size
    grid = lambda v: jnp.reshape(v, (n_alt, alt.size // n_alt, k) + jnp.shape(v)[1:])  # noqa: E731
    plant = PWLM(models=jax.tree_util.tree_map(grid, models), alt_m=jnp.asarray(np.unique(alt)),
                 mach=jnp.asarray(mach.reshape(n_alt, -1)), power_pct=jnp.asarray(levels))
    _, Tt2, _ = inlet_state(design, pts)
    dNc_dN = 100.0 / (design.Nc_des * jnp.sqrt(Tt2 / T_STD))
    # the steady solve's outputs come back as numpy; the plant's leaves are jax arrays,
    # as its lookups under jit need (scheduled_tailfan_gains)
    return TailFanPlant(plant=plant, nc_pct=jnp.asarray(grid(steady.outputs.Nc_pct)), dNc_dN=grid(dNc_dN),
                        P_shaft=jnp.asarray(grid(steady.outputs.P_motors)))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanGainTable:
    """The tail fan's designed gains (Kp [N·m per % Nc], Ki [N·m per %·s]) with the plant
    they were designed on, so that the lookup needs nothing else."""

    gains: GainTable
    plant: TailFanPlant


def design_tailfan_gains(plant: TailFanPlant, spec: LoopSpec = TAILFAN_LOOP, *, check: bool = True) -> TailFanGainTable:
    """PI gains from total motor torque to Nc_pct at every tail-fan node (module design rule)."""
    return TailFanGainTable(gains=design_gains(plant.plant, spec, check=check), plant=plant)


def scheduled_tailfan_gains(table: TailFanGainTable, alt_m, mach, nc_pct):
    """(Kp, Ki, dNc_dN) at (alt_m [m], mach [-], nc_pct [% Nc]); traceable. Linear in
    altitude between rows, in Mach within a row and, at each of those four flight
    conditions, in Nc along that condition's own power levels (held at the edges)."""
    p = table.plant
    # The indices below are traced inside a closed loop, and a numpy array cannot be
    # indexed by a tracer: a table that holds numpy leaves (one built from eager solves,
    # or loaded from a file) is read as jax arrays, which under jit are the same constants.
    alt_grid, mach_grid, nc_grid = (jnp.asarray(v) for v in (p.plant.alt_m, p.plant.mach, p.nc_pct))
    tables = tuple(jnp.asarray(v) for v in (table.gains.Kp, table.gains.Ki, p.dNc_dN))
    ia, wa = _bracket(alt_grid, alt_m)
    total = [jnp.zeros(()), jnp.zeros(()), jnp.zeros(())]
    for da, fa in ((0, 1.0 - wa), (1, wa)):
        im, wm = _bracket(mach_grid[ia + da], mach)
        for dm, fm in ((0, 1.0 - wm), (1, wm)):
            a, m = ia + da, im + dm
            ip, wp = _bracket(nc_grid[a, m], nc_pct)
            for j, v in enumerate(tables):
                total[j] = total[j] + fa * fm * ((1.0 - wp) * v[a, m, ip] + wp * v[a, m, ip + 1])
    return tuple(total)
