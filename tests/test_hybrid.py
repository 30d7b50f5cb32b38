"""A battery on each DC bus (issue 22): the EMS rule in the closed loop (control.ems), the
load-levelling study and its command (studies.hybrid, `turboelectric hybrid`), every run's
energy balance."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.control import design as control_design
from turboelectric.control.closed_loop import DT, RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, simulate_cases
from turboelectric.electrical import dcdc
from turboelectric.electrical.battery import BatteryInputs
from turboelectric.studies.hybrid import REQUIRED_SM_PCT, REQUIRED_T95_S, TAKEOFF_CASES, meets, with_packs
from turboelectric.studies.hybrid_energy import energy_balance
from turboelectric.studies.takeoff import CASES, takeoff_profile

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


@pytest.fixture(scope="module")
def hybrid_json(system, ctrl, tmp_path_factory):
    """`turboelectric hybrid --json` on the session's controller (its design is the
    session's: the command would design the same one anew)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(control_design, "design_controller", lambda system_asked, **options: ctrl)
        folder = tmp_path_factory.mktemp("hybrid")
        out = folder / "report"
        flight = folder / "short.csv"
        flight.write_text(SHORT_FLIGHT)
        r = cli.invoke(app, ["hybrid", "--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "0,100,250",
                             "--mission-profile", str(flight), "--no-faults", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout)


@pytest.fixture(scope="module")
def flown(system, ctrl):
    """Both takeoffs with the 20 kWh / 250 kW packs (the command's program) and without."""
    hybrid = with_packs(system, ctrl, PACK)
    runs = simulate_cases(system, hybrid, [takeoff_profile()] * 2, [CASES[c] for c in TAKEOFF_CASES])
    return hybrid, dict(zip(TAKEOFF_CASES, runs))


def test_the_command_reports_both_takeoffs_the_smallest_pack_and_the_balances(hybrid_json):
    out, s = hybrid_json
    assert (out / "index.html").exists() and (out / "hybrid_takeoff.png").exists()
    assert json.loads((out / "summary.json").read_text())["smallest_pack"] == s["smallest_pack"]
    for name in ("with_battery", "without_battery"):
        t = s["takeoff"][name]
        assert set(t["cases"]) == set(TAKEOFF_CASES)
        # the worst case is the end-of-life one: slower and with less margin than the new
        assert t["t95_s"] == t["cases"]["eol"]["t95_s"] >= t["cases"]["new"]["t95_s"]
        assert t["SM_LPC_min_pct"] == min(c["SM_LPC_min_pct"] for c in t["cases"].values())
        assert 0.5 < t["t95_s"] < 5.0 and 0.0 < t["SM_LPC_min_pct"] < 50.0
    # the packs carry the tail fan's rise: it reaches 95 % sooner than when it follows the GTFs
    w, wo = s["takeoff"]["with_battery"]["cases"], s["takeoff"]["without_battery"]["cases"]
    for c in TAKEOFF_CASES:
        assert w[c]["t95_tailfan_s"] < wo[c]["t95_tailfan_s"] - 0.1
        assert 50.0 < w[c]["pack_P_bus_max_kW"] <= 250.0 * 1.0 + 1e-6
    # the sweep: its first entry is the system without packs, and the smallest pack meets
    # the requirements while every smaller one fails them
    sweep = s["sweep"]
    assert [e["power_kW"] for e in sweep] == [0.0, 100.0, 250.0]
    assert sweep[0]["cases"] == wo
    for e in sweep:
        assert e["meets"] == all(m["t95_s"] < REQUIRED_T95_S and m["SM_LPC_min_pct"] >= REQUIRED_SM_PCT
                                 and m["SM_HPC_min_pct"] >= REQUIRED_SM_PCT for m in e["cases"].values())
    sp = s["smallest_pack"]
    if sp["kW"] is not None:
        first = next(e for e in sweep if e["power_kW"] == sp["kW"])
        assert first["meets"] and not any(e["meets"] for e in sweep if e["power_kW"] < sp["kW"])
    assert sp["without_battery_meets"] == sweep[0]["meets"]
    # energy balance of every run, the published one included (issue 22: 1e-6)
    assert len(s["energy_balance"]) == 2 * 3 + 2
    assert s["energy_balance_rel_err"] < 1e-6
    # PyBaMM's Thevenin model against ours (issue 22: within 0.5 %)
    assert s["pybamm_voltage_max_err_pct"] < 0.5
    assert s["pack"]["n_parallel"] >= 1 and s["pack"]["mass_kg_total"] > 0.0


def test_the_ems_ramps_the_generators_and_its_packs_idle_once_the_takeoff_settles(flown):
    hybrid, runs = flown
    ems = hybrid.ems
    for c, r in runs.items():
        b = r.records["battery"]
        ref, P_bus = np.asarray(b.P_gen_ref), np.asarray(b.P_bus)
        # the generators' share rises no faster than the ramp ...
        assert np.max(np.diff(ref, axis=0)) <= float(ems.ramp_W_per_s) * DT * (1 + 1e-9), c
        # ... and the packs give within the converter's rating at every sample
        V = np.asarray(b.OCV_pack)
        limit = np.asarray(dcdc.limit_bus_power(ems.converter, 1e12, V))
        assert np.all(P_bus <= limit + 1e-6), c
        assert P_bus.max() > 100e3, c
        # settled at takeoff power, the generators carry everything: the packs idle
        t = np.asarray(r.t)
        assert np.all(np.abs(P_bus[t > 8.0]) < 1.0), c
        # what the packs gave is what their SOC lost (Coulomb counting over the run)
        soc = np.asarray(b.SOC)
        I = np.asarray(b.I_pack)
        lost = np.sum(I[:-1], axis=0) * DT / (3600.0 * float(ems.pack.cell.capacity_Ah) * float(ems.pack.n_parallel))
        np.testing.assert_allclose(soc[0] - soc[-1], lost, rtol=1e-9)


def test_the_packs_unload_the_gtfs_while_they_spool_up(flown, system, ctrl):
    """The generators take less from the LP spools during the acceleration than without
    packs, and the same once settled (both runs on the same schedule at full power)."""
    _, runs = flown
    without = simulate_cases(system, ctrl, [takeoff_profile()], [CASES["new"]], flows=True)[0]
    P_with = np.asarray(runs["new"].records["gtf"])[:, :, RECORDED_COLUMN["P_LP_ext"]]
    P_without = np.asarray(without.records["gtf"])[:, :, RECORDED_COLUMN["P_LP_ext"]]
    t = np.asarray(without.t)
    spool = (t > 1.2) & (t < 2.0)
    assert np.all(P_with[spool] < P_without[spool])
    np.testing.assert_allclose(P_with[-1], P_without[-1], rtol=2e-3)
    # the published run's balance closes too, with no pack in it
    assert energy_balance(without, DT)["rel_err"] < 1e-6
    tf = np.asarray(without.records["tailfan"])[:, TAILFAN_RECORDED_COLUMN["P_motors"]]
    assert tf[-1] > 1e6


def test_meets_is_the_requirement():
    ok = {"t95_s": REQUIRED_T95_S - 0.01, "SM_LPC_min_pct": REQUIRED_SM_PCT, "SM_HPC_min_pct": 20.0}
    assert meets(ok)
    assert not meets({**ok, "t95_s": REQUIRED_T95_S})
    assert not meets({**ok, "SM_LPC_min_pct": REQUIRED_SM_PCT - 1e-9})


@pytest.mark.parametrize("args, words", [
    ([], "give the packs' size"),
    (["--battery-kwh", "0", "--battery-kw", "250"], "--battery-kwh 0"),
    (["--battery-kwh", "20", "--battery-kw", "-5"], "--battery-kw -5"),
    (["--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "1,x"], "--sweep-kw"),
    (["--battery-kwh", "20", "--battery-kw", "250", "--sweep-kw", "-1"], "--sweep-kw"),
])
def test_bad_sizes_are_refused_by_name_before_any_design(args, words, tmp_path, monkeypatch):
    def no_design(*a, **k):
        raise AssertionError("designed a controller for a refused input")

    monkeypatch.setattr(control_design, "design_controller", no_design)
    r = cli.invoke(app, ["hybrid", *args, "--out", str(tmp_path / "r")])
    assert r.exit_code != 0
    assert words in r.output
    assert not (tmp_path / "r").exists()


def test_the_mission_discharges_at_takeoff_recharges_at_idle_and_pays_for_the_packs_mass(hybrid_json):
    m = hybrid_json[1]["mission"]
    soc = m["SOC"]
    assert soc["start"] == pytest.approx(0.8)
    # the takeoff draws on the packs, the idle descent and taxi give most of it back
    assert soc["min"] < soc["start"] - 1e-4
    assert soc["end"] - soc["min"] > 0.5 * (soc["start"] - soc["min"])
    assert m["discharged_kWh"] > 0.0 and m["charged_kWh"] > 0.0
    # what the packs gave and took is small beside the fuel: the loop's fuel moves by less
    # than 0.5 %, the packs' mass costs more than that gain
    f = m["fuel_burned_kg"]
    assert abs(f["with_battery"] / f["without_battery"] - 1.0) < 5e-3
    assert m["pack_mass_fuel_kg"] > 0.0
    assert m["net_fuel_effect_kg"] == pytest.approx(f["with_battery"] - f["without_battery"] + m["pack_mass_fuel_kg"])
    for name in ("without_battery", "with_battery"):
        assert m["energy_balance"][name]["rel_err"] < 1e-6


def test_a_pack_on_the_healthy_link_rides_the_fan_through_a_string_opening(system, ctrl):
    """String 1 opens at cruise demand on the detailed model: without packs the healthy
    generator, at its current limit, leaves the fan short of its power (the fault study's
    figure); with a pack on each link the healthy link's pack makes up the difference
    through its droop, the opened string's pack gives nothing (its link has no load), and
    the fan keeps its power."""
    from turboelectric.studies.hybrid_faults import fault_ride_through

    r = fault_ride_through(system, ctrl, PACK.pack(), lambda m: None, kinds=("string-open",),
                           duration_s=2.0)["string-open"]
    wo, w = r["without_battery"], r["with_battery"]
    assert wo["fan_power_kept_pct"] < 95.0
    assert w["fan_power_kept_pct"] > 99.5
    P_open, P_healthy = w["battery_P_end_W"]
    assert abs(P_open) < 1.0 and P_healthy > 50e3
    # what the pack gives is what the fan lacked without it, and the chain's losses on
    # top (motor, inverter, cable: a few percent)
    lacked_W = (1.0 - wo["fan_power_kept_pct"] / 100.0) * wo["fan_power_before_W"]
    assert lacked_W < P_healthy < 1.15 * lacked_W
    assert w["ride_through_s"] > 60.0
    assert w["battery_SOC_end"][1] < 0.8 == w["battery_SOC_end"][0]


def test_jit_vmap_and_grad_through_the_ems_rule():
    """The rule and the packs over a step of the tail fan's demand, without the plant: the
    SOC at the end by the ramp of the generators' share, by jax.grad against a central
    difference, jitted and vmapped over pack sizes. A faster ramp leaves the packs less to
    give, so the SOC ends higher."""
    import dataclasses

    import jax
    import jax.numpy as jnp

    from turboelectric.control import ems as rule
    from turboelectric.electrical.network import StringParams

    base = rule.ems_from_inputs(PACK, StringParams.starc_abl())
    demand = jnp.concatenate([jnp.full(20, 0.6e6), jnp.full(180, 1.2e6)])

    def soc_end(ramp, n_parallel):
        ems = dataclasses.replace(base, ramp_W_per_s=ramp, pack=dataclasses.replace(base.pack, n_parallel=n_parallel))
        state0 = rule.ems_init(ems, jnp.full(2, 0.6e6))

        def step(state, P_demand):
            schedule = jnp.full(2, 1.2e6) * ems.eta_supply
            ref = rule.generator_reference(ems, state.P_gen_ref, schedule, DT)
            P = rule.battery_power(ems, state, jnp.full(2, P_demand), ref, jnp.ones(2), 80.0)
            new, rec = rule.pack_step(ems, state, P, ref, DT)
            return new, rec.P_bus

        state, P_bus = jax.lax.scan(step, state0, demand)
        return state.pack.SOC[0], P_bus

    f = jax.jit(lambda r, n: soc_end(r, n)[0])
    n_p = float(base.pack.n_parallel)
    g = jax.grad(f)(0.5e6, n_p)
    h = 1e3
    fd = (f(0.5e6 + h, n_p) - f(0.5e6 - h, n_p)) / (2 * h)
    assert g > 0.0
    assert g == pytest.approx(float(fd), rel=1e-5)
    ends = jax.vmap(f, in_axes=(None, 0))(0.5e6, jnp.array([n_p, 2 * n_p]))
    # twice the cells give the same power from half the SOC swing
    swing = 0.8 - np.asarray(ends)
    assert swing[1] == pytest.approx(swing[0] / 2, rel=1e-2)
