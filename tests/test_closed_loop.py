"""The controlled STARC-ABL system: the FAA takeoff rule, limits held in PLA slams, and
integrator anti-windup. One controller design and one compiled closed loop serve all
tests (every profile has the same length)."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.control.closed_loop import (ACTIVE_NAMES, DT, RECORDED, RECORDED_COLUMN, simulate_cases,
                                              simulate_closed_loop)
from turboelectric.control.design import with_limits
from turboelectric.studies.takeoff import CASES, rated_args, rated_thrust, run_takeoff, summarize, takeoff_profile
from turboelectric.studies.summary_types import PerGTF

COL = RECORDED_COLUMN
CRUISE_ALT_M, CRUISE_MACH = 10668.0, 0.78
WHERE = [(0.0, 0.0), (CRUISE_ALT_M, CRUISE_MACH)]


def _one_limits(ctrl):
    import jax  # noqa: PLC0415

    return jax.tree_util.tree_map(lambda v: v[0], ctrl.gtf_limits)


def test_pla_outside_the_lever_range_is_refused_before_any_solve(system):
    prof = takeoff_profile(pla_to=85.0)
    with pytest.raises(ValueError, match="51"):
        simulate_closed_loop(system, None, prof)


@pytest.mark.parametrize("dt, tau", [(0.015, 0.02), (0.015, 1.0 / (2.0 * np.pi * 6.0)), (0.05, 0.005)])
def test_discrete_lag_is_the_continuous_one_sampled(dt, tau):
    # y += a·(u − y) from rest on a unit step is 1 − exp(−t/τ) at every sample, the
    # analytic response of the first-order lag the sensors, fuel valve and torque follow
    from turboelectric.control.fadec import lag_coefficient  # noqa: PLC0415

    a, y = float(lag_coefficient(dt, tau)), 0.0
    for n in range(1, 40):
        y += a * (1.0 - y)
        assert y == pytest.approx(1.0 - np.exp(-n * dt / tau), rel=1e-12, abs=1e-15)


def test_tailfan_pi_integrates_the_error_and_its_back_calculation_holds_at_the_limit():
    # a constant 1 % speed error, sensors settled: the selected loop's torque rises by
    # dt·Ki·e each sample (the discrete PI law); at the torque limit the back-calculation
    # (gain Ki/Kp) settles the loop's own output where Ki·e + Ki/Kp·(τ − u) = 0, i.e.
    # u = τ_max + Kp·e, so it comes off the limit as soon as the error turns
    from turboelectric.control.fadec import TailFanLimits, tailfan_init, tailfan_step  # noqa: PLC0415

    Kp, Ki, dt, Nc, N = 50.0, 400.0, 0.015, 80.0, 200.0
    free = TailFanLimits(N_max=jnp.asarray(1e4), torque_max=jnp.asarray(1e9), P_max=jnp.asarray(1e12),
                         torque_min=jnp.asarray(0.0))
    args = dict(dt=dt, tau_sensor=0.02, tau_torque=0.005)
    st = tailfan_init(1000.0, Nc, N)
    taus = []
    for _ in range(6):
        st, _, active = tailfan_step(st, Nc, N, Nc + 1.0, Kp, Ki, 0.1, free, **args)
        taus.append(float(st.tau_cmd))
        assert int(active) == 0
    assert taus[0] == pytest.approx(1000.0 + Kp * 1.0, rel=1e-12)
    np.testing.assert_allclose(np.diff(taus), dt * Ki * 1.0, rtol=1e-9)
    capped = dataclasses.replace(free, torque_max=jnp.asarray(1100.0))
    st = tailfan_init(1000.0, Nc, N)
    for _ in range(400):  # the back-calculation closes 12 % of the gap a sample
        st, _, active = tailfan_step(st, Nc, N, Nc + 1.0, Kp, Ki, 0.1, capped, **args)
    assert int(active) == 2 and float(st.tau_cmd) == pytest.approx(1100.0, rel=1e-12)
    assert float(Kp * 1.0 + st.I[0]) == pytest.approx(1100.0 + Kp * 1.0, rel=1e-9)


def test_tailfan_torque_floor_holds_and_names_itself():
    # a speed far above its command asks for negative torque: the motors give their floor
    # (no regeneration), and the active regulator is the floor's (TAILFAN_ACTIVE)
    from turboelectric.control.fadec import TAILFAN_ACTIVE, TailFanLimits, tailfan_init, tailfan_step  # noqa: PLC0415

    limits = TailFanLimits(N_max=jnp.asarray(1e4), torque_max=jnp.asarray(1e9), P_max=jnp.asarray(1e12),
                           torque_min=jnp.asarray(0.0))
    st = tailfan_init(100.0, 80.0, 200.0)
    st, tau, active = tailfan_step(st, 80.0, 200.0, 60.0, 50.0, 400.0, 0.1, limits, dt=0.015, tau_sensor=0.02,
                                   tau_torque=0.005)
    assert float(st.tau_cmd) == 0.0 and TAILFAN_ACTIVE[int(active)] == "torque_min"


def test_air_data_corrections_are_the_isentropic_ram_of_the_standard_atmosphere():
    # δ = Pt0/101,325 Pa and θ = Tt0/288.15 K with γ = 1.4 ram on ambiance's ISA statics:
    # what the FADEC corrects its speeds and acceleration limits by
    from ambiance import Atmosphere  # noqa: PLC0415

    from turboelectric.control.accel_schedule import air_data_theta  # noqa: PLC0415
    from turboelectric.control.closed_loop import air_data_delta  # noqa: PLC0415

    for alt, mach in [(0.0, 0.0), (3000.0, 0.45), (10668.0, 0.78), (12192.0, 0.85)]:
        geometric = alt * 6356766.0 / (6356766.0 - alt)  # ambiance takes geometric altitude
        a = Atmosphere(geometric)
        ram = 1.0 + 0.2 * mach**2
        assert float(air_data_delta(alt, mach)) == pytest.approx(float(a.pressure[0]) * ram**3.5 / 101325.0, rel=1e-6)
        assert float(air_data_theta(alt, mach)) == pytest.approx(float(a.temperature[0]) * ram / 288.15, rel=1e-6)


@pytest.fixture(scope="module")
def takeoff_runs(system, ctrl):
    # the three cases side by side in one call of the compiled loop (CASE_BATCH lanes), as
    # the takeoff study flies them
    runs = simulate_cases(system, ctrl, [takeoff_profile()] * len(CASES), [system.health.pair(c) for c in CASES])
    return dict(zip(CASES, runs, strict=True))


@pytest.fixture(scope="module")
def takeoff(system, ctrl, takeoff_runs):
    rated = rated_thrust(system, ctrl)
    return {c: summarize(r, *rated_args(rated)) for c, r in takeoff_runs.items()}


@pytest.mark.slow
def test_faa_takeoff_95_percent_thrust_within_5_s_new_and_end_of_life(takeoff):
    for case in ("mixed", "new", "eol"):
        t95 = takeoff[case].t95_s
        assert t95.GTF1 < 5.0 and t95.GTF2 < 5.0 and t95.total < 5.0, (case, t95)
    # the paper's Fig. 12: the new engine answers faster than the end-of-life one
    mixed = takeoff["mixed"].t95_s
    assert mixed.GTF1 < mixed.GTF2
    assert takeoff["new"].t95_s.total < takeoff["eol"].t95_s.total


@pytest.mark.slow
def test_takeoff_times_are_the_papers(takeoff):
    # Fig. 12a: new and end-of-life GTFs both reach 95 % of rated thrust in less than 3 s,
    # the new one "about a half second faster" (taken here as a quarter to one second)
    for case in ("mixed", "new", "eol"):
        t95 = takeoff[case].t95_s
        assert max(t95.GTF1, t95.GTF2, t95.tailfan) < 3.0, (case, t95)
    mixed = takeoff["mixed"].t95_s
    assert 0.25 <= mixed.GTF2 - mixed.GTF1 <= 1.0, mixed
    assert 0.25 <= takeoff["eol"].t95_s.GTF1 - takeoff["new"].t95_s.GTF1 <= 1.0


@pytest.mark.slow
def test_takeoff_is_no_faster_than_the_acceleration_schedule_allows(ctrl, takeoff, takeoff_runs):
    # The FADEC lets the HP spool accelerate at most at the schedule's rate, so going from
    # its speed at the lever slam to its speed when the thrust reaches 95 % takes at least
    # the integral of dN/Ndot_max(N) over that range. Sea-level static ISA: θ2 = δ2 = 1,
    # corrected speed and acceleration are the physical ones.
    from turboelectric.control.accel_schedule import accel_limit  # noqa: PLC0415
    from turboelectric.studies.takeoff import STEP_TIME_S  # noqa: PLC0415

    col = RECORDED.index("N_H")
    for case in ("new", "eol"):
        r = takeoff_runs[case]
        t = np.asarray(r.t)
        N_H = np.asarray(r.records["gtf"])[:, 0, col]
        allowed = np.array([float(accel_limit(ctrl.accel, 0.0, 0.0, n)) for n in N_H])
        after = t >= STEP_TIME_S
        # the limit holds sample by sample (its regulator is an integrator: a few per cent
        # of overshoot is the loop's own, more is a leak that would void the bound)
        Ndot = np.diff(N_H) / np.diff(t)
        assert np.all(Ndot[after[1:]] <= 1.05 * allowed[1:][after[1:]]), case
        t95 = takeoff[case].t95_s.GTF1
        i0 = np.searchsorted(t, STEP_TIME_S)
        i95 = np.searchsorted(t, STEP_TIME_S + t95)
        grid = np.linspace(N_H[i0], N_H[i95], 2001)
        rate = np.array([float(accel_limit(ctrl.accel, 0.0, 0.0, n)) for n in grid])
        fastest = float(np.sum(np.diff(grid) / np.maximum(rate[1:], rate[:-1])))
        assert N_H[i95] > N_H[i0] and t95 >= fastest, (case, t95, fastest)


@pytest.mark.slow
def test_faa_takeoff_keeps_10_percent_stall_margin(takeoff):
    for case, s in takeoff.items():
        assert min(s.SM_LPC_min_pct.values()) >= 10.0, (case, s.SM_LPC_min_pct)
        assert min(s.SM_HPC_min_pct.values()) >= 10.0, (case, s.SM_HPC_min_pct)


@pytest.mark.slow
def test_end_of_life_takeoff_meets_the_designed_egt_limit(system, ctrl, takeoff_runs):
    # the paper's finding: with the limit as designed (5 % lower), the end-of-life engine's
    # EGT regulator takes control during the takeoff acceleration and holds it there to the
    # end; the new engine's may pace its fuel on the way up (the acceleration schedule asks
    # for more fuel than the EGT loop's proportional headroom allows) but lets it settle at
    # its commanded speed, below the limit
    from turboelectric.control.closed_loop_runs import _chunk  # noqa: PLC0415

    lim = _one_limits(ctrl)
    designed = dataclasses.replace(lim, EGT_max=lim.EGT_max / 1.05)
    programs = len(_chunk._programs)
    res = simulate_closed_loop(system, with_limits(ctrl, designed), takeoff_profile(), health=system.health.pair("mixed"))
    # other limits are other values of the same arguments: the loop the takeoff compiled
    # flies them (a designed controller's leaves are as strongly typed as with_limits')
    assert programs >= 1 and len(_chunk._programs) == programs
    active = np.asarray(res.records["active"])
    egt = ACTIVE_NAMES.index("EGT_max")
    assert np.all(active[-100:, 1] == egt) and not np.any(active[-100:, 0] == egt)
    EGT = np.asarray(res.records["gtf"])[:, 0, RECORDED.index("EGT")]
    assert EGT.max() < float(designed.EGT_max)
    _check_within_limits(res, designed)


@pytest.mark.slow
def test_takeoff_study_reports_the_papers_two_findings(system, ctrl, tmp_path):
    import json  # noqa: PLC0415

    out = tmp_path / "takeoff"
    summary = run_takeoff(out, ("mixed",), system=system, ctrl=ctrl, egt_raise=0.05)
    from turboelectric.studies.takeoff import jsonable  # noqa: PLC0415

    assert json.loads((out / "summary.json").read_text()) == jsonable(summary)
    assert (out / "index.html").exists() and (out / "takeoff_findings.png").stat().st_size > 0
    f = summary.findings
    raised = summary.cases["mixed"]
    # EGT: on the designed limit the end-of-life GTF2 is held by its EGT regulator and falls
    # short of the thrust it makes on the raised limit; the new GTF1 settles below it (its
    # EGT loop may pace the fuel on the way up, test_end_of_life_takeoff_meets_the_designed_egt_limit)
    e = f.EGT_designed_limit
    assert e.EGT_regulator_holds_at_end == PerGTF(GTF1=False, GTF2=True)
    assert e.EGT_regulator_in_control.GTF2 and e.EGT_max_K.GTF1 < e.EGT_limit_K
    assert e.t95_s.GTF2 > raised.t95_s.GTF2
    assert e.EGT_max_K.GTF2 <= e.EGT_limit_K * 1.005
    # VBV: on the baseline rule the LPC margin of each engine dips lower than on the
    # schedule with the idle opening, and the end-of-life engine below 10 %
    v = f.VBV_baseline_rule
    for g in ("GTF1", "GTF2"):
        assert getattr(v.SM_LPC_min_pct, g) < getattr(raised.SM_LPC_min_pct, g) - 1.0
    assert v.SM_LPC_min_pct.GTF2 < 10.0 <= raised.SM_LPC_min_pct.GTF2


def _slam(system, ctrl, alt, mach):
    return simulate_closed_loop(system, ctrl, takeoff_profile(alt_m=alt, mach=mach))


def _check_within_limits(res, limits, tol=0.005):
    g = np.asarray(res.records["gtf"])
    L = limits
    for name, lim in (("N_L", L.N_L_max), ("N_H", L.N_H_max), ("Ps3", L.Ps3_max), ("EGT", L.EGT_max)):
        worst = g[:, :, COL[name]].max()
        assert worst <= float(lim) * (1 + tol), f"{name} reached {worst:.6g}, limit {float(lim):.6g}"
    ru = g[:, :, COL["Wf"]] / g[:, :, COL["Ps3"]]
    assert ru.max() <= float(L.RU_max) * (1 + tol) and ru.min() >= float(L.RU_min) * (1 - tol)


@pytest.mark.slow
@pytest.mark.parametrize("alt, mach", WHERE, ids=["SLS", "35kft"])
def test_pla_slam_stays_within_limits(system, ctrl, alt, mach):
    res = _slam(system, ctrl, alt, mach)
    _check_within_limits(res, _one_limits(ctrl))


@pytest.mark.slow
@pytest.mark.parametrize("alt, mach", WHERE, ids=["SLS", "35kft"])
def test_binding_N_H_limit_is_held_in_a_slam(system, ctrl, alt, mach):
    # a red line the engine would cross at full power: the N_H regulator must hold it
    where = (alt, mach)
    free = _slam(system, ctrl, *where)
    NH_top = float(np.asarray(free.records["gtf"])[-1, 0, COL["N_H"]])
    lim = dataclasses.replace(_one_limits(ctrl), N_H_max=jnp.asarray(0.98 * NH_top))
    res = _slam(system, with_limits(ctrl, lim), *where)
    _check_within_limits(res, lim)
    active = np.asarray(res.records["active"])
    assert np.any(active[-1] == ACTIVE_NAMES.index("NH_max"))
    # and the engine does get to its red line (the limiter is not just cutting fuel)
    assert float(np.asarray(res.records["gtf"])[-1, 0, COL["N_H"]]) > 0.995 * float(lim.N_H_max)


@pytest.mark.slow
def test_set_point_takes_over_from_a_limit_without_overshoot(system, ctrl):
    # 5 s on a binding N_H limit at full PLA, then a PLA whose Nfc command lies below it
    free = _slam(system, ctrl, 0.0, 0.0)
    NH_top = float(np.asarray(free.records["gtf"])[-1, 0, COL["N_H"]])
    lim = dataclasses.replace(_one_limits(ctrl), N_H_max=jnp.asarray(0.97 * NH_top))
    c = with_limits(ctrl, lim)
    prof = takeoff_profile(step_time_s=0.0, pla_from=80.0)
    t = DT * np.arange(prof.pla_deg.shape[0])
    prof = dataclasses.replace(prof, pla_deg=jnp.where(jnp.asarray(t) < 5.0, 80.0, 66.0))
    res = simulate_closed_loop(system, c, prof)
    active = np.asarray(res.records["active"])
    assert np.all(active[int(4.0 / DT):int(5.0 / DT), 0] == ACTIVE_NAMES.index("NH_max"))
    cmd = float(np.asarray(res.records["Nfc_cmd"])[-1])
    nfc = np.asarray(res.records["gtf"])[int(5.0 / DT):, 0, COL["Nfc_pct"]]
    assert nfc[-1] == pytest.approx(cmd, abs=0.2)
    assert nfc[0] > cmd + 5.0  # it had to come down to the new command
    # coming down: no dip through the command by more than 2 % of it
    assert nfc.min() >= cmd - 0.02 * cmd
    assert active[-1, 0] == ACTIVE_NAMES.index("Nfc")


@pytest.mark.slow
def test_the_chunked_loop_equals_one_uninterrupted_scan(system, ctrl):
    # run_cases hands the loop's carry from one compiled call of CHUNK_STEPS steps to the
    # next: a PLA step whose transient crosses that boundary must come out as one scan
    # over the whole profile gives it (run_closed_loop, traced as a single lax.scan)
    import jax  # noqa: PLC0415

    from turboelectric.control.closed_loop import CHUNK_STEPS, constant_profile, run_cases, run_closed_loop, trim

    n = CHUNK_STEPS + 300
    k_step = CHUNK_STEPS - 150
    prof = constant_profile(n, alt_m=3000.0, mach=0.4, pla_deg=62.0)
    prof = dataclasses.replace(prof, pla_deg=jnp.where(jnp.arange(n) >= k_step, 74.0, 62.0))
    state0, base, _ = trim(system, ctrl, prof)
    chunked = run_cases(system, ctrl, [state0], [base], [prof])[0]
    whole = jax.jit(run_closed_loop)(system, ctrl, state0, base, prof)
    g_c, g_w = np.asarray(chunked.records["gtf"]), np.asarray(whole.records["gtf"])
    assert g_c.shape == g_w.shape == (n, 2, len(RECORDED))
    nfc = g_c[:, 0, COL["Nfc_pct"]]
    assert nfc[CHUNK_STEPS] - nfc[k_step] > 1.0  # still spooling up at the boundary
    # the two differ only by the chord iterations' stopping points (flow balance 1e-9)
    np.testing.assert_allclose(g_c[:, :, COL["Nfc_pct"]], g_w[:, :, COL["Nfc_pct"]], rtol=1e-7)
    np.testing.assert_allclose(g_c[:, :, COL["SM_HPC"]], g_w[:, :, COL["SM_HPC"]], atol=1e-5)
    np.testing.assert_allclose(chunked.t, np.asarray(whole.t), rtol=1e-12)
    # The chunked loop holds the steps of a settled state (closed_loop.QUIET_RTOL): most of
    # the trimmed stretch before the lever moves is held, none of the spool-up, and the
    # comparison above covers both.
    s = np.asarray(chunked.records["t_states"])
    held = np.all(s[1:] == s[:-1], axis=1)
    assert held[:k_step - 1].mean() > 0.5
    assert not held[k_step:k_step + 300].any()


@pytest.mark.slow
def test_cases_flown_side_by_side_each_fly_as_alone(system, ctrl, takeoff_runs):
    # the batch shares the chord solver's Jacobian refreshes, nothing else: each case's
    # response is its own, to the flow balance's tolerance. Alone, a case flies beside
    # copies of itself in the same program; a program of another width is compared with
    # a lone case in tests/test_montecarlo.py (a case in its block flies as alone).
    prof = takeoff_profile()
    together = [takeoff_runs["new"], takeoff_runs["eol"]]
    for case, res in zip(("new", "eol"), together, strict=True):
        alone = simulate_closed_loop(system, ctrl, prof, health=system.health.pair(case))
        np.testing.assert_allclose(np.asarray(res.records["gtf"])[:, :, COL["Fn"]],
                                   np.asarray(alone.records["gtf"])[:, :, COL["Fn"]], rtol=1e-6)
    fn_new, fn_eol = (np.asarray(r.records["gtf"])[-1, 0, COL["Fn"]] for r in together)
    assert fn_eol < fn_new  # and the two lanes really carried different engines


def test_run_cases_refuses_a_lane_count_that_is_not_a_count():
    from turboelectric.control.closed_loop import run_cases  # noqa: PLC0415
    from turboelectric.errors import InputError  # noqa: PLC0415

    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputError, match="lanes"):
            run_cases(None, None, [], [], [], lanes=bad)


@pytest.mark.slow
def test_progress_of_a_batch_counts_every_lane_step_to_the_end(system, ctrl):
    # run_cases tells progress(done, total) after each call: done grows to total, also when
    # the last group is padded (5 cases in groups of 3) and longer than the first (two chunks)
    from turboelectric.control.closed_loop import CASE_BATCH, CHUNK_STEPS, constant_profile, run_cases, trim  # noqa: PLC0415

    short, long = constant_profile(40, pla_deg=51.0), constant_profile(CHUNK_STEPS + 10, pla_deg=51.0)
    state0, base, _ = trim(system, ctrl, short)
    told = []
    run_cases(system, ctrl, [state0] * 5, [base] * 5, [short] * 4 + [long], progress=lambda k, n: told.append((k, n)))
    done, totals = [k for k, _ in told], {n for _, n in told}
    assert len(told) == 3 and done == sorted(done) and len(totals) == 1
    assert done[-1] == totals.pop() == CASE_BATCH * (CHUNK_STEPS + 2 * CHUNK_STEPS)
