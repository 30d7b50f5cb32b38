"""The fleet study (issue 21): the batched trim against the eager one, a case flown in a
block against the same case flown alone through the takeoff study's own path, the rated
thrust on the flat rating's corner, the results' independence of how the blocks are
split (one process, a Dask cluster of two workers, one of them killed mid-run), failures
counted and never dropped, the command's refusals, and the sensitivities' derivatives
(against central differences and against the regression over a one-input fleet; their
chain rule and standardization by hand)."""

import dataclasses
import json
import math
import os
import signal

import jax
import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.control.closed_loop import RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, Profile, simulate_cases, trim
from turboelectric.control.closed_loop_trims import trim_batch
from turboelectric.studies import montecarlo_fleet as mf
from turboelectric.studies.montecarlo_summary import SensitivityFigures, _requirements, _severity, fleet_summary
from turboelectric.studies.montecarlo_inputs import MonteCarloSpec, draw_samples
from turboelectric.report.writer import jsonable
from turboelectric.studies.takeoff_metrics import STEP_TIME_S, time_to_fraction
from turboelectric.systems.parameters import END_OF_LIFE

runner = CliRunner()
N = 40  # cases: three blocks, the last one padded


@pytest.fixture(scope="module")
def samples():
    return draw_samples(MonteCarloSpec(), N)


@pytest.fixture(scope="module")
def nominal(system, ctrl):
    # with the cruise step's start: every fleet below flies it too
    return mf.nominal_trims(system, ctrl, cruise=True)


@pytest.fixture(scope="module")
def fleet(system, ctrl, nominal, samples):
    """Every case of the three blocks, flown on this process (nearly all of them converge:
    the comparisons below are of numbers, not of NaN with NaN)."""
    cols = mf.fly_blocks(system, ctrl, nominal, samples, range(3))
    assert (cols["failure"] == "").sum() >= N - 2
    return cols


def _one(tree, j):
    return jax.tree_util.tree_map(lambda v: float(np.asarray(v)[j]), tree)


def _profile(alt, dT):
    n = mf.N_STEPS
    t = mf.DT * np.arange(n)
    full = lambda v: np.full(n, float(v))  # noqa: E731
    return Profile(pla_deg=np.where(t >= STEP_TIME_S, 80.0, 51.0), alt_m=full(alt), mach=full(0.0), dT_isa=full(dT),
                   pla_offset_gtf_deg=full(0.0), pla_offset_tailfan_deg=full(0.0), connected=np.ones((n, 2)))


@pytest.mark.slow
def test_batched_trim_solves_the_eager_trims_system(system, ctrl, nominal, samples):
    """Two solvers from different starts (the eager one from the parts solved alone, the
    batch from the nominal case) find the same steady state: the system has one."""
    b = samples.take(np.arange(16))
    h1, h2 = b.health(system.health)
    tb = trim_batch(system, ctrl, nominal.z_idle, alt_m=b.elevation_m, mach=np.zeros(16), dT_isa=b.dT_isa_K,
                    pla_deg=np.full(16, 51.0), health1=h1, health2=h2)
    assert np.asarray(tb.converged).all()
    for j in (0, 5, 11):
        ss = trim(system, ctrl, _profile(b.elevation_m[j], b.dT_isa_K[j]), (_one(h1, j), _one(h2, j)))[2]
        np.testing.assert_allclose(np.asarray(tb.z[j]), np.asarray(ss.newton.x), rtol=0, atol=1e-9)
        assert float(tb.outputs.Fn_total[j]) == pytest.approx(float(ss.outputs.Fn_total), rel=1e-9)


@pytest.mark.slow
def test_a_case_in_its_block_flies_as_the_same_case_alone(system, ctrl, samples, fleet):
    """The block's padding, slicing and figures against the takeoff path (one case, the
    study's simulate_cases and time_to_fraction): the same t95 and stall margins."""
    j = 3
    b = samples.take(np.arange(16))
    h1, h2 = b.health(system.health)
    r = simulate_cases(system, ctrl, [_profile(b.elevation_m[j], b.dT_isa_K[j])], [(_one(h1, j), _one(h2, j))])[0]
    g, tf = np.asarray(r.records["gtf"]), np.asarray(r.records["tailfan"])
    col = RECORDED_COLUMN
    total = g[:, :, col["Fn"]].sum(axis=1) + tf[:, TAILFAN_RECORDED_COLUMN["Fn"]]
    t = np.asarray(r.t)
    after = t >= STEP_TIME_S
    # lanes flown side by side share the chord solver's Jacobian refreshes: the same
    # trajectory within the loop's tolerance, not to the last bit
    assert fleet["t95_s"][j] == time_to_fraction(t, total, 0.95 * fleet["Fn_rated_N"][j], STEP_TIME_S)
    assert fleet["SM_LPC_min_pct"][j] == pytest.approx(g[after, :, col["SM_LPC"]].min(), abs=1e-4)
    assert fleet["SM_HPC_min_pct"][j] == pytest.approx(g[after, :, col["SM_HPC"]].min(), abs=1e-4)
    assert fleet["EGT_max_K"][j] == pytest.approx(g[:, :, col["EGT"]].max(), rel=1e-7)


@pytest.mark.slow
def test_a_cruise_step_in_its_block_flies_as_alone_and_settles_on_the_stepped_levers_trim(system, ctrl, samples,
                                                                                           fleet):
    """The cruise step of a case of the block against the same case flown alone through the
    eager trim and the studies' loop: the same margins and thrust before the step; the
    thrust it settles to is the batched trim's at the stepped lever (two solvers, one
    steady state), and the rise time is the envelope study's rule on the alone run."""
    from turboelectric.gas.atmosphere import isa
    from turboelectric.gas.thermo_tables import T_MIN
    from turboelectric.studies.envelope_response import rise_time
    from turboelectric.studies.montecarlo_cruise import CRUISE_ALT_M, cruise_profile

    b = samples.take(np.arange(16))
    # a day colder aloft than the gas properties' floor flies a kelvin above it, and says so
    Ts = float(isa(CRUISE_ALT_M).Ts)
    np.testing.assert_allclose(fleet["cruise_dT_isa_K"][:16], np.maximum(b.dT_isa_K, T_MIN + 1.0 - Ts), rtol=0,
                               atol=1e-12)
    assert (b.dT_isa_K < T_MIN + 1.0 - Ts).any()  # the block holds such a day (the case below)
    j = 3
    h1, h2 = b.health(system.health)
    r = simulate_cases(system, ctrl, [cruise_profile(fleet["cruise_dT_isa_K"][j])], [(_one(h1, j), _one(h2, j))])[0]
    g, tf = np.asarray(r.records["gtf"]), np.asarray(r.records["tailfan"])
    col = RECORDED_COLUMN
    total = g[:, :, col["Fn"]].sum(axis=1) + tf[:, TAILFAN_RECORDED_COLUMN["Fn"]]
    t = np.asarray(r.t)
    after = t >= STEP_TIME_S
    assert fleet["cruise_failure"][j] == ""
    assert fleet["cruise_Fn_before_N"][j] == pytest.approx(total[0], rel=1e-9)
    assert fleet["cruise_SM_LPC_min_pct"][j] == pytest.approx(g[after, :, col["SM_LPC"]].min(), abs=1e-4)
    assert fleet["cruise_SM_HPC_min_pct"][j] == pytest.approx(g[after, :, col["SM_HPC"]].min(), abs=1e-4)
    assert total[-1] == pytest.approx(fleet["cruise_Fn_commanded_N"][j], rel=2e-3)
    assert total[-1] > 1.2 * total[0]  # the step commands more thrust
    rise = rise_time(t[after] - STEP_TIME_S, total[after], total[0], fleet["cruise_Fn_commanded_N"][j])
    assert 0.0 < rise < 5.0 and fleet["cruise_rise_s"][j] == pytest.approx(rise, abs=1e-3)


@pytest.mark.slow
def test_rated_thrust_sits_on_the_flat_ratings_corner(system, ctrl, nominal):
    """A cold day is rated at maximum lever, below every limit; a hot high one at the
    highest Nfc within the EGT limit: its EGT on the limit within the search's tolerance."""
    alt = np.array([0.0] * 8 + [2000.0] * 8)
    dT = np.array([-20.0] * 8 + [35.0] * 8)
    rated, miss = mf._rated(system, ctrl, nominal, alt, dT)
    assert (np.abs(miss) <= mf.RATED_TOL).all() and (miss[:8] == 0.0).all()
    EGT_max = float(np.asarray(ctrl.gtf_limits.EGT_max)[0])
    egt = np.asarray(rated.outputs.gtf1.EGT)
    nfc = np.asarray(rated.outputs.gtf1.Nfc_pct)
    assert (egt[:8] < EGT_max).all() and nfc[0] == pytest.approx(100.0, abs=1e-6)
    np.testing.assert_allclose(egt[8:] / EGT_max, 1.0, rtol=0, atol=mf.RATED_TOL)
    assert (nfc[8:] < 100.0).all()


@pytest.mark.slow
def test_the_split_of_the_blocks_changes_nothing(system, ctrl, nominal, samples, fleet):
    alone = mf.fly_blocks(system, ctrl, nominal, samples, [2])
    for k, v in alone.items():
        np.testing.assert_array_equal(v, fleet[k][32:], err_msg=k)


def test_the_flight_order_groups_the_days_and_comes_back_to_case_order():
    """Cases are flown by band of ISA deviation, then by field (`flight_order`); whatever
    order they are flown in, in_case_order gives each case its own row back."""
    many = draw_samples(MonteCarloSpec(), 500)
    order = mf.flight_order(many)
    assert sorted(order.tolist()) == list(range(500))
    band = np.floor(many.dT_isa_K[order] / mf.DT_ISA_BAND_K)
    assert (np.diff(band) >= 0).all()
    same = np.diff(band) == 0
    assert (np.diff(many.elevation_m[order])[same] >= 0).all()
    # columns as flown: position k flew case order[k]
    flown = {"case": np.arange(500), "dT": many.dT_isa_K[order], "label": np.array([f"c{i}" for i in order], object)}
    back = mf.in_case_order(flown, order)
    np.testing.assert_array_equal(back["case"], np.arange(500))
    np.testing.assert_array_equal(back["dT"], many.dT_isa_K)
    assert back["label"].tolist() == [f"c{i}" for i in range(500)]


def test_a_program_not_prepared_leaves_the_blocks_to_compile_it_and_a_cluster_may_still_be_joining():
    """A prepare that fails is the prepare task's answer (the blocks then compile for
    themselves), never an error that fails every block; with no worker joined yet, the
    prepares are not pinned to one (Dask refuses a placement naming none)."""
    from turboelectric.studies import montecarlo_dask as md

    assert md._prepare(None, None, "fly", None).startswith("fly: not prepared (InputError")
    assert md._placed([], 0) == {}
    assert md._placed(["tcp://a", "tcp://b"], 3) == {"workers": ["tcp://b"], "allow_other_workers": True}


@pytest.mark.slow
def test_the_fleet_flies_in_flight_order_and_answers_in_case_order(system, ctrl, samples):
    """fly_fleet (one process) is fly_blocks over the cases sorted by flight_order, each
    row given back to its case."""
    from turboelectric.studies.montecarlo import fly_fleet

    cols = fly_fleet(system, ctrl, samples, cruise=False)
    order = mf.flight_order(samples)
    flown = mf.fly_blocks(system, ctrl, mf.nominal_trims(system, ctrl), samples.take(order), range(3))
    np.testing.assert_array_equal(cols["case"], np.arange(N))
    for k, v in flown.items():
        if k != "case":
            np.testing.assert_array_equal(cols[k][order], v, err_msg=k)


@pytest.mark.slow
def test_prepared_programs_are_the_ones_a_block_flies(system, ctrl, fleet):
    """The programs a Dask worker compiles before the first block (`prepare_programs`, from
    shapes alone) have the signatures the blocks call: after a flown fleet, preparing them
    compiles nothing new."""
    from turboelectric.control import closed_loop_runs, closed_loop_trims

    kept_programs = (closed_loop_runs._chunk, closed_loop_trims._trims, closed_loop_trims.nfc_demand)
    before = [len(p._programs) for p in kept_programs]
    for program in mf.PROGRAMS:
        assert mf.prepare_programs(system, ctrl, program) == program
    assert [len(p._programs) for p in kept_programs] == before
    with pytest.raises(Exception, match="not one of trims, flight"):
        mf.prepare_programs(system, ctrl, "fly")


@pytest.mark.slow
def test_two_dask_workers_one_killed_give_the_single_process_results(system, ctrl, nominal, samples, fleet):
    """A LocalCluster of two workers, one task per block; when the first task is done, a
    worker that is running another is killed (SIGKILL): Dask runs its task again on the
    other or on the restarted one, and the results are the single process's to the last
    bit, every case once."""
    distributed = pytest.importorskip("distributed")
    from turboelectric.studies.montecarlo_dask import fly_on_cluster

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        killed = []

        def kill_one(done):
            busy = [w for w, tasks in client.processing().items() if tasks and w in pids]
            if not killed and busy:
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])

        cols = fly_on_cluster(system, ctrl, nominal, samples, scheduler=cluster.scheduler_address,
                              blocks_per_task=1, progress=kill_one)
    assert killed
    np.testing.assert_array_equal(cols["case"], np.arange(N))
    for k, v in fleet.items():
        np.testing.assert_array_equal(cols[k], v, err_msg=k)


@pytest.mark.slow
def test_a_case_that_does_not_converge_is_counted_with_its_inputs(system, ctrl, nominal, samples):
    """Trims started from nonsense cannot converge: each case is a failure with its
    reason, NaN figures in the table, and every requirement counts it as failed."""
    bad = dataclasses.replace(nominal, z_idle=np.full_like(nominal.z_idle, np.nan))
    cols = mf.fly_blocks(system, ctrl, bad, samples.take(np.arange(16)), [0])
    assert (cols["failure"] != "").all() and all("trim at idle" in f for f in cols["failure"])
    assert np.isnan(cols["t95_s"]).all()
    s = fleet_summary(cols, samples.take(np.arange(16)))
    p = s.p_fail
    assert s.failed_cases == 16 and p.not_converged.p == 1.0
    assert all(r.cases == 16 for r in (p.t95_over_5s, p.SM_LPC_HPC_below_10pct, p.limit_exceeded, p.any,
                                       p.not_converged))
    # the cruise step started from its own trim: flown, and counted apart
    assert (cols["cruise_failure"] == "").sum() >= 14 and p.cruise_not_converged.p < 0.2
    # no figure is made of them: their rows say why, their figures are null in the JSON
    assert s.t95_s is None and "t95_s" not in jsonable(s) and all(w["failure"] for w in s.worst_cases)
    json.dumps(jsonable(s), allow_nan=False)


def test_requirements_follow_their_definitions():
    """The counts against the requirements written out by hand on five made-up cases."""
    cols = {"t95_s": np.array([2.0, 5.0, 5.01, np.inf, np.nan]),
            "SM_LPC_min_pct": np.array([12.0, 9.99, 15.0, 15.0, np.nan]),
            "SM_HPC_min_pct": np.array([20.0, 20.0, 10.0, 20.0, np.nan]),
            "limits_exceeded": np.array(["", "", "GTF1 EGT max", "", ""], dtype=object),
            "failure": np.array(["", "", "", "", "trim at idle did not converge"], dtype=object)}
    r = _requirements(cols)
    assert r["t95_over_5s"].tolist() == [False, False, True, True, True]
    assert r["SM_LPC_HPC_below_10pct"].tolist() == [False, True, False, False, True]
    assert r["limit_exceeded"].tolist() == [False, False, True, False, True]
    assert r["any"].tolist() == [False, True, True, True, True]
    assert r["not_converged"].tolist() == [False, False, False, False, True]
    assert list(r) == ["t95_over_5s", "SM_LPC_HPC_below_10pct", "limit_exceeded", "any", "not_converged"]
    # the cruise step's, beside: `any` spans both flights, a cruise failure is its own count
    cruise = {"cruise_rise_s": np.array([1.0, 2.0, 5.5, np.inf, 2.0]),
              "cruise_SM_LPC_min_pct": np.array([12.0, 12.0, 12.0, 12.0, np.nan]),
              "cruise_SM_HPC_min_pct": np.array([20.0, 20.0, 20.0, 9.0, np.nan]),
              "cruise_limits_exceeded": np.array(["", "", "", "", ""], dtype=object),
              "cruise_failure": np.array(["", "", "", "", "trim at the cruise lever did not converge"], dtype=object)}
    r = _requirements(cols | cruise)
    assert r["cruise_rise_over_5s"].tolist() == [False, False, True, True, True]
    assert r["cruise_SM_LPC_HPC_below_10pct"].tolist() == [False, False, False, True, True]
    assert r["cruise_not_converged"].tolist() == [False, False, False, False, True]
    assert r["any"].tolist() == [False, True, True, True, True]
    clean = {k: np.where(v == "", "", "") if v.dtype == object else np.nan_to_num(v, nan=1.0, posinf=1.0)
             for k, v in cols.items()} | {"t95_s": np.full(5, 1.0), "SM_LPC_min_pct": np.full(5, 20.0),
                                          "SM_HPC_min_pct": np.full(5, 20.0)}
    # a takeoff that passes everywhere: `any` is the cruise step's alone, and a case whose
    # cruise did not converge ranks first among the worst
    r = _requirements(clean | cruise)
    assert r["any"].tolist() == [False, False, True, True, True]
    assert int(np.argmax(_severity(clean | cruise))) == 4 and np.isinf(_severity(clean | cruise)[4])


@pytest.mark.parametrize("args, message", [
    (["--cases", "0"], "--cases 0 is outside 1..1,000,000"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not both"),
    (["--workers", "0"], "--workers 0"),
    (["--gradient-cases", "-1"], "--gradient-cases -1 is outside 0..1,024"),
])
def test_the_command_refuses_bad_arguments_before_any_solve(tmp_path, args, message):
    r = runner.invoke(app, ["montecarlo", "--out", str(tmp_path / "mc"), *args])
    assert r.exit_code != 0 and message in r.output
    assert not (tmp_path / "mc").exists()


@pytest.mark.slow
def test_a_scheduler_that_does_not_answer_is_refused_before_the_design(tmp_path, monkeypatch):
    from turboelectric.control import design

    monkeypatch.setattr(design, "design_controller", lambda *a, **k: pytest.fail("designed before the check"))
    monkeypatch.setattr("turboelectric.studies.montecarlo_dask.CONNECT_TIMEOUT_S", 2)
    r = runner.invoke(app, ["montecarlo", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "mc")])
    assert r.exit_code != 0 and "--scheduler tcp://127.0.0.1:9: no Dask scheduler answers there" in r.output
    assert not (tmp_path / "mc").exists()


def test_a_study_file_with_a_typo_is_refused_naming_it(tmp_path):
    f = tmp_path / "fleet.toml"
    f.write_text('kind = "turboelectric monte carlo"\n[scatter]\nfan_flw_sd = 0.003\n')
    r = runner.invoke(app, ["montecarlo", "--study-file", str(f), "--out", str(tmp_path / "mc")])
    assert r.exit_code != 0 and "line 3" in r.output and "fan_flow_sd" in r.output
    assert not (tmp_path / "mc").exists()


def test_the_default_study_file_reads_back(tmp_path):
    r = runner.invoke(app, ["montecarlo", "--dump-study"])
    assert r.exit_code == 0
    from turboelectric.studies.montecarlo_inputs import read_study_file

    f = tmp_path / "fleet.toml"
    f.write_text(r.stdout)
    assert read_study_file(f) == MonteCarloSpec()
    assert math.isfinite(MonteCarloSpec().elevation_high_m)


# --- sensitivities from the derivatives of the loop (studies.montecarlo_gradients) ---

# the one input that varies over the one-input fleet below [-]: GTF1's HPC efficiency
# scatter, all below GTF2's, so that GTF1's HPC holds the fleet's smallest margin throughout
# (where the two engines' margins cross, the minimum has a kink the slope would straddle)
HPC_EFF_SCATTER = (-0.012, -0.002)


@pytest.fixture(scope="module")
def one_input_fleet(system, ctrl, nominal):
    """Sixteen aircraft alike but for GTF1's HPC efficiency scatter (mid-life wear, sea-level
    static standard day), flown as a fleet, and the derivatives of each."""
    from turboelectric.studies.montecarlo_gradients import case_gradients
    from turboelectric.studies.montecarlo_inputs import SCALARS, FleetSamples

    zeros = np.zeros((16, 2))
    scatter = {s: zeros for s in SCALARS}
    scatter["hpc_eff"] = np.column_stack([np.linspace(*HPC_EFF_SCATTER, 16), np.zeros(16)])
    samples = FleetSamples(wear=np.full((16, 2), 0.5), **scatter, dT_isa_K=np.zeros(16), elevation_m=np.zeros(16))
    cols = mf.fly_blocks(system, ctrl, nominal, samples, [0])
    assert (cols["failure"] == "").all()
    picked = np.arange(16)
    grads = case_gradients(system, ctrl, nominal, samples, picked, cols["Fn_rated_N"][picked])
    return samples, cols, picked, grads


@pytest.mark.slow
def test_differentiated_figures_are_the_fleets_and_their_derivatives_central_differences(system, ctrl, nominal,
                                                                                          one_input_fleet):
    """The differentiated program flies the fleet's cases (the same margins; t95 the crossing
    interpolated within the sample the fleet reports), and its derivatives by two
    multipliers, one of each GTF, match central differences of its own figures."""
    from turboelectric.studies.montecarlo_gradients import MULTIPLIERS, case_gradients

    samples, cols, picked, grads = one_input_fleet
    np.testing.assert_allclose(grads.figures[:, 1], cols["SM_LPC_min_pct"][picked], rtol=0, atol=1e-5)
    np.testing.assert_allclose(grads.figures[:, 2], cols["SM_HPC_min_pct"][picked], rtol=0, atol=1e-5)
    assert np.all((grads.figures[:, 0] <= cols["t95_s"][picked] + 1e-9)
                  & (grads.figures[:, 0] > cols["t95_s"][picked] - mf.DT))
    j = 5  # away from the kinks of the minimum over time (below)
    m0 = np.array([samples.multiplier(e, s)[picked[j]] for e in range(2) for s in
                   ("fan_flow", "fan_eff", "lpc_flow", "lpc_eff", "hpc_flow", "hpc_eff", "hpt_flow", "hpt_eff",
                    "lpt_flow", "lpt_eff")])
    which = [MULTIPLIERS.index("GTF1_hpc_eff"), MULTIPLIERS.index("GTF2_fan_flow")]
    h = 1e-4
    moved = np.array([m0 + sign * h * np.eye(len(m0))[k] for k in which for sign in (1.0, -1.0)])
    cd = case_gradients(system, ctrl, nominal, samples, np.full(4, picked[j]),
                        np.full(4, cols["Fn_rated_N"][picked[j]]), multipliers=moved).figures
    for i, k in enumerate(which):
        central = (cd[2 * i] - cd[2 * i + 1]) / (2 * h)
        np.testing.assert_allclose(grads.jacobian[j, :, k], central, rtol=2e-3, atol=1e-3)
    # a less efficient HPC sits nearer its stall line: the margin falls with the efficiency scatter taken away
    assert grads.jacobian[j, 2, which[0]] > 0.0


@pytest.mark.slow
def test_mean_derivative_agrees_with_the_regression_over_the_fleet(one_input_fleet):
    """Over a fleet where one input varies, the regression's slope of the HPC margin on it
    (what the samples show) and the mean derivative (what the loop's tangents say) agree;
    standardized, both name it the driver. Not to the last digit: the minimum over the
    run moves from one sample of the acceleration to another as the efficiency changes,
    so the margin is piecewise smooth with slopes of about 30 and 50 %/unit between its
    kinks, and a case at a kink reports the one side's slope (Danskin), which weights the
    steeper pieces more than the fleet's secant does (39 against 38 here)."""
    from turboelectric.studies.montecarlo_gradients import MULTIPLIERS, mean_sensitivities
    from turboelectric.studies.montecarlo_stats import regression_sensitivities

    samples, cols, picked, grads = one_input_fleet
    x = samples.hpc_eff[:, 0]
    k = MULTIPLIERS.index("GTF1_hpc_eff")
    slope = np.polyfit(x, cols["SM_HPC_min_pct"], 1)[0]
    assert slope > 0.0 and grads.jacobian[:, 2, k].mean() == pytest.approx(slope, rel=0.15)
    sens = mean_sensitivities(grads, samples, cols).SM_HPC_min_pct
    reg = regression_sensitivities(samples.regression_inputs(), cols["SM_HPC_min_pct"])
    assert next(iter(sens.coefficients)) == "GTF1_hpc_eff_scatter"
    assert sens.coefficients["GTF1_hpc_eff_scatter"] == pytest.approx(reg.coefficients["GTF1_hpc_eff_scatter"],
                                                                         rel=0.15)
    # the summary sets both side by side and says where they agree
    s = fleet_summary(cols, samples, SensitivityFigures(SM_HPC_min_pct=sens))
    entry = s.sensitivities.SM_HPC_min_pct
    assert entry.gradient is sens and entry.regression.cases == 16
    agree = entry.agreement
    assert agree.largest_by_gradient == agree.largest_by_regression == "GTF1_hpc_eff_scatter"
    json.dumps(jsonable(s), allow_nan=False)


def test_mean_sensitivities_chain_rule_and_standardization_by_hand():
    """Derivatives made up by hand on a fleet whose wear and scatter both vary: the mean
    over the finite cases, the wear's derivative as the sum over the multipliers times
    their worn change, the scatter's as the multiplier's, each standardized with the
    spreads over the cases whose figure is finite; a summary puts the regression beside it."""
    from turboelectric.studies.montecarlo_gradients import (GRADIENT_FIGURES, MULTIPLIERS, CaseGradients,
                                                            mean_sensitivities)
    from turboelectric.studies.montecarlo_inputs import SCALARS

    samples = draw_samples(MonteCarloSpec(), 30)
    rng = np.random.default_rng(7)
    jac = rng.normal(size=(4, len(GRADIENT_FIGURES), len(MULTIPLIERS)))
    jac[3] = np.nan  # a case whose run failed: left out of the mean
    grads = CaseGradients(np.arange(4), np.ones((4, 3)), jac)
    figures = {f: rng.normal(size=30) for f in GRADIENT_FIGURES}
    figures["t95_s"][[2, 9]] = np.inf  # never reached: out of the spreads, as out of the regression
    out = mean_sensitivities(grads, samples, figures)
    i = GRADIENT_FIGURES.index("t95_s")
    mean = jac[:3, i].mean(axis=0)
    keep = np.isfinite(figures["t95_s"])
    sy = figures["t95_s"][keep].std()
    worn = {s: getattr(getattr(END_OF_LIFE, s.split("_")[0]), s.split("_")[1]) for s in SCALARS}
    dwear = sum(mean[10 + j] * (worn[s] - 1.0) for j, s in enumerate(SCALARS))  # GTF2's block
    t = out.t95_s
    assert t.cases == 3 and t.cases_left_out == 1
    assert t.mean_derivative["wear_GTF2"] == pytest.approx(dwear, rel=1e-12)
    assert t.coefficients["wear_GTF2"] == pytest.approx(dwear * samples.wear[keep, 1].std() / sy, rel=1e-12)
    k = MULTIPLIERS.index("GTF1_hpt_eff")
    assert t.coefficients["GTF1_hpt_eff_scatter"] == pytest.approx(
        mean[k] * samples.hpt_eff[keep, 0].std() / sy, rel=1e-12)
    s = fleet_summary({"case": np.arange(30), "failure": np.array([""] * 30, dtype=object),
                       "limits_exceeded": np.array([""] * 30, dtype=object),
                       **{k: np.ones(30) for k in mf.CASE_FIGURES}, **figures}, samples, out)
    entry = s.sensitivities.SM_HPC_min_pct
    assert set(jsonable(entry)) == {"regression", "gradient", "agreement"}
    assert entry.agreement.inputs_compared == 22  # wear and ten scatters per engine
    assert -1.0 <= entry.agreement.rank_correlation <= 1.0


def test_a_batch_with_an_ambient_beyond_the_gas_properties_is_refused_naming_it():
    """35,000 ft on a day 30 K below ISA is 189 K, below the gas properties' 200 K floor: the
    batch is refused before any solve, as the eager trim refuses it, not computed silently."""
    from turboelectric.errors import LimitError
    from turboelectric.systems.parameters import NEW_ENGINE

    new = jax.tree_util.tree_map(lambda v: np.full(3, float(v)), NEW_ENGINE)
    with pytest.raises(LimitError, match=r"\[1\].*below the 200 K"):
        trim_batch(None, None, np.zeros(20), alt_m=np.full(3, 10668.0), mach=np.full(3, 0.78),
                   dT_isa=np.array([0.0, -30.0, 0.0]), pla_deg=np.full(3, 72.0), health1=new, health2=new)
