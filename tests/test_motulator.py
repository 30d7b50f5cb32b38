"""The detailed drive against an independent motor-drive simulator, motulator (Aalto
University's continuous-time machine models under discrete-time control, integrated with
scipy's solve_ivp).

Ours: the whole detailed system (both strings, the generators at the low spool's design
speed holding the links) with the tail-fan motors sized by machines.size_pmsm.
motulator: the same PMSM (R, L_d, L_q, ψ, pole pairs, and one motor's viscous and Coulomb
friction) on a stiff 1 kV bus through its lossless averaged converter (our bridge's AC side
is lossless too: its losses are drawn from the link, and the link stays where it touches
the AC side through neither the torque derating nor the voltage limit, which the test
checks), its own current-vector control at our current loops' bandwidth, and a PI speed
loop with our gains. The two motors on our shaft carry equal currents, so motulator's
single machine turns half the shaft's inertia (J) against half the load, under half the
speed loop's gains (the same bandwidth), and its currents and torque are one motor's.

What is made equivalent, and why:
- the speed loop: motulator's PI (k_t = k_p, the 1DOF form) with our Kp, Ki; its speed
  feedback through our first-order filter (motulator's drives feed back the raw speed);
- the current loops: motulator's flux-linkage complex-vector PI at our ω_c, with the
  stator's R drop fed forward, which is what our PI's zero at R/L does (motulator's stock
  design leaves R to its integrator, whose lag behind the R drop then shows in the
  currents' transients);
- MTPA: motulator's own locus, tabulated finer than its default 20 points (between which
  its linear interpolation leaves i_d off the locus by a visible part of the i_d step);
- the speed reference: our command's step through the reference's slope limit and its
  tracking lag (detailed.REFERENCE_TAU_S), written here in closed form, and checked against
  our model's own reference.

motulator's control is sampled (SAMPLE_MOTULATOR_S, with its one-sample computational delay
and zero-order hold) where ours is continuous: the differences left shrink in proportion to
its sample time (halving it halves them), so what remains is its discretization.

Metric: the largest |ours − motulator| over the run, for speed relative to the step's own
speed excursion (the commanded step, or the load step's dip), for torque, i_d and i_q
relative to that signal's excursion (max − min) in motulator's response; goal < 1 %.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import motulator.drive.model as motulator_model
from motulator.common.control import PIController, PWM
from motulator.drive.control import sm as mc
from motulator.drive.utils import SynchronousMachinePars

import turboelectric  # noqa: F401  (float64)
from turboelectric.electrical.detailed import REFERENCE_TAU_S, DetailedInputs, settle, simulate, starc_abl_detailed
from turboelectric.systems.parameters import GTFDesignInputs

GEN_RPM = GTFDesignInputs().N_L_rpm
MOTOR_W, MOTOR_RPM = 1.3e6, 2433.0  # one tail-fan motor at the fan's speed at sea-level static maximum power
J_FAN = 18.0  # [kg·m²] the fan rotor alone
ACCEL = 100.0  # [rad/s²] the speed reference's slope limit
V_DC = 1000.0
SAMPLE_S = 20e-6  # our input and record grid (one integrator step)
SAMPLE_MOTULATOR_S = 2.5e-6
T_STEP = 5e-3
T_END = 0.045
W0_PU = 0.6  # of base speed: below it the drive runs MTPA, far from the voltage limit
SPEED_STEP = 2.0  # [rad/s]
LOAD_PU = (0.8, 1.3)  # shaft load before / after the load step, in one motor's rated torque
TOLERANCE = 0.01

SYSTEM = starc_abl_detailed(1.44e6, GEN_RPM, MOTOR_W, MOTOR_RPM, J_FAN, ACCEL, ACCEL)
MOTOR = jax.tree_util.tree_map(lambda v: float(v[0]), SYSTEM.strings.motor)
OMEGA_C = float(SYSTEM.strings.motor_current.omega_c[0])
SPEED = jax.tree_util.tree_map(float, SYSTEM.speed)
J_SHAFT = float(SYSTEM.J_shaft)
W0 = W0_PU * MOTOR.omega_rated
T_RATED = MOTOR.P_rated_W / MOTOR.omega_rated


def _edge(t):
    # our inputs are linear in time inside each sample interval: a step rises over the one before T_STEP
    return np.clip((t - (T_STEP - SAMPLE_S)) / SAMPLE_S, 0.0, 1.0)


CASES = {  # (speed step [rad/s], load before, after [N·m] on the shaft)
    "speed step": (SPEED_STEP, LOAD_PU[0] * T_RATED, LOAD_PU[0] * T_RATED),
    "load step": (0.0, LOAD_PU[0] * T_RATED, LOAD_PU[1] * T_RATED),
}


def _load(case, t):
    _, a, b = CASES[case]
    return a + (b - a) * _edge(t)


def _reference(case, t):
    """Our command's step through the slope limit ACCEL and the tracking lag τ: the slope
    limit takes over once the command leads the reference by ACCEL·τ (within the rising
    interval), the reference ramps at ACCEL until it is within ACCEL·τ of the command, then
    closes the rest exponentially with τ."""
    dw = CASES[case][0]
    if dw == 0.0:
        return np.full_like(t, W0)
    t_c = T_STEP - SAMPLE_S + SAMPLE_S * ACCEL * REFERENCE_TAU_S / dw
    t_e = t_c + (dw - ACCEL * REFERENCE_TAU_S) / ACCEL
    ramp = W0 + ACCEL * np.clip(t - t_c, 0.0, None)
    tail = W0 + dw - ACCEL * REFERENCE_TAU_S * np.exp(-np.clip(t - t_e, 0.0, None) / REFERENCE_TAU_S)
    return np.where(t < t_e, ramp, tail)


@jax.jit
def _run_ours(u):
    x0 = settle(SYSTEM, jax.tree_util.tree_map(lambda v: v[0], u))
    return simulate(SYSTEM, x0, u, SAMPLE_S)[1]


def ours(case):
    t = np.arange(int(round(T_END / SAMPLE_S)) + 1) * SAMPLE_S
    n = t.size
    cmd = W0 + CASES[case][0] * _edge(t)
    load = _load(case, t)
    # the load as a map table of constant torque over the speeds the run can reach (motulator's is time alone)
    u = DetailedInputs(omega_gen=jnp.full((n, 2), GEN_RPM * np.pi / 30.0), omega_cmd=jnp.asarray(cmd),
                       omega_load=jnp.asarray(cmd), T_load=jnp.asarray(load), gen_on=jnp.ones((n, 2)),
                       connected=jnp.ones((n, 2)), fault_G=jnp.zeros((n, 2)),
                       fan_N=jnp.asarray(np.broadcast_to([0.5 * W0, 1.5 * W0], (n, 2))),
                       fan_Q=jnp.asarray(np.repeat(load[:, None], 2, axis=1)))
    rec = {k: np.asarray(v) for k, v in _run_ours(u).items()}
    return t[1:], {"speed": rec["omega"], "torque": rec["T_m"][:, 0], "i_d": rec["i_dm"][:, 0],
                   "i_q": rec["i_qm"][:, 0], "omega_ref": rec["omega_ref"], "V_i": rec["V_i"]}


class _FilteredSpeedControl(mc.CurrentVectorControl):
    """motulator's current-vector control with our speed feedback filter (first order,
    discretized exactly for a held input)."""

    def __init__(self, *args, tau_filter, w_f0, **kwargs):
        super().__init__(*args, **kwargs)
        self._a = 1.0 - np.exp(-self.T_s / tau_filter)
        self._w_f = w_f0

    def get_mechanical_measurements(self, fbk, mdl):
        fbk = super().get_mechanical_measurements(fbk, mdl)
        w, fbk.w_m = fbk.w_m, self._w_f
        self._w_f += self._a * (w - self._w_f)
        return fbk


class _RDropFedForward(mc.CurrentController):
    """motulator's current controller with the stator's R drop fed forward (module notes)."""

    def __init__(self, par, alpha_c):
        super().__init__(par, alpha_c)
        self._R = par.R_s

    def output(self, ref_i, i, u_ff=0):
        return super().output(ref_i, i, u_ff + self._R * i)


def motulator(case, T_s=SAMPLE_MOTULATOR_S):
    m = MOTOR
    par = SynchronousMachinePars(n_p=int(m.pole_pairs), R_s=m.R_s, L_d=m.L_d, L_q=m.L_q, psi_f=m.psi_pm)
    cfg = mc.CurrentReferenceCfg(par, max_i_s=m.I_max, nom_w_m=m.pole_pairs * m.omega_rated)
    cfg.mtpa_i_sd = mc.TorqueCharacteristics(par).mtpa_locus(m.I_max, m.psi_pm, N=400).i_sd_vs_tau_M
    # one motor's steady state before the step, so the run starts where ours does (settled)
    T_gap = 0.5 * CASES[case][1] + m.B * W0 + m.T_coulomb
    i_d = float(cfg.mtpa_i_sd(T_gap))
    i_q = T_gap / (1.5 * m.pole_pairs * (m.psi_pm + (m.L_d - m.L_q) * i_d))
    psi = m.L_d * i_d + m.psi_pm + 1j * m.L_q * i_q
    w_e = m.pole_pairs * W0
    u_s = m.R_s * (i_d + 1j * i_q) + 1j * w_e * psi
    # our friction is viscous plus Coulomb: the Coulomb part is constant at a positive speed
    mech = motulator_model.StiffMechanicalSystem(J=0.5 * J_SHAFT, B_L=m.B,
                                                 tau_L=lambda t: m.T_coulomb + 0.5 * _load(case, t))
    mech.state.w_M = W0
    mdl = motulator_model.Drive(motulator_model.VoltageSourceConverter(u_dc=V_DC),
                                motulator_model.SynchronousMachine(par, psi_s0=psi), mech)
    ctrl = _FilteredSpeedControl(par, cfg, T_s=T_s, alpha_c=OMEGA_C, sensorless=False, tau_filter=SPEED.tau_filter,
                                 w_f0=w_e)
    ctrl.speed_ctrl = PIController(0.5 * SPEED.Kp, 0.5 * SPEED.Ki, max_u=1.5 * m.pole_pairs * m.psi_pm * m.I_max)
    ctrl.current_ctrl = _RDropFedForward(par, OMEGA_C)
    ctrl.speed_ctrl.u_i = T_gap
    ctrl.current_reference.ref_i_sd = i_d
    ctrl.current_ctrl.u_i = u_s + OMEGA_C * (psi - m.psi_pm) - m.R_s * (i_d + 1j * i_q)
    # the computational delay and the modulator start in steady state too: the duty ratios of the
    # sample before t = 0, advanced by the modulator's own angle compensation
    u_prev = u_s * np.exp(0.5j * w_e * T_s)
    ctrl.pwm = PWM(u_cs0=u_prev)
    mdl.delay.data = [list(ctrl.pwm.duty_ratios(u_prev, V_DC))]
    ctrl.ref.w_m = lambda t: m.pole_pairs * float(_reference(case, np.asarray(t, float)))
    motulator_model.Simulation(mdl, ctrl).simulate(t_stop=T_END)
    t, first = np.unique(mdl.mechanics.data.t, return_index=True)
    return t, {"speed": mdl.mechanics.data.w_M[first], "torque": mdl.machine.data.tau_M[first],
               "i_d": mdl.machine.data.i_s.real[first], "i_q": mdl.machine.data.i_s.imag[first]}


def differences(case):
    """Each signal's largest |ours − motulator| relative to its excursion (module notes),
    with the references' agreement and our link voltages."""
    t, a = ours(case)
    tm, b = motulator(case)
    b = {k: np.interp(t, tm, v) for k, v in b.items()}
    scale = {"speed": CASES[case][0] or np.ptp(b["speed"])}
    out = {k: float(np.max(np.abs(a[k] - b[k])) / scale.get(k, np.ptp(b[k])))
           for k in ("speed", "torque", "i_d", "i_q")}
    out["reference"] = float(np.max(np.abs(a["omega_ref"] - _reference(case, t))))
    out["V_i"] = (float(np.min(a["V_i"])), float(np.max(a["V_i"])))
    out["excursion"] = {k: float(np.ptp(b[k])) for k in ("speed", "torque", "i_d", "i_q")}
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_detailed_drive_agrees_with_motulator(case):
    t0 = time.perf_counter()
    d = differences(case)
    print(case, d, f"{time.perf_counter() - t0:.1f} s")
    # the same input on both sides: our reference is the closed form motulator is given
    assert d["reference"] < 1e-3 * max(CASES[case][0], 1.0)
    # our links stay where they do not touch the motor's AC side: above the torque derating, and far
    # above the voltage 0.6 of base speed needs
    lo, hi = d["V_i"]
    assert 0.95 * V_DC < lo and hi < 1.05 * V_DC
    # the responses are responses (a step that moved nothing would agree trivially)
    assert d["excursion"]["torque"] > 0.1 * T_RATED and d["excursion"]["i_q"] > 0.05 * MOTOR.I_max
    for k in ("speed", "torque", "i_d", "i_q"):
        assert d[k] < TOLERANCE, (case, k, d[k])
