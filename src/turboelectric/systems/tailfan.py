"""The STARC-ABL electric tail fan: a BLI inlet, one fan, a variable-area nozzle, one shaft
driven by two motors, as residuals and outputs.

Stations: 0 free stream · 2 fan face (after the boundary-layer-ingesting inlet) · 13 fan exit
· 18 nozzle inlet (after the exit duct).

BLI inlet model (recovery, ram drag at the ingested velocity): see `components.inlet`.

Off-design independents (scaled): Wc2/Wc2_des and the fan map R-line. Their residuals: the
fan map flow error and the nozzle flow error, each over its design flow. The shaft speed N
is a separate argument: a steady solve closes it with the net torque, a transient
integrates it, dω/dt = τ_net / I (paper Eq. 1 in rad/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.components import (TurbomachineHealth, bli_inlet, bli_recovery, compressor,
                                     convergent_nozzle, duct)
from turboelectric.gas.atmosphere import check_flight_condition, flight_totals
from turboelectric.gas.station import FlowStation, P_STD, T_STD
from turboelectric.maps.scaling import MapScalars
from turboelectric.maps.types import CompressorMap
from turboelectric.systems.input_checks import finite_in
from turboelectric.systems.tailfan_parameters import VAFN_RANGE, TailFanDesignInputs

FLOW_INDEPENDENTS = ("Wc2", "Rline_fan")
FLOW_RESIDUALS = ("fan_flow", "nozzle_flow")
STATIONS = ("0", "2", "13", "18")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanDesign:
    """A designed tail fan, produced by `systems.tailfan_design.design_tailfan`; every leaf
    is an array so a design can be batched or differentiated.

    A_nozzle nozzle throat at VAFN = 1 [m²]; k_BLI ingested impact-pressure deficit [-];
    dPqP_duct [-]; Cv [-]; Wc2_des [kg/s]; Rline_des [-]; N_des [rad/s]; Tt2_des [K];
    Pt2_des [Pa]; Nc_des corrected speed [rad/s]; W_des [kg/s]; P_des fan shaft power [W];
    torque_des total shaft torque [N·m]; diameter fan tip [m]; hub_tip_ratio [-];
    inertia_fan, inertia_motors (both rotors), inertia (their sum) [kg·m²]; N_max
    mechanical speed limit [rad/s]; torque_motor_max per motor [N·m].
    """

    fan_map: CompressorMap
    fan_s: MapScalars
    A_nozzle: jax.Array
    k_BLI: jax.Array
    dPqP_duct: jax.Array
    Cv: jax.Array
    Wc2_des: jax.Array
    Rline_des: jax.Array
    N_des: jax.Array
    Tt2_des: jax.Array
    Pt2_des: jax.Array
    Nc_des: jax.Array
    W_des: jax.Array
    P_des: jax.Array
    torque_des: jax.Array
    diameter: jax.Array
    hub_tip_ratio: jax.Array
    inertia_fan: jax.Array
    inertia_motors: jax.Array
    inertia: jax.Array
    N_max: jax.Array
    torque_motor_max: jax.Array
    # what it was sized from, static (systems.gtf.GTFDesign.inputs says why)
    inputs: TailFanDesignInputs | None = field(default=None, metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanInputs:
    """Operating inputs of the tail fan.

    alt_m geopotential altitude [m]; mach [-]; dT_isa [K]; VAFN nozzle area / design area
    [-]; tau_motor_1, tau_motor_2 shaft torques of the two motors [N·m] (positive drives the
    fan); health of the fan (flow and efficiency scalars).
    """

    alt_m: jax.Array
    mach: jax.Array
    dT_isa: jax.Array = 0.0
    VAFN: jax.Array = 1.0
    tau_motor_1: jax.Array = 0.0
    tau_motor_2: jax.Array = 0.0
    health: TurbomachineHealth = field(default_factory=TurbomachineHealth)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanOutputs:
    """Everything a tail-fan evaluation reports. Forces [N], powers [W], speeds [rad/s],
    velocities [m/s], pressures [Pa], flows [kg/s], torques [N·m], margins [%].

    stations 0, 2, 13, 18 (FlowStation each); Fn = Fg - F_ram; F_ram booked at V_ingested;
    P_fan shaft power the fan absorbs; P_motors delivered by both motors; torque_net on the
    shaft; Nc corrected speed [rad/s] and Nc_pct [% of design]; recovery Pt2/Pt0 [-];
    V_jet nozzle exit velocity; choked 1.0 when the nozzle is choked.
    """

    stations: dict
    Fn: jax.Array
    Fg: jax.Array
    F_ram: jax.Array
    P_fan: jax.Array
    P_motors: jax.Array
    torque_net: jax.Array
    N: jax.Array
    Nc: jax.Array
    Nc_pct: jax.Array
    SM_fan: jax.Array
    PR_fan: jax.Array
    eff_fan: jax.Array
    Rline_fan: jax.Array
    W: jax.Array
    recovery: jax.Array
    V_ingested: jax.Array
    V_jet: jax.Array
    choked: jax.Array
    Ps_amb: jax.Array


def inlet_state(design: TailFanDesign, inputs: TailFanInputs):
    """Free stream and fan-face totals (Tt2 [K], Pt2 [Pa]) for the flight condition."""
    fs = flight_totals(inputs.alt_m, inputs.mach, inputs.dT_isa)
    return fs, fs.Tt, bli_recovery(fs, design.k_BLI)


def evaluate_tailfan(design: TailFanDesign, inputs: TailFanInputs, x_flow, N):
    """Run the tail-fan flow path once.

    x_flow  (Wc2/Wc2_des, Rline) [-]
    N       shaft speed [rad/s]
    Returns (flow residuals [2], net shaft torque [N·m], TailFanOutputs).
    """
    d = design
    fs, Tt2, Pt2 = inlet_state(d, inputs)
    W = x_flow[0] * d.Wc2_des * (Pt2 / P_STD) / jnp.sqrt(Tt2 / T_STD)
    st2, F_ram, V_ingested = bli_inlet(W, fs, d.k_BLI)
    st13, fan = compressor(st2, N, x_flow[1], d.fan_map, d.fan_s, inputs.health)
    st18 = duct(st13, d.dPqP_duct)
    noz = convergent_nozzle(st18, d.A_nozzle * inputs.VAFN, fs.Ps, d.Cv)

    tau_motors = inputs.tau_motor_1 + inputs.tau_motor_2
    torque_net = tau_motors - fan.power / N
    flow_residuals = jnp.stack([(fan.Wc - fan.Wc_map) / d.Wc2_des,
                                (st18.W - noz.W_capacity) / d.W_des])
    stations = {"0": FlowStation.from_WTP(W, fs.Tt, fs.Pt, 0.0), "2": st2, "13": st13, "18": st18}
    out = TailFanOutputs(
        stations=stations, Fn=noz.Fg - F_ram, Fg=noz.Fg, F_ram=F_ram, P_fan=fan.power,
        P_motors=tau_motors * N, torque_net=torque_net, N=jnp.asarray(N, float), Nc=fan.Nc,
        Nc_pct=100.0 * fan.Nc / d.Nc_des, SM_fan=fan.SM, PR_fan=fan.PR, eff_fan=fan.eff,
        Rline_fan=fan.Rline, W=W, recovery=Pt2 / fs.Pt, V_ingested=V_ingested, V_jet=noz.V,
        choked=noz.choked, Ps_amb=fs.Ps,
    )
    return flow_residuals, torque_net, out


def tailfan_plant(design: TailFanDesign, x, s, u: TailFanInputs):
    """Plant function for solvers.transient: x the 2 flow independents, s = (ω,) [rad/s]."""
    r, torque, out = evaluate_tailfan(design, u, x, s[0])
    return r, jnp.atleast_1d(torque / design.inertia), out


def check_tailfan_inputs(inputs: TailFanInputs, design: TailFanDesign | None = None, *,
                         torques_given: bool = True) -> None:
    """Reject operating inputs outside what the model accepts, naming input, value and limit.

    With a design, motor torques are also held to its torque_motor_max [N·m]; with
    torques_given=False (a solve that fills them in) they are not checked. Eager (plain
    numpy): call it at the API edge, never under jit.
    """
    check_flight_condition(inputs.alt_m, inputs.mach, inputs.dT_isa)
    finite_in("tail-fan VAFN area ratio", inputs.VAFN, *VAFN_RANGE,
               why=" (the tail-fan nozzle actuator range, paper §IV.A)")
    if torques_given:
        limit = np.inf if design is None else float(design.torque_motor_max)
        for name in ("tau_motor_1", "tau_motor_2"):
            finite_in(f"motor torque {name}", getattr(inputs, name), -limit, limit, " N·m")
    finite_in("tail-fan health flow scalar", inputs.health.flow, 0.8, 1.2)
    finite_in("tail-fan health efficiency scalar", inputs.health.eff, 0.8, 1.05)
