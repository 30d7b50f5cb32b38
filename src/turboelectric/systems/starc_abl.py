"""The STARC-ABL propulsion system: GTF1 + GTF2 + two electrical strings + the BLI tail fan.

Coupling (paper Fig. 3, §IV.C.1): the tail-fan motor controller sets each motor's torque;
at the tail-fan speed that is a motor shaft power, which each string carries back through
inverter, cable, rectifier and generator to a generator shaft power on its GTF's low spool.
The DC receiving-end voltage of each string is an algebraic unknown closed with the others,
so the generator torque on each LP spool follows from the tail fan's demand.

Unknowns of one evaluation (18, scaled): GTF1 flow independents (7), GTF2 (7), tail fan
(2), receiving-end DC voltage of string 1 and 2 over the nominal bus voltage.
States (5): ω_L1, ω_H1, ω_L2, ω_H2, ω_tail [rad/s].
Faults are inputs: `connected` per string (0 = string open or generator lost: that motor
delivers nothing); a GTF at idle is its fuel flow.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp

from turboelectric.electrical.network import MOTOR_RATED_W, StringParams, StringState, string_residual, string_solution
from turboelectric.errors import InputError, LimitError
from turboelectric.systems.control_inputs import ControllerDesignOptions, LimitMargins
from turboelectric.systems.gtf import GTFDesign, GTFInputs, GTFOutputs, evaluate
from turboelectric.systems.gtf_dynamics import SpoolInertias, scaled_inertias
from turboelectric.systems.parameters import HealthSets
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs, TailFanOutputs, evaluate_tailfan

N_FLOW_GTF = 7
N_FLOW_TAILFAN = 2
N_UNKNOWNS = 2 * N_FLOW_GTF + N_FLOW_TAILFAN + 2
# The flow balance's residuals come in the order of its unknowns, machine by machine (GTF1,
# GTF2, the tail fan, each string's bus voltage), and none depends on another machine's
# unknowns: the machines meet through the spools' torques (a generator's power is an LP
# extraction, which enters the torque balance, a state's derivative) and the motors'
# commanded torque, never through the flows. Its Jacobian is block-diagonal in these
# blocks (solvers.chord.block_jacobian; tests/test_starc.py checks it).
FLOW_BLOCKS = (N_FLOW_GTF, N_FLOW_GTF, N_FLOW_TAILFAN, 1, 1)
STATE_NAMES = ("N_L1", "N_H1", "N_L2", "N_H2", "N_tail")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class STARCDesign:
    """The designed system: one GTF design shared by both engines (health differs by input),
    their spool inertias, the tail fan, and the string parameters (same for both strings).

    Static (part of a compiled program's key, not its arguments): the healths its studies fly
    the GTFs at (new, end of life), the margins of its operating limits and the options its
    controller is designed with (`systems.control_inputs`): inputs of the system a system
    file may change, which no evaluation of the plant reads."""

    gtf: GTFDesign
    inertias: SpoolInertias
    tailfan: TailFanDesign
    string: StringParams
    health: HealthSets = field(default_factory=HealthSets, metadata=dict(static=True))
    limits: LimitMargins = field(default_factory=LimitMargins, metadata=dict(static=True))
    design_options: ControllerDesignOptions = field(default_factory=ControllerDesignOptions,
                                                    metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class STARCInputs:
    """Inputs of one instant. gtf1/gtf2 carry flight condition, fuel, VBV, VAFN, HP
    extraction and health of each engine (their P_LP_ext is ignored: the network sets it);
    tailfan carries its VAFN and the two motor torque commands [N·m]; connected (2,) the
    string states (1 healthy, 0 open); P_battery_W (2,) the power each string's battery
    converter delivers into its DC bus [W] (0: none or idle, the STARC-ABL as published)."""

    gtf1: GTFInputs
    gtf2: GTFInputs
    tailfan: TailFanInputs
    connected: jax.Array = field(default_factory=lambda: jnp.ones(2))
    P_battery_W: jax.Array = field(default_factory=lambda: jnp.zeros(2))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class STARCOutputs:
    """Both GTFs, the tail fan, both strings, and the system totals: Fn_total [N] (two GTFs
    and the tail fan), Wf_total [kg/s], TSFC [kg/(N·s)] = fuel of both GTFs / total thrust."""

    gtf1: GTFOutputs
    gtf2: GTFOutputs
    tailfan: TailFanOutputs
    string1: StringState
    string2: StringState
    Fn_total: jax.Array
    Wf_total: jax.Array
    TSFC: jax.Array


def build_starc_design(gtf: GTFDesign, tailfan: TailFanDesign, string: StringParams | None = None, *,
                       health: HealthSets = HealthSets(), limits: LimitMargins = LimitMargins(),
                       design_options: ControllerDesignOptions = ControllerDesignOptions()) -> STARCDesign:
    """Assemble a STARC-ABL design from its parts (Table 2 strings and the embedded healths,
    margins and design options by default)."""
    return STARCDesign(gtf=gtf, inertias=scaled_inertias(gtf), tailfan=tailfan,
                       string=StringParams.starc_abl() if string is None else string, health=health, limits=limits,
                       design_options=design_options)


def _no_cap(u: GTFInputs, P_ext) -> GTFInputs:
    return dataclasses.replace(u, P_LP_ext=P_ext, LP_ext_max_fraction=jnp.ones_like(jnp.asarray(P_ext)))


def evaluate_starc(design: STARCDesign, inputs: STARCInputs, x, s):
    """One evaluation: (residuals [18], state derivatives [5] in rad/s², STARCOutputs)."""
    xg1, xg2 = x[:N_FLOW_GTF], x[N_FLOW_GTF:2 * N_FLOW_GTF]
    xt = x[2 * N_FLOW_GTF:2 * N_FLOW_GTF + N_FLOW_TAILFAN]
    V = x[-2:] * design.string.bus.V_nominal
    wL1, wH1, wL2, wH2, wT = s[0], s[1], s[2], s[3], s[4]
    conn = inputs.connected
    tf = inputs.tailfan
    tau = jnp.stack([tf.tau_motor_1, tf.tau_motor_2]) * conn
    P_motor = tau * wT

    def string(i, wL):
        params = dataclasses.replace(design.string, connected=conn[i])
        return (string_solution(params, V[i], P_motor[i], wT, wL, inputs.P_battery_W[i]),
                string_residual(params, V[i], P_motor[i], wT))

    st1, rv1 = string(0, wL1)
    st2, rv2 = string(1, wL2)
    # The two engines share one design: evaluated as a vmapped pair, the XLA program holds
    # one copy of the GTF's kernels working on length-2 vectors instead of two copies, which
    # nearly halves the cost of a system evaluation inside a time loop.
    pair = jax.tree_util.tree_map(lambda a, b: jnp.stack([jnp.asarray(a, float), jnp.asarray(b, float)]),
                                  _no_cap(inputs.gtf1, st1.P_generator_shaft),
                                  _no_cap(inputs.gtf2, st2.P_generator_shaft))
    r12, tq12, o12 = jax.vmap(evaluate, in_axes=(None, 0, 0, 0, 0))(
        design.gtf, pair, jnp.stack([xg1, xg2]), jnp.stack([wL1, wL2]), jnp.stack([wH1, wH2]))
    r1, r2 = r12[0], r12[1]
    tq1, tq2 = tq12[0], tq12[1]
    o1 = jax.tree_util.tree_map(lambda v: v[0], o12)
    o2 = jax.tree_util.tree_map(lambda v: v[1], o12)
    tf_in = dataclasses.replace(tf, tau_motor_1=tau[0], tau_motor_2=tau[1])
    rt, tqT, ot = evaluate_tailfan(design.tailfan, tf_in, xt, wT)
    I = design.inertias
    ds = jnp.stack([tq1[0] / I.I_L, tq1[1] / I.I_H, tq2[0] / I.I_L, tq2[1] / I.I_H, tqT / design.tailfan.inertia])
    r = jnp.concatenate([r1, r2, rt, jnp.stack([rv1, rv2])])
    Fn = o1.Fn + o2.Fn + ot.Fn
    Wf = o1.Wf + o2.Wf
    out = STARCOutputs(gtf1=o1, gtf2=o2, tailfan=ot, string1=st1, string2=st2, Fn_total=Fn, Wf_total=Wf,
                       TSFC=Wf / Fn)
    return r, ds, out


def starc_plant(design: STARCDesign, x, s, u: STARCInputs):
    """Plant function for solvers.transient."""
    return evaluate_starc(design, u, x, s)


def check_starc_request(nfc_pct, tailfan_power_W, tailfan_nc_pct, string_open,
                        motor_rated_W: float = MOTOR_RATED_W) -> None:
    """Eager checks of a system request at the API edge, naming the input and its limit
    (motor_rated_W: each motor's rating, the system's `string.motor.P_rated_W`)."""
    if tailfan_power_W is not None and tailfan_nc_pct is not None:
        raise InputError("give at most one of the tail-fan power and the tail-fan corrected speed")
    P_max = 2 * float(motor_rated_W)
    if tailfan_power_W is not None and not 0.0 <= float(tailfan_power_W) <= P_max:
        raise LimitError(f"tail-fan power {float(tailfan_power_W):g} W is outside 0..{P_max:g} W "
                         "(two motors at their rating)")
    if tailfan_nc_pct is not None and not 30.0 <= float(tailfan_nc_pct) <= 110.0:
        raise LimitError(f"tail-fan corrected speed {float(tailfan_nc_pct):g} % is outside 30..110 %")
    if string_open is not None and int(string_open) not in (1, 2):
        raise InputError(f"string {string_open} does not exist: the strings are 1 and 2")
