"""The controlled STARC-ABL system: power lever → schedules → FADECs and tail-fan
controller → plant, stepped at the controller's sample time in `lax.scan`.

This module is the closed loop's one entry; its parts live by job:

- `control.closed_loop_step`: one sample (the data flow of paper Fig. 3, 6), the loop's state,
  the profile, the controllers' Command and the step for the scan;
- `control.closed_loop_records`: the recorded signals and the name of each (RECORDED_COLUMN,
  TAILFAN_RECORDED_COLUMN), the run's result, its checks;
- `control.closed_loop_runs`: the trim, the whole profile as one traceable scan
  (`run_closed_loop`, to jit, vmap or differentiate), and the batched eager runs the
  studies use (`run_cases` / `simulate_cases` / `simulate_closed_loop`).
"""

from __future__ import annotations

from turboelectric.control.closed_loop_records import (LIMIT_TOLERANCE, RECORDED, RECORDED_COLUMN, TAILFAN_RECORDED,
                                                      TAILFAN_RECORDED_COLUMN, ClosedLoopError, ClosedLoopResult,
                                                      LimitViolation, check_closed_loop, limit_violations,
                                                      recorded_at)
from turboelectric.control.closed_loop_runs import (CASE_BATCH, CHUNK_STEPS, QUIET_ATOL, QUIET_RTOL, RECORD_CHUNK,
                                                   WIDE_BATCH, fly_lanes, lane_rows, prepare_lanes, run_cases,
                                                   run_closed_loop, simulate_cases, simulate_closed_loop, trim)
from turboelectric.control.closed_loop_step import (ACTIVE_NAMES, CMD_WIDTH, DT, GTF_SIGNALS, LOOP_TOL,
                                                   TAILFAN_ACTIVE_NAMES, Command, ControllerDesign, ControlStep,
                                                   LoopState, Profile, TailFanSensed, air_data_delta, constant_profile,
                                                   control_step, gtf_sensed, make_loop_step, plant_inputs,
                                                   profile_rows, scheduled_loop_gains)

# the parts benchmarks/bench_step_cost.py times one by one, under their names there
from turboelectric.control.closed_loop_records import recorded_at as _recorded_at  # noqa: F401
from turboelectric.control.closed_loop_runs import _chunk  # noqa: F401
from turboelectric.control.closed_loop_step import _measure  # noqa: F401

__all__ = [
    "DT",
    "LOOP_TOL",
    "GTF_SIGNALS",
    "ACTIVE_NAMES",
    "TAILFAN_ACTIVE_NAMES",
    "CMD_WIDTH",
    "ControllerDesign",
    "Profile",
    "constant_profile",
    "profile_rows",
    "TailFanSensed",
    "LoopState",
    "gtf_sensed",
    "Command",
    "scheduled_loop_gains",
    "air_data_delta",
    "plant_inputs",
    "ControlStep",
    "control_step",
    "make_loop_step",
    "RECORDED",
    "TAILFAN_RECORDED",
    "RECORDED_COLUMN",
    "TAILFAN_RECORDED_COLUMN",
    "recorded_at",
    "ClosedLoopResult",
    "ClosedLoopError",
    "check_closed_loop",
    "LIMIT_TOLERANCE",
    "LimitViolation",
    "limit_violations",
    "RECORD_CHUNK",
    "CASE_BATCH",
    "CHUNK_STEPS",
    "WIDE_BATCH",
    "QUIET_RTOL",
    "QUIET_ATOL",
    "trim",
    "run_closed_loop",
    "run_cases",
    "fly_lanes",
    "lane_rows",
    "prepare_lanes",
    "simulate_cases",
    "simulate_closed_loop",
]
