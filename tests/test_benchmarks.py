"""Every benchmark script runs: each in its --smoke mode (benchmarks/_common.py), a shortened
run of the same code, in a process of its own as `make bench` runs it, writing its figures
to a temporary file. The figures of a shortened run are not benchmarks; what is checked is
that the script finished, wrote them, and that they hold together (a rate is its count over
its time, a designed loop meets its margins in python-control, a solve converged).

The scripts compile their own programs, which is most of their time: they run on this test
session's compilation cache (tests/conftest.py), in an order that lets a later one load
what an earlier one compiled (the envelope solve, the controller design). The scripts that
fly a controller are handed the session's as a controller file (a smoke run times no design;
GIVEN_CONTROLLER)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
# the scripts' own time limit: a smoke run takes a few minutes at most on the CI machine
TIMEOUT_S = 1200


def _numbers(tree, path=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield path, float(tree)


def _rate(count, wall_s, rate):
    assert rate == pytest.approx(count / wall_s, rel=1e-9)


def check_steady(r):
    t = r["turboelectric"]
    assert t["converged"] == t["points"] == 726
    assert t["batched_726_s_median"] == pytest.approx(float(np.median(t["batched_726_s_all"])), rel=1e-12)
    _rate(t["batched_726_s_median"], t["points"], t["s_per_point"])
    for method, p in r["pycycle"].items():
        if method == "error":  # the validate extra is not installed
            continue
        assert p["converged"] == "1/1"
        _rate(p["s_per_offdesign_point"], t["s_per_point"], r[f"speedup_per_point_vs_pycycle_{method}"])


def check_transient(r):
    for case in ("hold", "fuel_step"):
        c = r[f"starc_euler_{case}"]
        _rate(r["steps"], c["wall_s"], c["steps_per_s"])
        _rate(r["simulated_s"], c["wall_s"], c["real_time_factor"])
    # a held steady state is solved at every start; the fuel step makes the chord iterate
    assert (r["starc_euler_hold"]["newton_iterations_per_step"]
            < r["starc_euler_fuel_step"]["newton_iterations_per_step"])
    assert "starc_euler_fuel_step_batch" not in r  # a smoke run flies no batch (the script's notes)
    _rate(r["linearize_726_points_s"], 726, r["linearize_s_per_point"])


def check_gain_design(r):
    from turboelectric.control.gain_design import GTF_LOOP, TAILFAN_LOOP  # noqa: PLC0415

    # python-control's margins and poles of every designed loop meet the design's requirements
    for key, spec in (("gtf", GTF_LOOP), ("tailfan", TAILFAN_LOOP)):
        a = r[f"{key}_achieved"]
        assert a["min_gm_db"] >= spec.gm_min_db and a["min_pm_deg"] >= spec.pm_min_deg
        assert a["max_closed_loop_pole_real"] < 0.0
        assert a["python_control_max_overshoot_pct_sample"] <= spec.overshoot_max_pct
    assert r["gtf_achieved"]["nodes"] == 726
    # the out-of-reach crossover target is lowered by the bisection, never raised
    lo, hi = r["gtf_bisection_wc_rad_s"]
    assert 0.0 < lo <= hi < 20.0


def check_closed_loop(r):
    # the smoke run flies the session's controller (GIVEN_CONTROLLER): the design's stages
    # are timed by a full run only
    assert "design" not in r
    assert r["simulated_s"] == pytest.approx(r["steps"] * r["dt_s"], rel=1e-12)
    c = r["closed_loop_euler"]
    _rate(r["simulated_s"], c["wall_s"], c["real_time_factor"])
    _rate(c["wall_s"] * 1e6, r["steps"], c["us_per_step"])
    assert c["chord_iterations_per_step"] > 0.0  # the lever step moves the operating point
    h = r["closed_loop_euler_idle_hold"]
    _rate(r["simulated_s"], h["wall_s"], h["real_time_factor"])
    assert "closed_loop_euler_3_cases_vmap" not in r  # a smoke run flies no vmapped batch (the script's notes)


def check_studies(r):
    e = r["envelope_726_steps"]
    _rate(e["warm_s"] * 1e3, 726, e["ms_per_point_warm"])
    assert "controller_design_s" not in r  # the smoke run flies the session's controller (GIVEN_CONTROLLER)
    assert r["powersplit_2_conditions_3_cases"]["warm_s"] > 0.0


def check_electrical(r):
    assert r["rk4_steps"] == round(r["simulated_s"] / r["integrator_step_s"])
    _rate(r["simulated_s"], r["detailed_wall_s"], r["simulated_s_per_wall_s"])
    _rate(r["detailed_wall_s"], r["anchor_power_flow_closed_loop_wall_s"], r["detailed_over_power_flow"])
    # RK4 at its step against half of it: the step is converged
    assert max(r["step_error_vs_half_step_rel"].values()) < 1e-6


def check_validation(r):
    t = r["turboelectric"]
    assert r["points"] == 1
    for thermo in ("CEA", "TABULAR"):
        if f"pycycle_{thermo}" in r:
            p = r[f"pycycle_{thermo}"]
            assert p["failed"] == 0
            _rate(p["per_point_s"], t["single_point_s"], r[f"ratio_pycycle_{thermo}_over_ours_single"])


def check_paper(r):
    cold = r["cold"]
    assert "steady" in cold["stage_wall_s"] and cold["mission_wall_s"] is None
    assert cold["wall_s"] >= sum(cold["stage_wall_s"].values())
    for when in ("before", "after"):
        assert r["machine_speed"][when]["python_loop_s"] > 0.0


def check_performance(r):
    assert r["paper_cold_s"] == r["paper"]["cold"]["wall_s"] and r["paper_warm_s"] is None  # smoke: one paper run
    s = r["closed_loop"]["closed_loop_single"]
    _rate(s["simulated_s"], s["wall_s"], r["closed_loop_rt_factor_single"])
    assert "controller_design_cold_s" not in r  # the smoke run flies the session's controller
    assert r["closed_loop_first_call_s"] > s["wall_s"]
    assert set(r["closed_loop_rt_factor_batched"]) == set(r["closed_loop_rt_factor_batched_case_batch"]) == {"1", "3"}
    for k, b in r["closed_loop"]["batched"].items():
        _rate(b["cases"] * b["simulated_s_each"], b["wall_s"], r["closed_loop_rt_factor_batched_case_batch"][k])
    # the smoke run's wide program is the studies' own, CASE_BATCH lanes: the batch of 3 is
    # flown by it again, the single case not
    from turboelectric.control.closed_loop import CASE_BATCH  # noqa: PLC0415

    wide = r["closed_loop"]["batched_wide"]
    assert set(wide) == {"3"} and wide["3"]["lanes"] == CASE_BATCH
    _rate(3 * wide["3"]["simulated_s_each"], wide["3"]["wall_s"], r["closed_loop_rt_factor_batched"]["3"])
    assert r["closed_loop_rt_factor_batched"]["1"] == r["closed_loop_rt_factor_batched_case_batch"]["1"]
    assert r["peak_rss_MiB"] >= r["paper"]["cold"]["peak_rss_MiB"]


def check_compile(r):
    assert r["workload"] == "point" and r["programs_built"] >= 1
    t = r["totals"]
    # the union of the phases' spans: no phase longer than it, and it no longer than the run
    assert max(t["trace_s"], t["lower_s"], t["compile_s"]) <= t["total_s"] <= r["wall_s"]
    assert r["running_and_python_s"] == pytest.approx(r["wall_s"] - t["total_s"], rel=1e-9)
    for p in r["programs"].values():
        assert p["total_s"] == pytest.approx(p["trace_s"] + p["lower_s"] + p["compile_s"], rel=1e-9)


def check_step_cost(r):
    us = r["us_per_lane_call"]
    # the smoke run leaves the Jacobian and the solve out; its one-repeat timings beside the suite's other
    # worker order nothing (a solve timed faster than the plant it calls, seen in CI), so
    # only their presence and sign are checked, the counts below carry the facts
    lane = str(r["lanes"][0])
    assert set(us) == {"plant", "controller"}
    assert all(us[k][lane] > 0.0 for k in us)
    assert r["plant_thunks_per_evaluation"] >= 1.0
    for lane, loop in r["loop"].items():
        assert 0.0 < loop["stepped_fraction"] <= 1.0 and loop["plant_evaluations_per_stepped_step"] >= 1.0
        _rate(r["dt_s"] * 1e6, us["plant"][lane], loop["rt_factor_if_one_plant_evaluation_per_step"])
        _rate(r["dt_s"] * 1e6, loop["us_per_lane_step"], loop["rt_factor_aggregate"])


def check_montecarlo(r):
    f = r["fleet"]
    assert f["cases"] == 20 and f["failed_cases"] <= f["cases"]
    _rate(f["cases"], f["fleet_wall_s"], f["cases_per_s"])
    assert f["command_wall_s"] > f["fleet_wall_s"] and f["peak_tree_rss_MiB"] > 0.0
    assert 0.0 <= f["p_fail_any"]["ci95"][0] <= f["p_fail_any"]["p"] <= f["p_fail_any"]["ci95"][1] <= 1.0


# in the order that shares the most compiled programs (module notes)
CHECKS = {"bench_steady.py": check_steady, "bench_gain_design.py": check_gain_design,
          "bench_transient.py": check_transient, "bench_validation.py": check_validation,
          "bench_paper.py": check_paper, "bench_closed_loop.py": check_closed_loop,
          "bench_step_cost.py": check_step_cost,
          "bench_performance.py": check_performance, "bench_studies.py": check_studies,
          "bench_electrical.py": check_electrical, "bench_compile.py": check_compile,
          "bench_montecarlo.py": check_montecarlo}
NEEDS_PYCYCLE = {"bench_validation.py"}


def test_every_benchmark_script_has_a_smoke_test():
    assert sorted(p.name for p in BENCH.glob("bench_*.py")) == sorted(CHECKS)


# the scripts whose smoke run flies the session's controller (benchmarks/_common.py,
# controller_for) instead of designing it again, a minute or so each; bench_closed_loop's
# full run times the design stage by stage, its smoke run does not
GIVEN_CONTROLLER = {"bench_closed_loop.py", "bench_electrical.py", "bench_step_cost.py", "bench_montecarlo.py",
                    "bench_studies.py", "bench_performance.py"}


@pytest.fixture(scope="session")
def controller_file(system, ctrl, tmp_path_factory):
    """The session's controller as a controller file with its tables, as `turboelectric
    controller` writes one."""
    from turboelectric.control.controller_tables import save_tables, system_fingerprint
    from turboelectric.control.tuning import Tuning, write_controller_file

    folder = tmp_path_factory.mktemp("controller")
    fingerprint = system_fingerprint(system)
    tables = save_tables(folder / "controller.npz", ctrl, fingerprint, 0.05)
    write_controller_file(folder / "controller.toml", Tuning(), egt_raise=0.05, tables=tables.name,
                          system=fingerprint)
    return folder / "controller.toml"


@pytest.mark.slow
@pytest.mark.parametrize("script", list(CHECKS))
def test_benchmark_smoke(script, tmp_path, request):
    if script in NEEDS_PYCYCLE:
        pytest.importorskip("pycycle", reason="the optional extra turboelectric[validate]")
    out = tmp_path / "figures.json"
    env = dict(os.environ)
    if script in GIVEN_CONTROLLER:
        env["TURBOELECTRIC_SMOKE_CONTROLLER"] = str(request.getfixturevalue("controller_file"))
    # cwd: OpenMDAO (pyCycle) writes its reports into the working folder
    proc = subprocess.run([sys.executable, str(BENCH / script), "--smoke", "--out", str(out)], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-6000:]
    result = json.loads(out.read_text())
    assert result["smoke"] is True
    for path, v in _numbers(result):
        assert math.isfinite(v), path
        if path.endswith("_s") and "error" not in path:
            assert v >= 0.0, path
    CHECKS[script](result)
