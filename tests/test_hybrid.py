"""A battery on each DC bus (issue 22): the EMS rule in the closed loop (control.ems), the
load-levelling study and its command (studies.hybrid, `turboelectric hybrid`), every run's
energy balance."""

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.control import design as control_design
from turboelectric.control.closed_loop import DT, RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, simulate_cases
from turboelectric.electrical.battery import BatteryInputs
from turboelectric.studies.hybrid_summary import CaseMetrics
from turboelectric.studies.hybrid import REQUIRED_SM_PCT, REQUIRED_T95_S, TAKEOFF_CASES, meets, with_packs
from turboelectric.studies.hybrid_energy import energy_balance
from turboelectric.studies.takeoff import takeoff_profile

cli = CliRunner()
PACK = BatteryInputs(energy_kWh=20.0, power_kW=250.0)
# a short flight: taxi, takeoff, a climb to 1,500 ft, an idle descent and landing, taxi in
SHORT_FLIGHT = """t_s,alt_ft,mach,PLA_deg,GTF_PLA_offset_deg,tailfan_PLA_offset_deg,phase
0,0,0.0,51,0,0,taxi-out
10,0,0.0,51,0,0,takeoff
12,0,0.0,80,0,0,takeoff
52,0,0.25,80,0,0,climb
100,1500,0.30,80,0,0,climb
110,1500,0.30,51,0,0,descent
300,0,0.22,51,0,0,landing
330,0,0.0,51,0,0,taxi-in
400,0,0.0,51,0,0,taxi-in
"""


# the split's optimization on a short takeoff (0.6 s, the lever moved at 0.3 s): the
# differentiable program's compilation does not grow with the run, its evaluations do
SPLIT_DURATION_S, SPLIT_STEP_S = 0.6, 0.3


@pytest.fixture(scope="module")
def split_program(system, ctrl):
    """The split's objective with its gradient (studies.hybrid_split) on the short takeoff
    with 20 kWh / 250 kW packs, compiled once for the module, and its gradient by every
    parameter beside central differences (`tune.gradient_check`), taken here: the command
    flown next reuses the compiled program, and its mission drops JAX's in-memory programs
    (report.writer.release_memory), after which a later test would trace it again.
    (controller, profile, value_and_grad, gradient rows)."""
    from turboelectric.control.closed_loop import trim
    from turboelectric.studies.hybrid_split import split_objective
    from turboelectric.studies.takeoff import rated_thrust
    from turboelectric.studies.tune import gradient_check, parameter_names

    # the command's own controller (strongly typed leaves), so that the trims handed to the
    # program here are what the command hands it: the same compiled program serves both
    hybrid = with_packs(system, ctrl, PACK)
    profile = takeoff_profile(duration_s=SPLIT_DURATION_S, step_time_s=SPLIT_STEP_S)
    objective = split_objective(system, hybrid, profile, rated_thrust(system, hybrid)[2], step_time_s=SPLIT_STEP_S)
    names = parameter_names(hybrid)
    rows = gradient_check(objective, [trim(system, hybrid, profile, system.health.pair("new"))[:2]], np.zeros(len(names)),
                          h=1e-4, names=names)
    return hybrid, profile, objective, rows


@pytest.fixture(scope="module")
def hybrid_json(system, ctrl, split_program, tmp_path_factory):
    """`turboelectric hybrid --json` on the session's controller (its design is the
    session's: the command would design the same one anew), the split optimized on the
    short takeoff in the module's compiled program (two iterations) and flown on the full one."""
    import functools

    from turboelectric.studies import hybrid as hybrid_study
    from turboelectric.studies.hybrid_split import optimize_split

    _, profile, objective, _ = split_program
    short = functools.partial(optimize_split, profile=profile, step_time_s=SPLIT_STEP_S, objective=objective)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(control_design, "design_controller", lambda system_asked, **options: ctrl)
        mp.setattr(hybrid_study, "optimize_split", short)
        folder = tmp_path_factory.mktemp("hybrid")
        out = folder / "report"
        flight = folder / "short.csv"
        flight.write_text(SHORT_FLIGHT)
        r = cli.invoke(app, ["hybrid", "--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "0,100,250",
                             "--mission-profile", str(flight), "--no-faults", "--split-iterations", "2",
                             "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


@pytest.fixture(scope="module")
def flown(system, ctrl):
    """The takeoff of both healths with 20 kWh / 1 MW packs, which the takeoff never drives
    to their limit, and a third run: the new engines' takeoff with string 1 opening at
    t = 6 s, at full power. One call of the command's compiled program (its three lanes)."""
    hybrid = with_packs(system, ctrl, dataclasses.replace(PACK, power_kW=1000.0))
    opened = takeoff_profile()
    t = DT * np.arange(opened.pla_deg.shape[0])
    opened = dataclasses.replace(opened, connected=jnp.stack([jnp.where(t >= 6.0, 0.0, 1.0), jnp.ones(t.size)], 1))
    runs = simulate_cases(system, hybrid, [takeoff_profile()] * 2 + [opened],
                          [system.health.pair(c) for c in TAKEOFF_CASES] + [system.health.pair("new")])
    return hybrid, dict(zip(TAKEOFF_CASES + ("string_open",), runs))


def test_the_command_reports_both_takeoffs_the_smallest_pack_and_the_balances(hybrid_json):
    out, s = hybrid_json
    assert (out / "index.html").exists() and (out / "hybrid_takeoff.png").exists()
    assert json.loads((out / "summary.json").read_text())["smallest_pack"] == s["smallest_pack"]
    for name in ("with_battery", "without_battery", "ems_law_without_pack"):
        t = s["takeoff"][name]
        assert set(t["cases"]) == set(TAKEOFF_CASES)
        # the worst case is the end-of-life one: slower and with less margin than the new
        assert t["t95_s"] == t["cases"]["eol"]["t95_s"] >= t["cases"]["new"]["t95_s"]
        assert t["cases"]["eol"]["SM_LPC_min_pct"] < t["cases"]["new"]["SM_LPC_min_pct"]
        assert 0.5 < t["t95_s"] < 5.0 and 0.0 < t["SM_LPC_min_pct"] < 50.0
    w, wo, law = (s["takeoff"][k]["cases"] for k in ("with_battery", "without_battery", "ems_law_without_pack"))
    for c in TAKEOFF_CASES:
        # the packs carry the tail fan's rise: it reaches 95 % sooner than when it follows
        # the GTFs, or than when it leads with nothing but the generators' schedule behind it
        assert w[c]["t95_tailfan_s"] < wo[c]["t95_tailfan_s"] - 0.1
        assert w[c]["t95_tailfan_s"] < law[c]["t95_tailfan_s"]
        assert w[c]["pack_P_bus_max_kW"] > 50.0
        # with nothing to give, the law's packs give nothing
        assert law[c]["pack_P_bus_max_kW"] == 0.0 and law[c]["pack_throughput_kWh"] == 0.0
    # the sweep starts at the system without packs; the smallest pack that meets the
    # issue's requirement (t95 under 3 s, both margins at 10 % or more) is reported and
    # no smaller one in the sweep meets it
    sweep = s["sweep"]
    assert [e["power_kW"] for e in sweep] == [0.0, 100.0, 250.0]
    ok = lambda m: m["t95_s"] < 3.0 and min(m["SM_LPC_min_pct"], m["SM_HPC_min_pct"]) >= 10.0  # noqa: E731
    passing = [e["power_kW"] for e in sweep if all(ok(m) for m in e["cases"].values())]
    sp = s["smallest_pack"]
    assert sp["kW"] == (passing[0] if passing else None)
    assert sp["without_battery_meets"] == (0.0 in passing)
    # energy balance of every run (issue 22: 1e-6): without, with, the law alone, the
    # optimized split, the sweep's 100 kW, the mission both ways
    assert len(s["energy_balance"]) == 2 * 5 + 2
    assert s["energy_balance_rel_err"] < 1e-6
    assert s["pack"]["n_parallel"] >= 1 and s["pack"]["mass_kg_total"] > 0.0
    # PyBaMM's Thevenin model against ours (issue 22: within 0.5 %), where PyBaMM is installed
    pytest.importorskip("pybamm")
    assert s["pybamm_voltage_max_err_pct"] < 0.5


def test_the_split_gradient_through_the_loop_with_packs_matches_central_differences(split_program):
    """Reverse-mode derivatives of the whole closed loop with packs (every solve by the
    implicit function theorem, the EMS's clips by their branches) against central
    differences of the same program: the tuning's three factors and the EMS's ramp factor
    at each knot. A knot the short takeoff's spooling GTFs never come near moves nothing:
    its derivative is exactly zero."""
    rows = split_program[3]
    assert len(rows) == 8  # the tuning's three factors, the ramp factor at five knots
    by = {r["factor"]: r for r in rows}
    for r in rows:
        assert np.isfinite(r["grad"]) and abs(r["grad"] - r["central_difference"]) <= (
            1e-4 * abs(r["central_difference"]) + 1e-12), rows
    assert by["accel_scale"]["grad"] < 0.0  # more allowed acceleration: less thrust shortfall
    # a faster rise of the generators' share while the GTFs leave idle loads their LP
    # spools sooner: they accelerate later, and the thrust falls further short
    assert by["ramp_factor_60pct"]["grad"] > 0.0
    assert all(by[f"ramp_factor_{k}pct"]["grad"] == 0.0 for k in (80, 90, 100))


def test_the_optimized_split_lowers_its_objective_and_flies_within_the_packs_limits(hybrid_json):
    """The command's split (optimized on the short takeoff here): its objective fell, its
    factors lie in their range, its gradient along its direction matches a central
    difference, and the full takeoff flown with it keeps every pack within its rating, its
    current limit and SOC window; a slower generator ramp at idle speeds leaves more of the
    rise to the packs, so they give more energy than under the rule as designed."""
    from turboelectric.studies.hybrid_split import SPLIT_RANGE

    s = hybrid_json[1]
    r = s["split"]
    assert r["optimized"]["objective"] < r["start"]["objective"]
    assert all(SPLIT_RANGE[0] * (1 - 1e-12) <= f <= SPLIT_RANGE[1] * (1 + 1e-12) for f in r["ramp_factor"])
    assert r["gradient_check"]["rel_err"] < 1e-3, r["gradient_check"]
    assert r["ramp_factor"][0] < 1.0
    opt, rule = s["takeoff"]["optimized_split"]["cases"], s["takeoff"]["with_battery"]["cases"]
    pack = PACK.pack()
    I_max = float(PACK.converter(pack).I_pack_max_A)
    for c in TAKEOFF_CASES:
        m = opt[c]
        assert m["pack_P_bus_max_kW"] <= 250.0 * (1 + 1e-9) and m["pack_I_max_A"] <= I_max * (1 + 1e-9)
        assert m["pack_SOC_min"] > float(pack.SOC_min)
        assert m["pack_throughput_kWh"] > rule[c]["pack_throughput_kWh"]


def test_the_ems_ramps_the_generators_and_its_packs_idle_once_the_takeoff_settles(flown):
    hybrid, runs = flown
    ems = hybrid.ems
    for c in TAKEOFF_CASES:
        r = runs[c]
        b, f = r.records["battery"], r.records["strings"]
        P_bus = np.asarray(b.P_bus)
        assert P_bus.max() > 100e3, c
        # while the packs carry the difference, the generators' shaft power, as the plant
        # solved it, rises at the ramp through the generator's and rectifier's efficiencies
        # (the cable's loss, which they carry on top, growing with it: 10 % allowed)
        t = np.asarray(r.t)
        gen = np.asarray(f.P_generator_shaft)
        a, z = np.searchsorted(t, 1.1), np.searchsorted(t, 1.9)
        assert np.all(P_bus[a:z] > 1e3), c
        slope = (gen[z] - gen[a]) / (t[z] - t[a])
        np.testing.assert_allclose(slope, float(ems.ramp_W_per_s) / float(ems.eta_supply), rtol=0.1)
        # settled at takeoff power, the generators carry everything: the packs idle
        assert np.all(np.abs(P_bus[t > 8.0]) < 1.0), c
        energy = energy_balance(r, DT, ems)
        assert energy.rel_err < 1e-6, c


def test_an_open_strings_pack_gives_nothing_and_the_other_rides_the_step(flown):
    hybrid, runs = flown
    r = runs["string_open"]
    t = np.asarray(r.t)
    b = r.records["battery"]
    P_bus, P_pack = np.asarray(b.P_bus), np.asarray(b.P_pack)
    after = t >= 6.0
    # the opened string's pack: nothing into a bus that is off the motor, nothing drawn
    assert np.all(P_bus[after, 0] == 0.0) and np.all(P_pack[after, 0] == 0.0)
    # the healthy string's pack takes the step of its motor's demand while its generator
    # ramps up to it, then idles again
    assert P_bus[(t >= 6.0) & (t < 6.5), 1].max() > 100e3
    assert np.all(np.abs(P_bus[t > 9.5, 1]) < 1.0)
    assert energy_balance(r, DT, hybrid.ems).rel_err < 1e-6


def test_the_packs_unload_the_gtfs_while_they_spool_up(flown, system, ctrl):
    """The generators take less from the LP spools during the acceleration than without
    packs, and the same once settled (both runs on the same schedule at full power)."""
    _, runs = flown
    without = simulate_cases(system, ctrl, [takeoff_profile()], [system.health.pair("new")])[0]
    P_with = np.asarray(runs["new"].records["gtf"])[:, :, RECORDED_COLUMN["P_LP_ext"]]
    P_without = np.asarray(without.records["gtf"])[:, :, RECORDED_COLUMN["P_LP_ext"]]
    t = np.asarray(without.t)
    spool = (t > 1.2) & (t < 2.0)
    assert np.all(P_with[spool] < P_without[spool])
    np.testing.assert_allclose(P_with[-1], P_without[-1], rtol=2e-3)
    # the published run's balance closes too, with no pack in it, from each GTF's fuel on
    balance = energy_balance(without, DT)
    assert balance.rel_err < 1e-6 and balance.engine1.throughput_J > 0.0 and balance.engine2.throughput_J > 0.0
    # and it can fail: the VBV's and customer bleed's flux left out (what leaves overboard
    # at idle, the VBV open), or the spools' acceleration (a takeoff spools up), opens it
    for left_out in ("H_bleeds", "P_spool_acceleration"):
        e = without.records["engines"]
        broken = dataclasses.replace(without, records={
            **without.records, "engines": dataclasses.replace(e, **{left_out: 0.0 * getattr(e, left_out)})})
        assert energy_balance(broken, DT).engine1.rel_err > 1e-4, left_out
    tf = np.asarray(without.records["tailfan"])[:, TAILFAN_RECORDED_COLUMN["P_motors"]]
    assert tf[-1] > 1e6


def test_meets_is_the_requirement():
    ok = CaseMetrics(t95_s=REQUIRED_T95_S - 0.01, t95_tailfan_s=1.0, t95_gtf_s=1.0, SM_LPC_min_pct=REQUIRED_SM_PCT,
                     SM_HPC_min_pct=20.0, EGT_max_K=1000.0)
    assert meets(ok)
    assert not meets(dataclasses.replace(ok, t95_s=REQUIRED_T95_S))
    assert not meets(dataclasses.replace(ok, SM_LPC_min_pct=REQUIRED_SM_PCT - 1e-9))


@pytest.mark.parametrize("args, words", [
    ([], "give the packs' size"),
    (["--battery-kwh", "0", "--battery-kw", "250"], "--battery-kwh 0"),
    (["--battery-kwh", "20", "--battery-kw", "-5"], "--battery-kw -5"),
    (["--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "1,x"], "--sweep-kw"),
    (["--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "-1"], "--sweep-kw"),
    (["--battery-kwh", "20", "--battery-kw", "250", "--split-iterations", "0"], "--split-iterations"),
])
def test_bad_sizes_are_refused_by_name_before_any_design(args, words, tmp_path, monkeypatch):
    def no_design(*a, **k):
        raise AssertionError("designed a controller for a refused input")

    monkeypatch.setattr(control_design, "design_controller", no_design)
    r = cli.invoke(app, ["hybrid", *args, "--out", str(tmp_path / "r")])
    assert r.exit_code != 0
    assert words in r.output
    assert not (tmp_path / "r").exists()


def test_the_splits_settings_are_refused_by_name_before_any_design(tmp_path, monkeypatch):
    from turboelectric.control import ems as rule
    from turboelectric.electrical.network import StringParams
    from turboelectric.errors import InputError
    from turboelectric.studies.hybrid import run_hybrid

    monkeypatch.setattr(control_design, "design_controller", lambda *a, **k: pytest.fail("designed"))
    for bad in (0, 2.5, True):
        with pytest.raises(InputError, match="split_iterations"):
            run_hybrid(tmp_path / "r", battery_kwh=20.0, battery_kw=250.0, split_iterations=bad)
    assert not (tmp_path / "r").exists()
    string = StringParams.starc_abl()
    for bad in ([1.0, 2.0], [1.0, 1.0, 0.0, 1.0, 1.0], [1.0, "x", 1.0, 1.0, 1.0], [1.0, 1.0, float("nan"), 1.0, 1.0]):
        with pytest.raises(InputError, match="ramp_factor"):
            rule.ems_from_inputs(PACK, string, ramp_factor=bad)
    # whatever sequence is given, the EMS holds one array: one pytree, one compiled loop
    ems = rule.ems_from_inputs(PACK, string, ramp_factor=[1.0, 0.5, 1.0, 1.0, 2.0])
    assert isinstance(ems.ramp_factor, np.ndarray) and ems.ramp_factor.shape == (len(rule.RAMP_NFC_PCT),)


def test_the_mission_discharges_at_takeoff_recharges_at_idle_and_pays_for_the_packs_mass(hybrid_json):
    m = hybrid_json[1]["mission"]
    soc = m["SOC"]
    # the takeoff draws on the packs, the idle descent and taxi give most of it back
    assert soc["min"] < soc["start"] - 1e-4
    assert soc["end"] - soc["min"] > 0.5 * (soc["start"] - soc["min"])
    assert m["discharged_kWh"] > 0.0 and m["charged_kWh"] > 0.0
    # what the packs gave and took is small beside the fuel: the loop's fuel moves by less
    # than 0.5 %, the packs' mass costs more than that gain
    f = m["fuel_burned_kg"]
    assert abs(f["with_battery"] / f["without_battery"] - 1.0) < 5e-3
    assert m["pack_mass_fuel_kg"] > 0.0
    assert m["net_fuel_effect_kg"] > 0.0
    for name in ("without_battery", "with_battery"):
        assert m["energy_balance"][name]["rel_err"] < 1e-6


def test_a_pack_on_the_healthy_link_rides_the_fan_through_a_string_opening(system, ctrl):
    """String 1 opens at cruise demand on the detailed model: without packs the healthy
    generator, at its current limit, leaves the fan short of its power (the fault study's
    figure); with a pack on each link the healthy link's pack makes up the difference
    through its droop, the opened string's pack gives nothing (its link has no load), and
    the fan keeps its power."""
    from turboelectric.studies.hybrid_faults import fault_ride_through

    r = fault_ride_through(system, ctrl, PACK.pack(), 1e3 * PACK.power_kW, lambda m: None, kinds=("string-open",),
                           duration_s=3.0)["string-open"]
    wo, w = r.without_battery, r.with_battery
    assert wo.fan_power_kept_pct < 95.0
    assert w.fan_power_kept_pct > 99.5
    assert w.carrying_string == 2
    P_open, P_healthy = w.battery_P_end_W
    assert abs(P_open) < 1.0 and P_healthy > 50e3
    # the pack gives at least what the fan lacked without it, and less than the whole fan
    lacked_W = (1.0 - wo.fan_power_kept_pct / 100.0) * wo.fan_power_before_W
    assert lacked_W < P_healthy < wo.fan_power_before_W
    assert w.ride_through_s > 60.0 and w.ride_through_limit in ("SOC_low", "V_low", "I_discharge", "T_cell")
    assert w.battery_SOC_end[1] < w.battery_SOC_end[0] == pytest.approx(0.8, abs=1e-12)
    # the mechanism: without the pack the healthy link sags into the motor drive's
    # derating (below 95 % of 1 kV at the inverter), with it the droop holds it above
    assert wo.healthy_bus_final_V < 950.0 < w.healthy_bus_final_V


def test_jit_vmap_and_grad_through_the_ems_rule():
    """The rule and the packs over a step of the tail fan's demand, without the plant: the
    SOC at the end by the ramp of the generators' share, by jax.grad against a central
    difference, jitted and vmapped over pack sizes. A faster ramp leaves the packs less to
    give, so the SOC ends higher."""
    import jax

    from turboelectric.control import ems as rule
    from turboelectric.electrical.network import StringParams

    base = rule.ems_from_inputs(PACK, StringParams.starc_abl())
    demand = jnp.concatenate([jnp.full(20, 0.6e6), jnp.full(180, 1.2e6)])

    def soc_end(ramp, n_parallel, factor=np.ones(len(rule.RAMP_NFC_PCT))):
        ems = dataclasses.replace(base, ramp_W_per_s=ramp, ramp_factor=factor,
                                  pack=dataclasses.replace(base.pack, n_parallel=n_parallel))
        state0 = rule.ems_init(ems, jnp.full(2, 0.6e6))

        def step(state, P_demand):
            demand = jnp.full(2, P_demand)
            # both GTFs at 75 % Nfc: halfway between the ramp factor's knots 70 and 80 %
            ref = rule.generator_reference(ems, state.P_gen_ref, demand, DT, jnp.full(2, 75.0))
            P = rule.battery_power(ems, state, demand, ref, jnp.ones(2), 80.0)
            new, rec = rule.pack_step(ems, state, P, ref, DT)
            return new, rec.P_bus

        state, P_bus = jax.lax.scan(step, state0, demand)
        return state.pack.SOC[0], P_bus

    f = jax.jit(lambda r, n: soc_end(r, n)[0])
    n_p = float(base.pack.n_parallel)
    # the SOC at the end is smooth in the ramp between the ramps at which the generators
    # catch up with the demand one sample sooner (every 6 kW/s here): compared inside one
    ramp = 0.47e6
    g = jax.grad(f)(ramp, n_p)
    h = 100.0
    fd = (f(ramp + h, n_p) - f(ramp - h, n_p)) / (2 * h)
    assert g > 0.0
    assert g == pytest.approx(float(fd), rel=1e-5)
    # the ramp factor scheduled on Nfc enters as ramp·factor(Nfc), its knots weighted by
    # the linear interpolation: at 75 % half each to the 70 and 80 % knots, none to the others
    g_factor = jax.grad(lambda k: soc_end(ramp, n_p, k)[0])(jnp.ones(len(rule.RAMP_NFC_PCT)))
    knots = np.asarray(rule.RAMP_NFC_PCT)
    weights = np.where(np.isin(knots, (70.0, 80.0)), 0.5, 0.0)
    np.testing.assert_allclose(np.asarray(g_factor), weights * ramp * float(g), rtol=1e-10, atol=1e-300)
    ends = jax.vmap(f, in_axes=(None, 0))(ramp, jnp.array([n_p, 2 * n_p]))
    # twice the cells give the same power from less than half the SOC swing: each carries
    # half the current, so its loss in R0 (i²·R0, several percent at the rating) falls fourfold
    swing = 0.8 - np.asarray(ends)
    assert 0.45 < swing[1] / swing[0] < 0.5, swing


def test_controller_tables_written_before_the_ems_existed_still_load(ctrl, system, tmp_path):
    """A tables file of a version whose ControllerDesign had no `ems` (none written by
    this one) loads as the controller without packs; a field the class does not have is
    still refused."""
    import io

    from turboelectric.control.controller_tables import ControllerTablesError, load_tables, save_tables
    from turboelectric.control.controller_tables import system_fingerprint

    fingerprint = system_fingerprint(system)
    path = save_tables(tmp_path / "now.npz", ctrl, fingerprint, 0.05)

    def rewritten(edit, name):
        with np.load(io.BytesIO(path.read_bytes())) as npz:
            arrays = {k: npz[k] for k in npz.files}
        manifest = json.loads(str(arrays.pop("__manifest__")))
        edit(manifest["tree"]["fields"])
        out = tmp_path / name
        np.savez(out, __manifest__=np.asarray(json.dumps(manifest)), **arrays)
        return out

    older = load_tables(rewritten(lambda f: f.pop("ems"), "older.npz"), fingerprint)
    assert older.ems is None
    np.testing.assert_array_equal(np.asarray(older.fadec_table.values), np.asarray(ctrl.fadec_table.values))
    with pytest.raises(ControllerTablesError, match="has fields"):
        load_tables(rewritten(lambda f: f.update(bogus=None), "newer.npz"), fingerprint)
