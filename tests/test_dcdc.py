"""The battery's DC/DC converter (electrical/dcdc.py): the average model's losses and
limits, the switching-average current loop against its closed-form step response and its
power balance."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.electrical import dcdc
from turboelectric.ode import rk4_step

CONV = dcdc.DCDCConverter(P_rated_W=1.0e6, I_pack_max_A=1500.0)
HB = dcdc.HalfBridge(L_H=2.0e-4, R_ohm=0.01, bandwidth_rad_s=2000.0, I_max_A=1500.0)


def test_average_model_loses_power_both_ways():
    """Discharging the pack gives η of its power to the bus, charging it takes η of the
    bus's: the loss is (1 − η) of the larger side, never negative, zero at zero power."""
    for P in (-5e5, -1.0, 0.0, 1.0, 5e5):
        P_pack = float(dcdc.pack_power(CONV, P))
        loss = float(dcdc.loss(CONV, P))
        assert loss >= 0.0
        assert loss == pytest.approx((1 - CONV.eff) * max(abs(P_pack), abs(P)), rel=1e-12, abs=1e-12)


def test_limits_hold_the_rating_and_the_pack_current():
    """The bus power is held at the rating, or lower where the pack's voltage makes the
    current limit bind first: at 500 V, 1500 A of pack current is 1500·500·η delivered to
    the bus discharging and 1500·500/η taken from it charging; either way the pack current
    at the limit is the 1500 A."""
    assert float(dcdc.limit_bus_power(CONV, 2e6, 800.0)) == pytest.approx(1e6)
    assert float(dcdc.limit_bus_power(CONV, -2e6, 800.0)) == pytest.approx(-1e6)
    assert float(dcdc.limit_bus_power(CONV, 3e5, 800.0)) == pytest.approx(3e5)
    for sign in (1.0, -1.0):
        P_bus = dcdc.limit_bus_power(CONV, sign * 2e6, 500.0)
        assert abs(float(dcdc.pack_power(CONV, P_bus))) / 500.0 == pytest.approx(CONV.I_pack_max_A, rel=1e-12)


def _step(i_ref, v_pack, v_bus, t_end=4e-3, dt=1e-6):
    def rk4(s, _):
        s2 = rk4_step(lambda s, _: dcdc.derivatives(HB, s, i_ref, v_pack, v_bus), s, dt)
        return s2, (s2.i_L, dcdc.bus_current(HB, s2, i_ref, v_pack, v_bus))

    s0 = dcdc.HalfBridgeState(i_L=jnp.asarray(0.0), integral=jnp.asarray(0.0))
    n = round(t_end / dt)
    _, (i_L, i_bus) = jax.jit(lambda s: jax.lax.scan(rk4, s, None, length=n))(s0)
    return dt * np.arange(1, n + 1), np.asarray(i_L), np.asarray(i_bus)


@pytest.mark.parametrize("i_ref", [800.0, -400.0])
def test_current_loop_step_is_first_order_at_its_bandwidth(i_ref):
    """With the PI's zero on the inductor's pole the loop is ω_c/(s + ω_c): the inductor
    current follows i_ref·(1 − e^(−ω_c·t)) to 1e-6 of the step, discharging and charging."""
    t, i_L, _ = _step(i_ref, 800.0, 1000.0)
    exact = i_ref * (1.0 - np.exp(-HB.bandwidth_rad_s * t))
    assert np.max(np.abs(i_L - exact)) < 1e-6 * abs(i_ref)


def test_bus_receives_the_pack_power_less_the_conduction_loss():
    """Power balance of the average bridge in steady state: v_bus·i_bus = v_pack·i_L −
    R·i_L², what an average model's efficiency at this point stands for."""
    v_pack, v_bus, i_ref = 800.0, 1000.0, 800.0
    _, i_L, i_bus = _step(i_ref, v_pack, v_bus, t_end=8e-3)
    assert i_L[-1] == pytest.approx(i_ref, rel=1e-6)
    P_pack = v_pack * i_L[-1]
    assert v_bus * i_bus[-1] == pytest.approx(P_pack - HB.R_ohm * i_L[-1] ** 2, rel=1e-6)
    assert v_bus * i_bus[-1] < P_pack  # the conduction loss is a loss


def test_current_reference_is_held_at_the_limit():
    t, i_L, _ = _step(5000.0, 800.0, 1000.0, t_end=8e-3)
    assert i_L[-1] == pytest.approx(HB.I_max_A, rel=1e-6)


def test_a_held_duty_neither_winds_up_nor_leaves_an_offset():
    """Charging from a bus only 50 V above the pack: the step asks for more voltage than the
    bridge can apply, the duty is held at 0, and the current falls at the plant's own
    rate, L di/dt = v_pack − R·i − v_bus, not the loop's; then it comes onto the reference
    without passing it (no wound-up integral) and settles on it (no offset left to decay
    with L/R, 20 ms here)."""
    v_pack, v_bus, i_ref = 800.0, 850.0, -400.0
    t, i_L, _ = _step(i_ref, v_pack, v_bus, t_end=8e-3)
    k = 9  # 10 µs in: the duty held at 0
    assert (i_L[k] - i_L[k - 1]) / (t[k] - t[k - 1]) == pytest.approx(
        (v_pack - HB.R_ohm * i_L[k] - v_bus) / HB.L_H, rel=1e-3)
    assert np.min(i_L) >= i_ref * (1.0 + 1e-9)
    assert i_L[-1] == pytest.approx(i_ref, rel=1e-5)


def test_duty_is_finite_with_its_gradient_on_a_bus_at_zero_volts():
    s = dcdc.HalfBridgeState(i_L=jnp.asarray(10.0), integral=jnp.asarray(0.0))
    g = jax.grad(lambda v: dcdc.duty(HB, s, 100.0, 800.0, v))(0.0)
    assert np.isfinite(float(g)) and 0.0 <= float(dcdc.duty(HB, s, 100.0, 800.0, 0.0)) <= 1.0

