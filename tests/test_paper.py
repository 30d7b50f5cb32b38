"""The main job end to end (what `make demo` runs), on the session's designed controller:
every stage lands in one report, a real browser loads every figure of it, and the
mission's three cases (flown once, for the report) meet the issue's acceptance. The
tests that read the report live in this one file so that `pytest -n 2 --dist loadfile`
runs the report once."""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from turboelectric.report.writer import jsonable
from turboelectric.studies.paper import STAGES


@pytest.mark.slow
def test_paper_report_is_complete(paper_report):
    out, summary = paper_report
    on_disk = json.loads((out / "summary.json").read_text())  # strict JSON: no NaN, no Infinity
    assert on_disk == jsonable(summary)  # the document is the typed summary, key for key
    assert set(on_disk["stage_wall_s"]) >= set(STAGES)  # "design" only when not handed a designed controller
    for health in ("new", "eol"):
        env = on_disk["steady"]["envelope"][health]
        assert env["converged_count"] == env["points"] == 726
        assert env["max_residual_norm"] < 1e-8
    assert sum(1 for _ in (out / "envelope_new.csv").open()) == 727
    # the Fig. 4 trend in the report's own data: HPC margin falls, LPC margin rises with extraction
    rows = on_disk["steady"]["extraction_sweep"]["rows"]
    assert rows[-1]["SM_HPC_pct"] < rows[0]["SM_HPC_pct"] and rows[-1]["SM_LPC_pct"] > rows[0]["SM_LPC_pct"]
    # every study has its page and its data, and the front page carries each one's figures
    html = (out / "index.html").read_text()
    for sub in ("validation", "controller", "takeoff", "electrical", "envelope", "powersplit", "mission"):
        assert (out / sub / "index.html").is_file() and list((out / sub).glob("*.csv")), sub
        for png in (out / sub).glob("*.png"):
            assert f'alt="{png.stem}"' in html, png
    assert html.count("data:image/png;base64,") == len(list(out.rglob("*.png")))
    # the findings table sets ours beside the paper's for every study
    studies = {r["study"].split(" (")[0] for r in on_disk["findings"]}
    assert studies == {"Table 1", "Table A.1", "controller", "envelope", "takeoff", "electrical", "power split",
                       "mission"}
    assert all(r["paper"] not in (None, "") for r in on_disk["findings"])
    assert not list(out.parent.glob(".*partial*"))  # nothing half-written beside it


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


PROBE = ("<script>window.addEventListener('load', () => document.body.setAttribute('data-figures', "
         "JSON.stringify([...document.images].map(i => [i.alt, i.complete && i.naturalWidth > 0, "
         "i.naturalWidth, i.naturalHeight]))));</script>")


@pytest.mark.slow
def test_every_figure_loads_in_a_browser(paper_report, tmp_path):
    # headless Chromium (Debian's package; .ci/run installs it) decodes every inline figure
    browser = _chromium()
    if browser is None:
        if os.environ.get("TURBOELECTRIC_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed (apt-get install -y chromium)")
        pytest.skip("chromium is not installed; .ci/run installs it")
    out, _ = paper_report
    for page in [out / "index.html", *sorted(out.glob("*/index.html"))]:
        probe = tmp_path / f"{page.parent.name}.html"
        probe.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
        dom = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=20000",
                              "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=180).stdout
        start = dom.index('data-figures="') + len('data-figures="')
        figures = json.loads(dom[start:dom.index('"', start)].replace("&quot;", '"'))
        assert len(figures) == page.read_text().count("<img"), page
        bad = [f for f in figures if not f[1] or f[2] < 100 or f[3] < 100]
        assert not bad, (page, bad)


@pytest.mark.slow
def test_takeoff_beats_the_papers_three_seconds_inside_every_margin(paper_report):
    # the paper: 95 % of rated thrust in under 3 s (the FAA rule gives 5 s); ours is designed
    # to do better on the new engine (2 s) and to keep every stall margin at 10 % and every
    # FADEC maximum within 0.5 % on the way
    _, summary = paper_report
    cases = summary.takeoff.cases
    assert cases["new"].t95_s.GTF1 <= 2.0 and cases["new"].t95_s.GTF2 <= 2.0
    for name, c in cases.items():
        assert all(v < 3.0 for v in c.t95_s.values()), (name, c.t95_s)
        for q in (c.SM_LPC_min_pct, c.SM_HPC_min_pct, c.SM_fan_min_pct):
            assert min(q.values()) >= 10.0, (name, q)
        assert max(v for use in c.limit_use_pct.values() for v in use.values()) <= 100.5, (name, c.limit_use_pct)


def test_envelope_steps_rise_in_time_without_spending_the_hpc_margin(paper_report):
    # the paper: no 10 % PLA step slower than 5 s, few over 3 s, about 5 of 726 with the HPC
    # margin below 10 %; ours holds 0, at most 5 % of the points, and at most 5
    _, summary = paper_report
    env = summary.envelope_response
    assert env.points == 726
    assert env.count_rise_over_5s == 0 and env.count_never_rising == 0
    assert env.count_rise_over_3s <= 36
    assert env.count_SM_HPC_below_10pct <= 5


def test_three_cases_fly_the_mission_within_limits(paper_report):
    out, summary = paper_report
    m = summary.mission
    assert m.range_nmi == pytest.approx(900.0, abs=5.0)
    for c, s in m.cases.items():
        assert s.limit_violations == (), (c, s.limit_violations)
        assert s.EGT_max_K <= s.EGT_limit_K * 1.005, c
    nominal, opt = m.cases["nominal"], m.cases["optimized"]
    # the optimized power split burns less per unit thrust at cruise, taking less power from the GTFs
    assert opt.cruise_TSFC_change_pct < 0.0 and opt.power_extracted_cruise_change_pct < 0.0
    # fuel is the integral of the recorded fuel flows: the 1 s series integrates to the total within 0.5 %
    import csv

    with (out / "mission" / "mission_timeseries.csv").open() as f:
        rows = list(csv.DictReader(f))
    burned = sum(float(r["nominal_Wf_total_kg_s"]) for r in rows)  # 1 s grid
    assert burned == pytest.approx(nominal.fuel_burned_kg, rel=5e-3)


@pytest.mark.slow
def test_deteriorated_case_has_less_hpc_margin_and_more_extraction(paper_report):
    m = paper_report[1].mission.cases
    d = m["deteriorated"]
    assert d.SM_HPC_mean_change_pct < 0.0 and d.power_extracted_mean_change_pct > 0.0
    # both come with the thrust the aircraft needs: the autothrottle holds the cruise thrust
    assert abs(d.cruise_Fn_change_pct) < 0.5 and d.GTF_lever_offset_cruise_deg > 0.0
    assert abs(m["optimized"].cruise_Fn_change_pct) < 0.5


@pytest.mark.slow
def test_lever_trims_hold_the_nominal_thrust(system, ctrl):
    # at cruise a worn propulsion system needs more lever for the nominal's thrust and so takes more
    # power from its GTFs; the split case with 2 deg less tail fan needs more GTF lever
    from turboelectric.control.power_management import gtf_nfc_demand, tailfan_nc_command
    from turboelectric.studies.mission import Waypoints, lever_trims
    from turboelectric.studies.powersplit import ScheduledPoint
    from turboelectric.systems.parameters import END_OF_LIFE, NEW_ENGINE

    alt, mach = 35000 * 0.3048, 0.78
    wp = Waypoints(t_s=np.array([0.0, 10.0, 20.0]), alt_m=np.full(3, alt), mach=np.full(3, mach),
                   pla_deg=np.array([72.0, 72.0, 80.0]), offset_gtf_deg=np.array([0.0, 2.0, 0.0]),
                   offset_tailfan_deg=np.array([0.0, -2.0, 0.0]), phase=("cruise",) * 3)

    def steady(health, pla_gtf, pla_tf):
        nfc = float(gtf_nfc_demand(ctrl.power, pla_gtf, alt, mach))
        nc = float(tailfan_nc_command(ctrl.power, ctrl.schedules, pla_tf, alt, mach))
        return ScheduledPoint(system, ctrl, alt, mach, health)(nfc, nc).outputs

    nominal = steady(NEW_ENGINE, 72.0, 72.0)
    worn = lever_trims(system, ctrl, wp, "autothrottle", END_OF_LIFE)
    d = worn["gtf_deg"][0]
    assert worn["tailfan_deg"][0] == d and 0.05 < d < 3.0
    assert worn["gtf_deg"][2] == 0.0  # the maximum stop is not trimmed
    o = steady(END_OF_LIFE, 72.0 + d, 72.0 + d)
    assert float(o.Fn_total) == pytest.approx(float(nominal.Fn_total), rel=1e-5)
    assert float(o.gtf1.P_LP_ext) > float(nominal.gtf1.P_LP_ext)
    split = lever_trims(system, ctrl, wp, "split", NEW_ENGINE)
    assert split["gtf_deg"][0] == 0.0 and split["tailfan_deg"][1] == -2.0 and split["gtf_deg"][1] > 0.0
    o = steady(NEW_ENGINE, 72.0 + split["gtf_deg"][1], 70.0)
    assert float(o.Fn_total) == pytest.approx(float(nominal.Fn_total), rel=1e-5)


@pytest.mark.slow
def test_detailed_electrical_model_agrees_with_the_power_flow_on_the_takeoff(paper_report):
    # paper §V.B.2: within 3 % in the transient and 1 % in steady state on each quantity.
    # The generator power is allowed 3.5 % in the transient: our acceleration schedule
    # spools the GTFs faster than the paper's engine, so the tail-fan motors sit on their
    # torque limit at a lower speed, where the detailed machines' copper loss (current
    # squared) takes more than Table 2's constant efficiency says; the report's finding
    # keeps the paper's 3 % and says "differs" when it is exceeded.
    el = paper_report[1].electrical_compare
    for d, transient in ((el.generator_power, 3.5), (el.tailfan_required_power, 3.0), (el.motor_power, 3.0)):
        assert d.max_transient_diff_pct < transient, d
        assert abs(d.steady_diff_pct) < 1.0, d
    # the detailed model's own DC link stays regulated through the lever slam
    lo, hi = el.DC_link_range_V
    assert 950.0 < lo and hi < 1050.0
    # the detailed tail-fan shaft runs on the fan's map at its own speed: the map (the tail fan's steady
    # solve) and the power flow's shaft balance agree once the shaft is steady, and the detailed drive
    # makes the transient's speed against that map
    assert abs(el.fan_map_vs_powerflow_torque.steady_diff_pct) < 0.01
    assert el.tailfan_speed.max_transient_diff_pct < 0.1 and abs(el.tailfan_speed.steady_diff_pct) < 1e-3


@pytest.mark.slow
def test_generator_trip_at_cruise_leaves_the_fan_over_half_its_power(system, ctrl):
    from turboelectric.studies.electrical_faults import run_fault

    r = run_fault(system, ctrl, "generator-trip", 0.3, duration_s=3.0)
    s = r.summary
    assert s.fan_power_kept_pct >= 50.0
    lo, hi = s.healthy_bus_excursion_pct
    assert -10.0 <= lo and hi <= 10.0
    # the healthy string carries the fan, and power balances there: the generator gives what its motor
    # takes plus the chain's losses, nothing from nowhere
    assert s.healthy_string_share_pct > 95.0
    rec, t = r.records, r.t
    late = t > t[-1] - 0.2
    assert np.all(rec["P_gen_shaft"][late, 1] > rec["P_motor_shaft"][late, 1])
    assert all(np.all(np.isfinite(v)) for v in rec.values())
    # a limited DC short, cleared by opening the string: the faulted link discharges to nothing
    # (below the float range within 3 s) and everything stays finite; the healthy side as above
    short = run_fault(system, ctrl, "dc-short-limited", 0.3, duration_s=3.0).summary
    assert short.fan_power_kept_pct >= 50.0 and short.healthy_bus_excursion_pct[0] >= -10.0


def test_every_column_and_key_of_the_main_report_keeps_the_naming_scheme(paper_report):
    """Issue 17 item 9 over every study's CSV and JSON (report.names)."""
    from turboelectric.report.names import json_problems, name_problem
    from turboelectric.studies.tables import read_table

    folder, _ = paper_report
    problems = []
    for path in sorted(folder.rglob("*.csv")):
        problems += [f"{path.relative_to(folder)}: {p}" for c in read_table(path).columns if (p := name_problem(c))]
    for path in sorted(folder.rglob("*.json")):
        problems += [f"{path.relative_to(folder)}: {p}" for p in json_problems(json.loads(path.read_text()))]
    assert problems == []


def test_controller_page_meets_the_papers_margins_and_saves_the_controller_the_studies_fly(paper_report, system,
                                                                                          ctrl):
    """Issue 24: the designed controller's margins at every PWLM node (python-control), and
    its file: read the way --controller reads it, it is the designed controller, leaf for
    leaf; refused for another system."""
    import jax
    import numpy as np

    from turboelectric.cli import controller_of
    from turboelectric.control.controller_tables import ControllerTablesError, load_tables
    from turboelectric.control.tuning import read_controller_file

    out, summary = paper_report
    c = summary.controller
    assert c.points == 726
    assert c.GM_dB_min >= 6.0 and c.PM_deg_min >= 60.0 and c.count_GM_below_6dB == 0
    wc = c.crossover_rad_s
    assert 0.0 < wc.min <= wc.median <= wc.max < 100.0
    assert c.limits["GTF_EGT_max_K"] == pytest.approx(float(np.asarray(ctrl.gtf_limits.EGT_max)[0]))
    spec = read_controller_file(out / "controller" / "controller.toml")
    assert spec.tables == (out / "controller" / "controller.npz").resolve()
    loaded = controller_of(system, spec)
    assert jax.tree_util.tree_structure(loaded) == jax.tree_util.tree_structure(ctrl)
    for a, b in zip(jax.tree_util.tree_leaves(loaded), jax.tree_util.tree_leaves(ctrl), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert isinstance(a, jax.Array) == isinstance(b, jax.Array)  # traced indexing needs jax tables
    with pytest.raises(ControllerTablesError, match="redesign with"):
        load_tables(spec.tables, "sha256:another-system")
    # the findings table sets the margins and Table 1 beside the paper's
    rows = {r["study"]: r for r in summary.findings}
    assert rows["controller (§IV.B)"]["verdict"] == "agrees"
    assert summary.validation.new.fresh and summary.validation.eol.fresh
    assert rows["Table 1 (new)"]["verdict"] == "agrees"


def test_controller_command_prints_the_margins_and_the_file_takeoff_accepts(ctrl, monkeypatch, tmp_path):
    # the command's own path (options, JSON keys, the file) on the session's controller: the
    # design itself is what the report's controller page checks
    from typer.testing import CliRunner

    import turboelectric.control.design as design
    from turboelectric.cli import app

    monkeypatch.setattr(design, "design_controller", lambda system, **kw: ctrl)
    result = CliRunner().invoke(app, ["controller", "--out", str(tmp_path / "c"), "--json"])
    assert result.exit_code == 0, result.output
    s = json.loads(result.stdout[result.stdout.index("{"):])
    assert s["points"] == 726 and s["GM_dB_min"] >= 6.0 and s["PM_deg_min"] >= 60.0
    assert set(s["crossover_rad_s"]) == {"min", "median", "max"} and "GTF_EGT_max_K" in s["limits"]
    bad = CliRunner().invoke(app, ["takeoff", "--controller", str(tmp_path / "c" / "missing.toml"), "--out",
                                   str(tmp_path / "t")])
    assert bad.exit_code != 0 and "cannot be read" in bad.output
    # a damaged tables file, or a file whose tables were designed on another EGT raise, is one
    # error line before any work
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(tmp_path / "c", broken)
    raw = bytearray((broken / "controller.npz").read_bytes())
    (broken / "controller.npz").write_bytes(bytes(raw[: len(raw) // 2]))
    other = tmp_path / "other"
    shutil.copytree(tmp_path / "c", other)
    toml = other / "controller.toml"
    toml.write_text(toml.read_text().replace("egt_raise = 0.05", "egt_raise = 0.1"))
    for folder, message in ((broken, "not a tables file written by turboelectric"),
                            (other, "design.egt_raise = 0.1, but its tables")):
        r = CliRunner().invoke(app, ["takeoff", "--controller", str(folder / "controller.toml"), "--out",
                                     str(tmp_path / "t")])
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert r.exit_code == 2 and len(lines) == 1 and message in lines[0], r.output
