"""The STARC-ABL electrical strings as modular parts (paper §IV.C.1, Table 2), SI units.

Each of the two strings carries power one way, from a GTF low spool to the tail fan:

    generator (AC) → rectifier → DC bus, V_send → cable R → V_recv → inverter → motor
    η_g 0.96         η_r 0.98    regulated 1 kV   η_c 0.996          η_i 0.98   η_m 0.96
                                                  at rated current

The DC part is a two-bus DC power flow: the rectifier holds the sending end at V_nominal
(the slack bus), the inverter draws constant power P_L at the receiving end (a PQ bus), so

    V_send - V_recv = R·I,   V_recv·I = P_L   ⇒   V_recv² - V_send·V_recv + R·P_L = 0,

whose upper root is the operating point (the lower one is the unstable branch of a
constant-power load). `solve_string` takes that root in closed form; `string_residual` is
the same balance as one scaled residual for a caller's Newton, which carries V_recv [V] of
each string as an unknown (start it at V_nominal).

Consistency: `string_solution` derives the cable current from the load, I = P_L / V_recv,
and everything upstream from I, so generator shaft power equals motor shaft power plus the
component losses at any V_recv, converged or not; only the sending-end voltage the cable
would need, V_recv + R·I, differs from the regulated V_nominal until the residual is zero.
Machines and converters have constant efficiencies and pass power forward only
(generator → motor); a negative demand is outside the model. Speeds enter only through
torque = power / speed; they stay arguments so that speed-dependent efficiencies can come
in later without changing any signature.

Faults: `StringParams.connected` is 1 for a healthy string and 0 for one that is open
(breaker tripped, cable or converter lost, generator lost). An open string delivers no
power whatever it is asked, carries no current, loads its generator with no torque, and
its residual pins V_recv to V_send, so a caller's Newton stays square and finite. The
caller keeps the tail fan's demand whole by giving it to the healthy string:
`share_demand(P_fan, connected)` splits a demand in proportion to `connected`, so one
healthy string is asked for all of it. Whether its motor may carry that (1.3 MW rated each,
2.6 MW for the fan) is the caller's limit to impose. `connected` is a float so faults can
be vmapped over; values between 0 and 1 interpolate the residual and are not a physical
partial fault.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

# Table 2 ratings: the tail fan takes up to 2.6 MW from its two motors, 1.3 MW each.
TAIL_FAN_RATED_W = 2.6e6
MOTOR_RATED_W = 1.3e6
V_BUS_NOMINAL = 1000.0  # the DC bus voltage [V] [SPEC]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Generator:
    """AC generator on a GTF low spool. eff: electrical power out / shaft power in [-]."""

    eff: float = 0.96


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Rectifier:
    """AC → DC converter; it regulates the DC bus. eff: DC power out / AC power in [-]."""

    eff: float = 0.98


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DCBus:
    """DC bus. V_nominal: the sending-end voltage the rectifier holds [V] (STARC-ABL's
    1,000 V: `StringParams.starc_abl`)."""

    V_nominal: float


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Cable:
    """DC cable (both conductors). R_ohm: loop resistance [Ω]."""

    R_ohm: float

    @classmethod
    def for_efficiency(cls, eff: float, *, P_rated_W: float, V: float) -> "Cable":
        """The cable whose efficiency is `eff` [-] at rated current I = P_rated_W / V.

        P_rated_W: power entering the cable at rated current [W]; V: sending-end voltage [V].
        Efficiency is V_recv / V_send = 1 - R·I / V, so R = (1 - eff)·V² / P_rated_W [Ω].
        """
        return cls(R_ohm=(1.0 - eff) * V * V / P_rated_W)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Inverter:
    """DC → AC converter feeding the motor. eff: AC power out / DC power in [-]."""

    eff: float = 0.98


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Motor:
    """Tail-fan motor. eff: shaft power out / electrical power in [-]; P_rated_W: its rated
    shaft power [W], the most the tail-fan controller asks of it."""

    eff: float = 0.96
    P_rated_W: float = MOTOR_RATED_W


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StringParams:
    """One generator-to-motor string. connected: 1 healthy, 0 open (see the module notes) [-]."""

    generator: Generator
    rectifier: Rectifier
    bus: DCBus
    cable: Cable
    inverter: Inverter
    motor: Motor
    connected: float = 1.0

    @classmethod
    def starc_abl(cls, eff_machine: float = 0.96, eff_converter: float = 0.98,
                  eff_cable: float = 0.996, P_motor_rated_W: float = MOTOR_RATED_W,
                  V_nominal: float = V_BUS_NOMINAL) -> "StringParams":
        """A STARC-ABL string: Table 2 efficiencies; the cable sized so that its efficiency is
        eff_cable at the current the rated motor shaft power P_motor_rated_W [W] draws;
        V_nominal the DC bus voltage [V]. eff_machine applies to generator and motor,
        eff_converter to rectifier and inverter [-]."""
        P_cable_in = P_motor_rated_W / (eff_machine * eff_converter * eff_cable)
        return cls(generator=Generator(eff_machine), rectifier=Rectifier(eff_converter),
                   bus=DCBus(V_nominal),
                   cable=Cable.for_efficiency(eff_cable, P_rated_W=P_cable_in, V=V_nominal),
                   inverter=Inverter(eff_converter), motor=Motor(eff_machine, P_motor_rated_W))


@dataclass(frozen=True)
class StringEfficiencies:
    """The five efficiencies of a STARC-ABL string at its rating [-], each its own (Table 2
    ties generator to motor and rectifier to inverter; a user's system need not). The cable
    is sized as in `StringParams.starc_abl`: its efficiency at the current the rated motor
    shaft power draws."""

    eff_generator: float = 0.96
    eff_rectifier: float = 0.98
    eff_cable: float = 0.996
    eff_inverter: float = 0.98
    eff_motor: float = 0.96
    P_motor_rated_W: float = MOTOR_RATED_W
    V_bus_nominal: float = V_BUS_NOMINAL

    def params(self) -> StringParams:
        """The string (`StringParams.starc_abl`'s sizing with each efficiency its own, the
        motor's rating and the bus voltage these)."""
        # motor, inverter, cable: the same product in the same order as starc_abl's, so the
        # Table 2 efficiencies give its cable to the last bit
        P_cable_in = self.P_motor_rated_W / (self.eff_motor * self.eff_inverter * self.eff_cable)
        V = self.V_bus_nominal
        return StringParams(generator=Generator(self.eff_generator), rectifier=Rectifier(self.eff_rectifier),
                            bus=DCBus(V), cable=Cable.for_efficiency(self.eff_cable, P_rated_W=P_cable_in, V=V),
                            inverter=Inverter(self.eff_inverter), motor=Motor(self.eff_motor, self.P_motor_rated_W))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StringState:
    """Operating state of one string. Powers [W], current [A], voltages [V], torques [N·m].

    P_motor_shaft      shaft power the motor delivers to the tail fan
    P_motor_elec       electrical power into the motor (= inverter AC output)
    P_inverter_in      DC power into the inverter (= cable output)
    I_cable            cable current
    V_send, V_recv     DC voltage at the rectifier (regulated) and at the inverter
    P_cable_in         DC power into the cable (= rectifier output + P_battery_bus)
    P_cable_loss       R·I²
    P_battery_bus      power a battery's converter delivers into the sending-end bus
    P_rectifier_in     AC power into the rectifier (= generator electrical output)
    P_generator_elec   generator electrical output
    P_generator_shaft  shaft power the generator takes from the LP spool
    tau_generator      torque the generator puts on the LP spool (a load, positive)
    tau_motor          torque the motor puts on the tail-fan shaft (driving, positive)
    P_loss_generator, P_loss_rectifier, P_loss_inverter, P_loss_motor   component losses
    P_loss_total       all losses, cable included (the battery's and its converter's are
                       the battery's: P_generator_shaft + P_battery_bus = P_motor_shaft +
                       P_loss_total)
    residual           `string_residual` at V_recv [-]: 0 where the DC balance holds
    """

    P_motor_shaft: jax.Array
    P_motor_elec: jax.Array
    P_inverter_in: jax.Array
    I_cable: jax.Array
    V_send: jax.Array
    V_recv: jax.Array
    P_cable_in: jax.Array
    P_cable_loss: jax.Array
    P_battery_bus: jax.Array
    P_rectifier_in: jax.Array
    P_generator_elec: jax.Array
    P_generator_shaft: jax.Array
    tau_generator: jax.Array
    tau_motor: jax.Array
    P_loss_generator: jax.Array
    P_loss_rectifier: jax.Array
    P_loss_inverter: jax.Array
    P_loss_motor: jax.Array
    P_loss_total: jax.Array
    residual: jax.Array


def _safe_div(num, den):
    # Zero where den is zero, with finite gradients on both sides of the where.
    nonzero = den != 0.0
    return jnp.where(nonzero, num / jnp.where(nonzero, den, 1.0), 0.0)


def torque(P_W, N_rad_s):
    """Shaft torque [N·m] from power [W] and speed [rad/s]; 0 at zero speed (no power can
    pass a stopped shaft, so a caller asking for it has the wrong speed)."""
    return _safe_div(P_W, N_rad_s)


def generator_electrical_power(generator: Generator, tau_Nm, N_rad_s):
    """Electrical output [W] for shaft torque tau_Nm [N·m] at speed N_rad_s [rad/s]."""
    return generator.eff * tau_Nm * N_rad_s


def generator_shaft_power(generator: Generator, P_elec_W):
    """Shaft power [W] the generator needs to deliver P_elec_W [W]."""
    return P_elec_W / generator.eff


def rectifier_input_power(rectifier: Rectifier, P_dc_W):
    """AC input [W] for DC output P_dc_W [W]."""
    return P_dc_W / rectifier.eff


def cable_loss(cable: Cable, I_A):
    """Ohmic loss [W] at current I_A [A]."""
    return cable.R_ohm * I_A * I_A


def inverter_input_power(inverter: Inverter, P_ac_W):
    """DC input [W] for AC output P_ac_W [W]."""
    return P_ac_W / inverter.eff


def motor_electrical_power(motor: Motor, P_shaft_W, N_rad_s):
    """Electrical input [W] for shaft output P_shaft_W [W] at speed N_rad_s [rad/s]
    (constant efficiency: the speed is unused for now)."""
    del N_rad_s
    return P_shaft_W / motor.eff


def motor_shaft_power(motor: Motor, tau_Nm, N_rad_s):
    """Shaft output [W] for torque tau_Nm [N·m] at speed N_rad_s [rad/s]."""
    del motor
    return tau_Nm * N_rad_s


def _load_power(params: StringParams, P_motor_shaft, N_motor):
    # The DC power the inverter draws for the demanded shaft power of a healthy string.
    P_motor_elec = motor_electrical_power(params.motor, P_motor_shaft, N_motor)
    return inverter_input_power(params.inverter, P_motor_elec)


def string_residual(params: StringParams, V_recv, P_motor_shaft, N_motor):
    """Scaled DC balance of one string [-]; zero at the operating point.

    V_recv         receiving-end (inverter) DC voltage, the caller's unknown [V]
    P_motor_shaft  shaft power demanded of the motor [W]
    N_motor        motor speed [rad/s]
    Healthy: (V_recv·(V_send - V_recv) - R·P_L) / V_nominal², the receiving-end power balance
    scaled by the cable's short-circuit power V_nominal²/R; its slope in V_recv/V_nominal is
    about -1 at the operating point. Open: (V_send - V_recv)/V_nominal, pinning V_recv.
    Polynomial in V_recv, so finite for any finite input.
    """
    c = params.connected
    V_s = params.bus.V_nominal
    P_L = _load_power(params, P_motor_shaft, N_motor)
    healthy = (V_recv * (V_s - V_recv) - params.cable.R_ohm * P_L) / (V_s * V_s)
    open_ = (V_s - V_recv) / V_s
    return c * healthy + (1.0 - c) * open_


def string_solution(params: StringParams, V_recv, P_motor_shaft, N_motor, N_generator,
                    P_battery_W=0.0) -> StringState:
    """Every power, current, voltage and torque of one string at receiving voltage V_recv [V].

    P_motor_shaft [W] demanded at motor speed N_motor [rad/s]; generator speed N_generator
    [rad/s]; P_battery_W [W] the power a battery's converter delivers into the sending-end
    DC bus (negative: it charges from the bus), which the rectifier and the generator then
    need not supply. The state is the operating point where `residual` is zero; elsewhere
    its powers still balance (see the module notes). An open string (connected 0) gives
    zeros, its battery included (the fault takes the bus off the motor). Power passes the
    rectifier forward only: a battery delivering more than the cable takes is the caller's
    to prevent (the rectifier's power then comes out negative).
    """
    c = params.connected
    V_recv = jnp.asarray(V_recv, dtype=float)
    P_ms = c * jnp.asarray(P_motor_shaft, dtype=float)
    P_b = c * jnp.asarray(P_battery_W, dtype=float)
    P_me = motor_electrical_power(params.motor, P_ms, N_motor)
    P_inv = inverter_input_power(params.inverter, P_me)
    I = _safe_div(P_inv, V_recv)
    P_cl = cable_loss(params.cable, I)
    P_cable_in = P_inv + P_cl
    P_rect_out = P_cable_in - P_b
    P_rect_in = rectifier_input_power(params.rectifier, P_rect_out)
    P_gs = generator_shaft_power(params.generator, P_rect_in)
    # Each loss from its own component's efficiency and output, so that the energy balance
    # in the tests checks the chain rather than restating it.
    loss_m = P_ms * (1.0 - params.motor.eff) / params.motor.eff
    loss_i = P_me * (1.0 - params.inverter.eff) / params.inverter.eff
    loss_r = P_rect_out * (1.0 - params.rectifier.eff) / params.rectifier.eff
    loss_g = P_rect_in * (1.0 - params.generator.eff) / params.generator.eff
    V_send = params.bus.V_nominal * jnp.ones_like(V_recv)
    return StringState(
        P_motor_shaft=P_ms, P_motor_elec=P_me, P_inverter_in=P_inv, I_cable=I, V_send=V_send,
        V_recv=V_recv, P_cable_in=P_cable_in, P_cable_loss=P_cl, P_battery_bus=P_b,
        P_rectifier_in=P_rect_in, P_generator_elec=P_rect_in, P_generator_shaft=P_gs,
        tau_generator=torque(P_gs, N_generator), tau_motor=torque(P_ms, N_motor),
        P_loss_generator=loss_g, P_loss_rectifier=loss_r, P_loss_inverter=loss_i,
        P_loss_motor=loss_m, P_loss_total=loss_g + loss_r + P_cl + loss_i + loss_m,
        residual=string_residual(params, V_recv, P_motor_shaft, N_motor),
    )


def receiving_voltage(params: StringParams, P_motor_shaft, N_motor):
    """Closed-form operating V_recv [V]: the upper root of the DC balance.

    Past the maximum transfer V_nominal²/(4R) no root exists; V_recv is then clamped near the
    nose (V_nominal/2) and the state's `residual` shows the shortfall instead of a NaN.
    """
    V_s = params.bus.V_nominal
    P_L = params.connected * _load_power(params, P_motor_shaft, N_motor)
    disc = V_s * V_s - 4.0 * params.cable.R_ohm * P_L
    # A floor, not zero, keeps the derivative of the square root finite past the nose.
    root = jnp.sqrt(jnp.maximum(disc, 1e-12 * V_s * V_s))
    # The small voltage drop is never formed as a difference: the current follows as
    # P_L / V_recv in `string_solution`, free of cancellation.
    return 0.5 * (V_s + root)


def solve_string(params: StringParams, P_motor_shaft, N_motor, N_generator) -> StringState:
    """The operating state of one string for a motor shaft demand [W] at motor and generator
    speeds [rad/s], standalone (closed form; jit/vmap/grad-safe)."""
    V_recv = receiving_voltage(params, P_motor_shaft, N_motor)
    return string_solution(params, V_recv, P_motor_shaft, N_motor, N_generator)


def share_demand(P_total_W, connected):
    """Split a shaft-power demand [W] over strings in proportion to `connected` [-] (array,
    one per string): healthy strings share it equally, open ones get nothing, and with none
    connected every share is zero."""
    connected = jnp.asarray(connected, dtype=float)
    return P_total_W * _safe_div(connected, jnp.sum(connected))
