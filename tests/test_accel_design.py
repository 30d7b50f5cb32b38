"""The acceleration budget from the HPC stall margin (control.accel_design): Newton's second
law on the HP spool with the inertia computed here from AGTF30's published value, and the
acceleration line meeting the steady line where the floor is the steady margin."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.api import design_point
from turboelectric.control.accel_design import acceleration_budget
from turboelectric.solvers.newton import newton_solve
from turboelectric.systems.gtf import evaluate
from turboelectric.systems.gtf_design import design_guess
from turboelectric.systems.operating import baseline_inputs

NFC = jnp.array([70.0, 90.0])


@pytest.fixture(scope="module")
def sls(system):
    return baseline_inputs(jnp.zeros(2), jnp.zeros(2), NFC)


@pytest.fixture(scope="module")
def budget(system, sls):
    return acceleration_budget(system, sls, NFC, 10.0)


def _point(tree, k):
    return jax.tree_util.tree_map(lambda v: v[k] if jnp.ndim(v) else v, tree)


def test_hp_torque_surplus_is_inertia_times_the_acceleration(system, sls, budget):
    # AGTF30: 2.52 kg·m² on the HP spool at 820.44 lbm/s inlet flow and BPR 23.7 (top of
    # climb); scaled to this engine's core flow by I ∝ W^2.5 (geometrically similar rotors)
    dp = design_point()
    core, core_agtf30 = dp["W_kg_s"] / (1.0 + dp["BPR"]), 820.44 * 0.45359237 / (1.0 + 23.7)
    I_H = 2.52 * (core / core_agtf30) ** 2.5
    assert np.all(np.asarray(budget.status) == 0)

    # the flow independents at the limit are not returned: solve the flow path again at the
    # frozen speeds and that fuel, then read the torque surplus (one program for both points)
    @jax.jit
    def surplus(u, N_L, N_H):
        def flow(x):
            r, torques, out = evaluate(system.gtf, u, x, N_L, N_H)
            return r, (torques, out)

        res = newton_solve(flow, design_guess(system.gtf)[:7], has_aux=True, max_iter=80)
        return res.status, res.aux

    for k in range(NFC.size):
        u = dataclasses.replace(_point(sls, k), Wf=budget.Wf_accel[k])
        status, (torques, out) = surplus(u, budget.N_L[k], budget.N_H[k])
        assert int(status) == 0
        assert float(torques[1]) / I_H == pytest.approx(float(budget.Ndot_max[k]), rel=1e-6)
        assert float(out.SM_HPC) == pytest.approx(10.0, abs=1e-6)
        assert float(budget.Wf_accel[k]) > float(budget.Wf_steady[k])  # acceleration takes extra fuel


def test_the_acceleration_line_meets_the_steady_line_at_the_steady_margin(system, sls, budget):
    # a floor at the steady margin itself leaves nothing to accelerate with
    at_steady = acceleration_budget(system, sls, NFC, float(budget.SM_HPC_steady[0]))
    assert abs(float(at_steady.Ndot_max[0])) < 1e-6 * float(budget.Ndot_max[0])
    assert float(at_steady.Wf_accel[0]) == pytest.approx(float(budget.Wf_steady[0]), rel=1e-8)
    # a higher floor spends less of the margin: less acceleration
    tighter = acceleration_budget(system, sls, NFC, 20.0)
    assert np.all(np.asarray(tighter.Ndot_max) < np.asarray(budget.Ndot_max))
    assert np.all(np.asarray(tighter.Ndot_max) > 0.0)


def test_accel_schedule_lookup_holds_its_knots_interpolates_between_and_traces():
    from turboelectric.control.accel_schedule import AccelSchedule, accel_limit
    from turboelectric.systems.envelope import grid_axes

    alts, mach, _ = grid_axes()
    n_alt, n_mach = mach.shape
    knots = np.broadcast_to(np.array([1800.0, 2000.0, 2400.0]), (n_alt, n_mach, 3)).copy()
    rates = np.zeros((n_alt, n_mach, 3))
    rates[..., :] = [100.0, 300.0, 1100.0]
    rates[2] *= 2.0  # one altitude row allows twice as much
    sch = AccelSchedule(alt_m=jnp.asarray(alts), mach=jnp.asarray(mach), NHc_knots=jnp.asarray(knots),
                        Ndot_corrected=jnp.asarray(rates), scale=jnp.asarray(1.0), SM_floor_pct=jnp.asarray(10.0),
                        budget_fraction=jnp.asarray(0.5))
    a0, m0 = float(alts[0]), float(mach[0, 0])
    assert float(accel_limit(sch, a0, m0, 2000.0)) == pytest.approx(300.0, rel=1e-12)
    assert float(accel_limit(sch, a0, m0, 2200.0)) == pytest.approx(700.0, rel=1e-12)  # halfway in speed
    assert float(accel_limit(sch, a0, m0, 3000.0)) == pytest.approx(1100.0, rel=1e-12)  # edge held
    a2 = float(alts[2])
    assert float(accel_limit(sch, a2, float(mach[2, 1]), 2000.0)) == pytest.approx(600.0, rel=1e-12)
    mid = 0.5 * (float(alts[1]) + a2)  # halfway between the rows: the rates' mean, Mach inside both rows
    m_mid = 0.5 * (max(mach[1, 0], mach[2, 0]) + min(mach[1, -1], mach[2, -1]))
    assert float(accel_limit(sch, mid, m_mid, 2000.0)) == pytest.approx(450.0, rel=1e-9)
    # traceable: the derivative with respect to the table's scale is the unscaled rate
    g = jax.jit(jax.grad(lambda k: accel_limit(dataclasses.replace(sch, scale=k), a0, m0, 2200.0)))(1.3)
    assert float(g) == pytest.approx(700.0, rel=1e-12)


@pytest.mark.slow
def test_the_pwlm_budget_lies_below_the_nonlinear_acceleration_line(system, ctrl):
    # the designed schedule reads its budget off the PWLM, to first order; the margin falls
    # faster than linearly as fuel is added at frozen speeds, so the first-order budget must
    # sit below the nonlinear line the Newton solve finds, and not far below it
    from types import SimpleNamespace

    from turboelectric.control.accel_design import linear_budget
    from turboelectric.control.schedules import scheduled_starc_inputs
    from turboelectric.systems.envelope import from_grid
    from turboelectric.systems.gtf_dynamics import LINEAR_OUTPUTS

    m = ctrl.pwlm.models
    sm = np.asarray(m.y_eq)[..., LINEAR_OUTPUTS.index("SM_HPC")]
    steady = SimpleNamespace(gtf=SimpleNamespace(outputs=SimpleNamespace(SM_HPC=from_grid(jnp.asarray(sm)))))
    lin = linear_budget(ctrl.pwlm, steady, 10.0)
    ip = [int(np.argmin(np.abs(np.asarray(ctrl.pwlm.power_pct) - n))) for n in (70.0, 90.0)]
    nfc = np.asarray(ctrl.pwlm.power_pct)[ip]
    u = jax.vmap(lambda n: scheduled_starc_inputs(ctrl.schedules, 0.0, 0.0, n).gtf1)(jnp.asarray(nfc))
    nonlinear = acceleration_budget(system, u, jnp.asarray(nfc), 10.0)
    assert np.all(np.asarray(nonlinear.status) == 0)
    # the Newton solve starts from the same steady point the PWLM was linearized at
    np.testing.assert_allclose(np.asarray(nonlinear.SM_HPC_steady), sm[0, 0, ip], rtol=1e-6)
    ratio = lin[0, 0, ip] / np.asarray(nonlinear.Ndot_max)
    assert np.all(ratio < 1.0) and np.all(ratio > 0.7), ratio
