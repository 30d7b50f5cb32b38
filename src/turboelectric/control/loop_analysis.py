"""The designed loops checked in python-control, independently of the design's own reading
of its margins on a frequency grid (`control.pi_loop`): `loop_report` rebuilds the Fig. 8
loop of each node there and reads its margins, closed-loop poles and step response.
Analysis, not design: `control.gain_design` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax
import numpy as np

from turboelectric.control.pi_loop import GTF_LOOP, LoopSpec
from turboelectric.solvers.pwlm import PWLM

if TYPE_CHECKING:  # for the annotation only: control.gain_design, where GainTable lives, imports this module
    from turboelectric.control.gain_design import GainTable

__all__ = ["LoopReport", "loop_report"]


@dataclass(frozen=True)
class LoopReport:
    """python-control's view of designed loops, flat over the nodes asked for (numpy).

    index grid index of each node; gm_db [dB]; pm_deg [deg]; wc gain crossover [rad/s];
    w180 phase crossover [rad/s]; max_pole_real largest closed-loop pole real part [1/s];
    overshoot_pct [%] and rise_time_s [s] from `control.step_info` (nan unless step=True).
    """

    index: np.ndarray
    gm_db: np.ndarray
    pm_deg: np.ndarray
    wc: np.ndarray
    w180: np.ndarray
    max_pole_real: np.ndarray
    overshoot_pct: np.ndarray
    rise_time_s: np.ndarray


def loop_report(table: GainTable, plant: PWLM, spec: LoopSpec = GTF_LOOP, nodes=None, *, step: bool = False,
                u_index: int = 0, y_index: int = 0) -> LoopReport:
    """Rebuild the loop of each node (all if nodes is None, else a list of grid index tuples)
    in python-control and read its margins, closed-loop poles and, with step=True, its step
    response. Slow (milliseconds a node): analysis, not design."""
    import control  # noqa: PLC0415 (the analysis library, kept out of the design path that imports gain_design)

    models = jax.tree_util.tree_map(np.asarray, plant.models)
    shape = models.A.shape[:-2]
    nodes = list(np.ndindex(shape)) if nodes is None else [tuple(i) for i in nodes]
    # all in state space: transfer-function products of these plants leave numerator
    # coefficients that cancel to rounding, which scipy then flags on the way back
    ss = lambda num, den: control.tf2ss(control.tf(num, den))  # noqa: E731
    fixed = ss(*control.pade(spec.delay, spec.pade_order)) * ss([1.0], [spec.tau_actuator, 1.0])
    sensor = ss([1.0], [spec.tau_sensor, 1.0])
    rows = []
    for i in nodes:
        G = control.ss(models.A[i], models.B[i][:, [u_index]], models.C[i][[y_index], :],
                       models.D[i][[y_index]][:, [u_index]])
        forward = ss([float(table.Kp[i]), float(table.Ki[i])], [1.0, 0.0]) * fixed * G
        gm, pm, _, w180, wc, _ = control.stability_margins(forward * sensor)
        cl = control.feedback(forward, sensor)
        os_pct = rise = np.nan
        if step:
            info = control.step_info(cl)
            os_pct, rise = info["Overshoot"], info["RiseTime"]
        rows.append((20.0 * np.log10(gm), pm, wc, w180, np.max(np.real(cl.poles())), os_pct, rise))
    cols = np.asarray(rows, float).T if rows else np.zeros((7, 0))
    return LoopReport(np.asarray(nodes), *cols)
