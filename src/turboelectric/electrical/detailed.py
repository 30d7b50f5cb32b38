"""The detailed electrical system of STARC-ABL (paper §IV.C.2, Fig. 9): two strings, each

    PM generator on a GTF low spool → active rectifier → DC link C_r → cable R, L →
    DC link C_i → inverter → PM motor on the tail-fan shaft,

switching-average bridges, field-oriented current control in every machine, the DC-link
voltage held by each generator's rectifier, and the tail-fan speed loop as the outer loop
of both motors. Driven open loop, as in the paper: the generators' speeds and the tail fan's
speed command and load come from a simulated transient of the propulsion system.

States (`DetailedState`), per string (leading axis 2): generator and motor dq currents and
their PI integrators, the voltage PI integrator, both link voltages, the cable current; and
the shaft: tail-fan speed, the rate-limited speed reference, the filtered speed feedback,
the speed PI integrator.

The tail fan's load, one of two:
- its map: a table of the fan's absorbed torque against shaft speed at the instant's flight
  condition and nozzle area (from the tail fan's steady solve: the comparison study's
  `fan_map_table`), linear in speed between its points and with N² beyond its ends (a
  fan's torque at a fixed inlet condition goes with N²); the shaft's speed is then the
  model's own;
- one torque at one speed, scaled with the square of the speed ratio when the shaft runs
  off that speed (a fan's N² law about a known point; the fault study's cruise point).

Protection: a motor drive whose link falls below UNDERVOLTAGE_FRACTION of the reference is
switched off (its currents die away with TRIP_TAU_S and it draws nothing; the bridge's
diodes are taken not to conduct, i.e. the back-EMF stays below the link or a contactor
opens), and the speed loop's torque goes to the motors of the healthy links in proportion
(the torque limit is each motor's current limit), so one string carries the fan after the
other is lost. Nothing recharges a dead link, so the switch-off holds without a latch.
Below DERATE_FULL_PU of the reference a drive also derates its torque limit (the magnet
torque at the current limit), linearly to none at DERATE_ZERO_PU: a healthy string asked for more than its generator's current limit gives
then settles its link a few percent low instead of collapsing (a constant-power load on a
current-limited source has no equilibrium).

Faults (`DetailedInputs`): `gen_on` 0 blocks a generator's bridge (a generator trip: its
currents decay with TRIP_TAU_S); `connected` 0 opens a string's cable breaker (the current
is quenched with BREAKER_TAU_S); `fault_G` a conductance [S] from the rectifier link to
ground (a DC short through a current limiter).

Integration: classic Runge-Kutta at a fixed step (default DT_S = 20 µs). The fastest
dynamics are the current loops and the cable-link resonance, a few thousand rad/s; RK4 at
20 µs puts them at |λ·dt| ≈ 0.1, inside its stability region (2.8) by a factor of 25 and
accurate to about 1e-6 per step, while an implicit solver's Jacobian solve per step would cost
more than the four explicit stages. Inputs (from the transient's grid) are linear in time
inside each of its intervals.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.electrical.detailed_battery import (DetailedBattery, DetailedBatteryState, battery_derivatives,
                                                      battery_initial, battery_signals)
from turboelectric.electrical.converters import BridgeParams, DeviceClass, dc_current, limit_voltage, size_bridge
from turboelectric.electrical.drive_control import (CurrentLoopGains, SpeedLoopGains, VoltageLoopGains,
                                                    current_loop_gains, current_references, decoupling_voltages,
                                                    speed_loop_gains, voltage_loop_gains)
from turboelectric.electrical.machines import (PMSMParams, SizingRule, current_derivatives, electromagnetic_torque,
                                               friction_torque, size_pmsm)
from turboelectric import ode

DT_S = 20e-6
UNDERVOLTAGE_FRACTION = 0.8
TRIP_TAU_S = 1e-3
BREAKER_TAU_S = 0.5e-3
REFERENCE_TAU_S = 1e-3  # the rate limiter's tracking time constant inside its slope limits
DERATE_FULL_PU = 0.95
DERATE_ZERO_PU = 0.85


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedString:
    """One string's parts (every leaf may carry a leading axis of 2, one per string)."""

    generator: PMSMParams
    gen_bridge: BridgeParams
    gen_current: CurrentLoopGains
    voltage: VoltageLoopGains
    C_rect: float
    R_cable: float
    L_cable: float
    C_inv: float
    motor: PMSMParams
    motor_bridge: BridgeParams
    motor_current: CurrentLoopGains


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedSystem:
    """Both strings (leaves stacked on a leading axis of 2) and the tail-fan shaft: J_fan the
    fan rotor alone [kg·m²] (the motors' rotors are in the strings), the speed loop; battery
    a pack on each rectifier link (electrical.detailed_battery), None: none, as published."""

    strings: DetailedString
    J_fan: float
    speed: SpeedLoopGains
    battery: DetailedBattery | None = None

    @property
    def J_shaft(self):
        return self.J_fan + jnp.sum(self.strings.motor.J)


@dataclass(frozen=True)
class LinkSizing:
    """DC links and cable (*assumed* where not from the paper).

    V_dc: the bus voltage [V] (paper: 1 kV); eff_cable: the cable's efficiency at rated
    current (paper Table 2: 0.996), which sets R; L_per_R_s: the cable's L/R time constant
    [s] (a 20 m two-conductor run of the order of 0.5 µH/m against its few milliohms);
    stability_margin: each link's capacitance over the least that keeps a constant-power
    load on the cable's L-R stable, C > L·P/(R·V²) (Middlebrook's condition for the
    series-R LC filter), so the inverter, which regulates its motor's power, cannot make
    the link ring."""

    V_dc: float = 1000.0
    eff_cable: float = 0.996
    L_per_R_s: float = 3.0e-3
    stability_margin: float = 2.0


def starc_abl_detailed(gen_rated_W: float, gen_rpm: float, motor_rated_W: float, motor_rpm: float,
                       J_fan: float, accel_max: float, decel_max: float, *, motor_J: float | None = None,
                       machine_rule: SizingRule = SizingRule(), devices: DeviceClass = DeviceClass(),
                       links: LinkSizing = LinkSizing()) -> DetailedSystem:
    """The detailed system from the ratings: generators of gen_rated_W at gen_rpm, motors of
    motor_rated_W at motor_rpm (each machine's base speed), the fan rotor's inertia and the
    speed reference's slope limits [rad/s²]. Every parameter follows from the sizing rules
    (machines.size_pmsm, converters.size_bridge, LinkSizing) and the bandwidth rules
    (drive_control); motor_J, when given, replaces the sizing rule's rotor inertia (to share
    a shaft with another model of the same tail fan)."""
    gen = size_pmsm(gen_rated_W, gen_rpm, links.V_dc, machine_rule)
    mot = size_pmsm(motor_rated_W, motor_rpm, links.V_dc, machine_rule)
    if motor_J is not None:
        mot = dataclasses.replace(mot, J=float(motor_J))
    gb = size_bridge(gen.I_max / machine_rule.current_margin, devices)
    mb = size_bridge(mot.I_max / machine_rule.current_margin, devices)
    P_cable = motor_rated_W / (machine_rule.eff * 0.98 * links.eff_cable)
    R = (1.0 - links.eff_cable) * links.V_dc ** 2 / P_cable
    L = links.L_per_R_s * R
    C = links.stability_margin * L * P_cable / (R * links.V_dc ** 2)
    gc = current_loop_gains(gen, devices.f_sw)
    mc = current_loop_gains(mot, devices.f_sw)
    one = DetailedString(generator=gen, gen_bridge=gb, gen_current=gc, voltage=voltage_loop_gains(C, links.V_dc, gc.omega_c),
                         C_rect=C, R_cable=R, L_cable=L, C_inv=C, motor=mot, motor_bridge=mb, motor_current=mc)
    both = jax.tree_util.tree_map(lambda v: jnp.stack([jnp.asarray(v, float)] * 2), one)
    J_shaft = J_fan + 2.0 * mot.J
    return DetailedSystem(strings=both, J_fan=J_fan, speed=speed_loop_gains(J_shaft, mc.omega_c, accel_max, decel_max))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedState:
    """Per string (2,): i_dg, i_qg generator currents [A]; xg_d, xg_q their PI integrators
    [V]; xv the voltage PI integrator [W]; V_r, V_i rectifier- and inverter-side link
    voltages [V]; i_c cable current [A]; i_dm, i_qm motor currents [A]; xm_d, xm_q [V].
    Shaft: omega tail-fan speed, omega_ref the rate-limited reference, omega_f the filtered
    feedback [rad/s]; x_speed the speed PI integrator [N·m]; battery the packs' and their
    converters' states where the system has packs."""

    i_dg: jax.Array
    i_qg: jax.Array
    xg_d: jax.Array
    xg_q: jax.Array
    xv: jax.Array
    V_r: jax.Array
    i_c: jax.Array
    V_i: jax.Array
    i_dm: jax.Array
    i_qm: jax.Array
    xm_d: jax.Array
    xm_q: jax.Array
    omega: jax.Array
    omega_ref: jax.Array
    omega_f: jax.Array
    x_speed: jax.Array
    battery: DetailedBatteryState | None = None


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DetailedInputs:
    """What drives the model at one instant: omega_gen (2,) generator (low-spool) speeds,
    omega_cmd the tail-fan speed command and omega_load the speed at which T_load, the fan's
    absorbed torque, was taken [rad/s, N·m]; gen_on, connected (2,) 1 healthy, 0 tripped /
    open; fault_G (2,) short-circuit conductance on the rectifier links [S]. fan_N, fan_Q
    (K,), when given, are the fan's map as a table of torque [N·m] against increasing
    shaft speed [rad/s] (module notes), and omega_load, T_load are then not used."""

    omega_gen: jax.Array
    omega_cmd: jax.Array
    omega_load: jax.Array
    T_load: jax.Array
    gen_on: jax.Array
    connected: jax.Array
    fault_G: jax.Array
    fan_N: jax.Array | None = None
    fan_Q: jax.Array | None = None


def _pi_voltage(gains_Kp, gains_Ki, err, x, ff):
    return gains_Kp * err + x + ff, gains_Ki * err


def fan_torque(u: DetailedInputs, omega):
    """The fan's absorbed torque at shaft speed omega [N·m] (module notes)."""
    if u.fan_Q is None:
        return u.T_load * (omega / jnp.maximum(u.omega_load, 1e-6)) ** 2
    N, Q = u.fan_N, u.fan_Q
    below = Q[0] * (omega / N[0]) ** 2
    above = Q[-1] * (omega / N[-1]) ** 2
    return jnp.where(omega < N[0], below, jnp.where(omega > N[-1], above, jnp.interp(omega, N, Q)))


def _motor_shares(sys: DetailedSystem, x: DetailedState):
    healthy = (x.V_i > UNDERVOLTAGE_FRACTION * sys.strings.voltage.V_ref).astype(float)
    return healthy / jnp.maximum(jnp.sum(healthy), 1.0), healthy


def signals(sys: DetailedSystem, x: DetailedState, u: DetailedInputs) -> dict:
    """Everything the derivatives need and the records show, at one instant."""
    s = sys.strings
    g = sys.speed
    # speed loop
    e_w = x.omega_ref - x.omega_f
    T_total = g.Kp * e_w + x.x_speed
    share, healthy = _motor_shares(sys, x)
    v_pu = x.V_i / s.voltage.V_ref
    derate = jnp.clip((v_pu - DERATE_ZERO_PU) / (DERATE_FULL_PU - DERATE_ZERO_PU), 0.0, 1.0)
    T_limit = derate * 1.5 * s.motor.pole_pairs * s.motor.psi_pm * s.motor.I_max
    T_m_ref = jnp.clip(share * T_total, -T_limit, T_limit)
    # motors
    idm_ref, iqm_ref, T_m_avail = jax.vmap(current_references, in_axes=(0, 0, None, 0))(s.motor, T_m_ref, x.omega, x.V_i)
    ffd, ffq = jax.vmap(decoupling_voltages, in_axes=(0, 0, 0, None))(s.motor, x.i_dm, x.i_qm, x.omega)
    vmd_cmd, dxm_d = _pi_voltage(s.motor_current.Kp_d, s.motor_current.Ki_d, idm_ref - x.i_dm, x.xm_d, ffd)
    vmq_cmd, dxm_q = _pi_voltage(s.motor_current.Kp_q, s.motor_current.Ki_q, iqm_ref - x.i_qm, x.xm_q, ffq)
    vmd, vmq, m_lim = limit_voltage(vmd_cmd, vmq_cmd, x.V_i)
    T_m = jax.vmap(electromagnetic_torque)(s.motor, x.i_dm, x.i_qm)
    i_inv = jax.vmap(dc_current)(s.motor_bridge, vmd, vmq, x.i_dm, x.i_qm, x.V_i)
    # generators: the rectifier holds V_r with the generator's power, the link's output fed forward
    e_v = s.voltage.V_ref - x.V_r
    P_ref = s.voltage.Kp * e_v + x.xv + x.V_r * x.i_c
    w_g = jnp.maximum(u.omega_gen, 1.0)
    idg_ref, iqg_ref, _ = jax.vmap(current_references)(s.generator, -P_ref / w_g, w_g, x.V_r)
    ffd_g, ffq_g = jax.vmap(decoupling_voltages)(s.generator, x.i_dg, x.i_qg, u.omega_gen)
    vgd_cmd, dxg_d = _pi_voltage(s.gen_current.Kp_d, s.gen_current.Ki_d, idg_ref - x.i_dg, x.xg_d, ffd_g)
    vgq_cmd, dxg_q = _pi_voltage(s.gen_current.Kp_q, s.gen_current.Ki_q, iqg_ref - x.i_qg, x.xg_q, ffq_g)
    vgd, vgq, g_lim = limit_voltage(vgd_cmd, vgq_cmd, x.V_r)
    T_g = jax.vmap(electromagnetic_torque)(s.generator, x.i_dg, x.i_qg)
    i_rect = jnp.where(u.gen_on > 0.5, -jax.vmap(dc_current)(s.gen_bridge, vgd, vgq, x.i_dg, x.i_qg, x.V_r), 0.0)
    fric_g = jax.vmap(friction_torque)(s.generator, u.omega_gen)
    fric_m = jax.vmap(friction_torque, in_axes=(0, None))(s.motor, x.omega)
    T_fan = fan_torque(u, x.omega)
    return {"T_total": T_total, "T_m_ref": T_m_ref, "T_m_avail": T_m_avail, "healthy": healthy,
            "vmd": vmd, "vmq": vmq, "m_lim": m_lim, "dxm_d": dxm_d, "dxm_q": dxm_q, "T_m": T_m, "i_inv": i_inv,
            "e_v": e_v, "P_ref": P_ref, "vgd": vgd, "vgq": vgq, "g_lim": g_lim, "dxg_d": dxg_d, "dxg_q": dxg_q,
            "T_g": T_g, "i_rect": i_rect, "fric_g": fric_g, "fric_m": fric_m, "T_fan": T_fan,
            # the comparison's quantities: generator shaft power (what the GTF gives), each motor's
            # electrical input and shaft output, the fan's absorbed power
            "P_gen_shaft": (fric_g - T_g) * u.omega_gen, "P_motor_elec": healthy * 1.5 * (vmd * x.i_dm + vmq * x.i_qm),
            "P_motor_shaft": (T_m - fric_m) * x.omega, "P_fan": T_fan * x.omega}


def derivatives(sys: DetailedSystem, x: DetailedState, u: DetailedInputs) -> DetailedState:
    """dx/dt of the whole system (module notes)."""
    s = sys.strings
    g = sys.speed
    q = signals(sys, x, u)
    didm, diqm = jax.vmap(current_derivatives, in_axes=(0, 0, 0, 0, 0, None))(s.motor, x.i_dm, x.i_qm, q["vmd"],
                                                                             q["vmq"], x.omega)
    # a drive whose link is under voltage is switched off: its motor's currents die away
    drive = q["healthy"]
    didm = drive * didm - (1.0 - drive) * x.i_dm / TRIP_TAU_S
    diqm = drive * diqm - (1.0 - drive) * x.i_qm / TRIP_TAU_S
    didg, diqg = jax.vmap(current_derivatives)(s.generator, x.i_dg, x.i_qg, q["vgd"], q["vgq"], u.omega_gen)
    # a blocked bridge: the generator's currents die away, its loops hold
    on = u.gen_on
    didg = on * didg - (1.0 - on) * x.i_dg / TRIP_TAU_S
    diqg = on * diqg - (1.0 - on) * x.i_qg / TRIP_TAU_S
    # integrators stop while their bridge is at its voltage limit (anti-windup) or blocked
    hold_m = jnp.where(q["m_lim"], 0.0, 1.0) * drive
    hold_g = jnp.where(q["g_lim"], 0.0, 1.0) * on
    di_c = jnp.where(u.connected > 0.5, (x.V_r - x.V_i - s.R_cable * x.i_c) / s.L_cable, -x.i_c / BREAKER_TAU_S)
    dV_r = (q["i_rect"] - x.i_c - u.fault_G * x.V_r) / s.C_rect
    dbat = None
    if sys.battery is not None:
        dbat, i_pack = battery_derivatives(sys.battery, x.battery, x.V_r)
        dV_r = dV_r + i_pack / s.C_rect
    dV_i = (x.i_c - drive * q["i_inv"]) / s.C_inv
    domega = (jnp.sum(q["T_m"] - q["fric_m"]) - q["T_fan"]) / sys.J_shaft
    slope = jnp.clip((u.omega_cmd - x.omega_ref) / REFERENCE_TAU_S, -g.decel_max, g.accel_max)
    # the speed integrator stops when the motors cannot give more torque (anti-windup)
    T_room = jnp.sum(q["T_m_avail"] * q["healthy"]) - q["T_total"] * jnp.any(q["healthy"] > 0)
    e_w = x.omega_ref - x.omega_f
    hold_s = jnp.where((jnp.abs(T_room) > 1e-9 * jnp.abs(q["T_total"]) + 1e-6) & (e_w * q["T_total"] > 0), 0.0, 1.0)
    return DetailedState(i_dg=didg, i_qg=diqg, xg_d=hold_g * q["dxg_d"], xg_q=hold_g * q["dxg_q"],
                         xv=on * s.voltage.Ki * q["e_v"], V_r=dV_r, i_c=di_c, V_i=dV_i, i_dm=didm, i_qm=diqm,
                         xm_d=hold_m * q["dxm_d"], xm_q=hold_m * q["dxm_q"], omega=domega, omega_ref=slope,
                         omega_f=(x.omega - x.omega_f) / g.tau_filter, x_speed=hold_s * g.Ki * e_w, battery=dbat)


def rk4_step(sys: DetailedSystem, x: DetailedState, u0: DetailedInputs, u1: DetailedInputs, dt: float) -> DetailedState:
    """One classic Runge-Kutta step from the inputs u0 at its start to u1 at its end."""
    um = jax.tree_util.tree_map(lambda a, b: 0.5 * (a + b), u0, u1)
    inputs = {0.0: u0, 0.5: um, 1.0: u1}
    return ode.rk4_step(lambda x, c: derivatives(sys, x, inputs[c]), x, dt)


def initial_state(sys: DetailedSystem, u: DetailedInputs) -> DetailedState:
    """A first guess at the steady state of inputs u: the fan at its commanded speed, the
    motors sharing its torque, every link at its reference, the integrators at what the
    steady state needs. `settle` then removes what the guess leaves out (losses, limits)."""
    s = sys.strings
    V = s.voltage.V_ref
    w = u.omega_cmd
    share = u.connected / jnp.maximum(jnp.sum(u.connected), 1.0)
    T_m = share * (fan_torque(u, w) + jax.vmap(friction_torque, in_axes=(0, None))(s.motor, w))
    idm, iqm, _ = jax.vmap(current_references, in_axes=(0, 0, None, 0))(s.motor, T_m, w, V)
    P_m = T_m * w
    i_c = P_m / (V * 0.98 * 0.96)
    V_i = V - s.R_cable * i_c
    P_link = V * i_c
    w_g = jnp.maximum(u.omega_gen, 1.0)
    idg, iqg, _ = jax.vmap(current_references)(s.generator, -P_link / w_g, w_g, V)
    ffd_m, ffq_m = jax.vmap(decoupling_voltages, in_axes=(0, 0, 0, None))(s.motor, idm, iqm, w)
    ffd_g, ffq_g = jax.vmap(decoupling_voltages)(s.generator, idg, iqg, u.omega_gen)
    z = jnp.zeros(2)
    return DetailedState(i_dg=idg, i_qg=iqg, xg_d=s.generator.R_s * idg, xg_q=s.generator.R_s * iqg, xv=z, V_r=V,
                         i_c=i_c, V_i=V_i, i_dm=idm, i_qm=iqm, xm_d=s.motor.R_s * idm, xm_q=s.motor.R_s * iqm,
                         omega=w, omega_ref=u.omega_cmd, omega_f=w, x_speed=jnp.sum(T_m),
                         battery=None if sys.battery is None else battery_initial(sys.battery))


def settle(sys: DetailedSystem, u: DetailedInputs, seconds: float = 0.3, dt: float = DT_S) -> DetailedState:
    """The steady state of constant inputs u: from `initial_state`, run `seconds` with u held
    (the slowest loop, the speed loop at a few tens of rad/s, decays by e^-10 in 0.3 s)."""
    n = int(round(seconds / dt))

    def body(x, _):
        return rk4_step(sys, x, u, u, dt), None

    return jax.lax.scan(body, initial_state(sys, u), None, length=n)[0]


RECORD = ("P_gen_shaft", "P_motor_elec", "P_motor_shaft", "P_fan", "V_r", "V_i", "omega", "T_m", "i_c", "i_dm",
          "i_qm", "T_fan", "omega_ref")


def _record(sys, x, u):
    q = signals(sys, x, u)
    rec = {"P_gen_shaft": q["P_gen_shaft"], "P_motor_elec": q["P_motor_elec"], "P_motor_shaft": q["P_motor_shaft"],
           "P_fan": q["P_fan"], "V_r": x.V_r, "V_i": x.V_i, "omega": x.omega, "T_m": q["T_m"], "i_c": x.i_c,
           "i_dm": x.i_dm, "i_qm": x.i_qm, "T_fan": q["T_fan"], "omega_ref": x.omega_ref}
    if sys.battery is not None:
        # with packs: each one's power into its link and at its terminals [W], its current [A], SOC
        _, v_pack, i_bus = battery_signals(sys.battery, x.battery, x.V_r)
        rec.update({"P_battery": x.V_r * i_bus, "P_pack": v_pack * x.battery.bridge.i_L,
                    "I_pack": x.battery.bridge.i_L, "SOC": x.battery.pack.SOC})
    return rec


def simulate(sys: DetailedSystem, x0: DetailedState, inputs: DetailedInputs, sample_dt: float, dt: float = DT_S):
    """Run through `inputs` (leaves with a leading time axis on a grid of sample_dt [s]),
    RK4 at dt inside each interval, inputs linear in between. Returns (final state, records
    at every grid point after the first: `RECORD` names, each (n - 1, ...), and with packs
    P_battery, P_pack, I_pack, SOC (2,))."""
    m = max(1, int(round(sample_dt / dt)))
    h = sample_dt / m
    u_prev = jax.tree_util.tree_map(lambda v: v[:-1], inputs)
    u_next = jax.tree_util.tree_map(lambda v: v[1:], inputs)

    def interval(x, uu):
        ua, ub = uu

        def micro(x, k):
            a = jax.tree_util.tree_map(lambda p, q: p + (q - p) * (k / m), ua, ub)
            b = jax.tree_util.tree_map(lambda p, q: p + (q - p) * ((k + 1) / m), ua, ub)
            return rk4_step(sys, x, a, b, h), None

        x = jax.lax.scan(micro, x, jnp.arange(m, dtype=float))[0]
        return x, _record(sys, x, ub)

    return jax.lax.scan(interval, x0, (u_prev, u_next))
