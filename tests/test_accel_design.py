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
    for k in range(NFC.size):
        u = dataclasses.replace(_point(sls, k), Wf=budget.Wf_accel[k])
        # the flow independents at the limit are not returned: solve the flow path again at
        # the frozen speeds and that fuel, then read the torque surplus
        def flow(x, u=u, k=k):
            r, torques, out = evaluate(system.gtf, u, x, budget.N_L[k], budget.N_H[k])
            return r, (torques, out)

        res = newton_solve(flow, design_guess(system.gtf)[:7], has_aux=True, max_iter=80)
        torques, out = res.aux
        assert int(res.status) == 0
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
