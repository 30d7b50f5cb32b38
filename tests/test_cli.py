"""The command line: JSON keys, error messages and exit codes, and the atomic report."""

import json

import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.report.writer import atomic_folder

runner = CliRunner()

DESIGN_KEYS = {"Fn_N", "TSFC_kg_per_N_s", "W_kg_s", "BPR", "OPR", "T4_K", "N_fan_rpm", "N_L_rpm", "N_H_rpm",
               "LP_extraction_W"}
STEADY_KEYS = DESIGN_KEYS | {"Wf_kg_s", "SM_fan_pct", "SM_LPC_pct", "SM_HPC_pct", "EGT_K", "Ps3_Pa", "stations"}


def test_design_json_reproduces_the_design_inputs():
    r = runner.invoke(app, ["design", "--json"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert DESIGN_KEYS <= rec.keys()
    assert abs(rec["T4_K"] - 3150 * 5 / 9) < 1e-6
    assert abs(rec["N_fan_rpm"] - 2184.5) < 1e-6 and abs(rec["N_H_rpm"] - 20871.0) < 1e-5
    # the generator shaft power the tail fan needs at its 3,500 hp design, through Table 2
    assert abs(rec["LP_extraction_W"] - 0.5 * 3500 * 745.69987158 / (0.96 * 0.98 * 0.996 * 0.98 * 0.96)) < 1e-3


def test_steady_json_has_every_key_and_the_station_table():
    r = runner.invoke(app, ["steady", "--alt-ft", "35000", "--mach", "0.78", "--nfc-pct", "90", "--json"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert STEADY_KEYS <= rec.keys()
    assert abs(rec["Nfc_pct"] - 90.0) < 1e-7
    for name in ("2", "21", "13", "25", "3", "4", "41", "45", "5", "7", "17"):
        assert {"W_kg_s", "Pt_Pa", "Tt_K"} <= rec["stations"][name].keys()
    # the burner raises total temperature and the turbines lower it
    st = rec["stations"]
    assert st["4"]["Tt_K"] > st["3"]["Tt_K"] > st["25"]["Tt_K"] and st["5"]["Tt_K"] < st["45"]["Tt_K"]


def test_steady_with_health_and_extraction_override():
    base = ["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "95", "--lp-extraction-w", "1.0e6", "--json"]
    new = json.loads(runner.invoke(app, base).stdout)
    eol = json.loads(runner.invoke(app, base + ["--health", "eol"]).stdout)
    assert abs(new["LP_extraction_W"] - 1.0e6) < 1e-3
    # a deteriorated engine burns more fuel and runs hotter for the same fan speed
    assert eol["Wf_kg_s"] > new["Wf_kg_s"] and eol["T4_K"] > new["T4_K"]


@pytest.mark.parametrize("args, message", [
    (["--alt-ft", "70000", "--mach", "0.8", "--nfc-pct", "90"],
     "--alt-ft 70000 ft is above the atmosphere model's 65,617 ft ceiling"),
    (["--alt-ft", "0", "--mach", "-0.2", "--nfc-pct", "90"], "--mach -0.2 must be >= 0"),
    (["--alt-ft", "0", "--mach", "0", "--wf-kg-s", "-0.5"], "fuel flow Wf = -0.5 kg/s must be > 0"),
    (["--alt-ft", "0", "--mach", "0", "--nfc-pct", "130"], "corrected fan speed target = 130 %"),
    (["--alt-ft", "0", "--mach", "0"], "give exactly one of"),
    (["--alt-ft", "0", "--mach", "0", "--nfc-pct", "90", "--vafn", "3"], "VAFN area ratio = 3"),
])
def test_bad_arguments_exit_nonzero_with_one_line(args, message):
    r = runner.invoke(app, ["steady", *args])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], r.output


def test_non_converging_point_is_reported_not_returned():
    # a fuel flow far below what holds the engine at sea level has no steady state
    r = runner.invoke(app, ["steady", "--alt-ft", "0", "--mach", "0", "--wf-kg-s", "0.002", "--json"])
    assert r.exit_code == 2
    assert "did not converge" in r.output and "residual norm" in r.output


def test_failed_report_leaves_the_previous_one(tmp_path):
    target = tmp_path / "report"
    with atomic_folder(target) as f:
        (f / "index.html").write_text("first")
    with pytest.raises(RuntimeError):
        with atomic_folder(target, force=True) as f:
            (f / "index.html").write_text("half")
            raise RuntimeError("a study failed")
    assert (target / "index.html").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
    assert sorted(p.name for p in target.iterdir()) == [".turboelectric-output.json", "index.html"]


@pytest.mark.parametrize("args, message", [
    (["paper", "--validate-live", "800"], "--validate-live 800 is outside 0..726"),
    (["controller", "--egt-raise", "0.5"], "--egt-raise 0.5 is outside 0..0.2"),
])
def test_report_and_controller_options_are_checked_before_any_work(args, message, tmp_path):
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and message in r.output, r.output
    assert not (tmp_path / "out").exists()


def test_paper_refuses_a_controller_designed_on_another_egt_raise(tmp_path):
    # the report's takeoff findings undo the paper's 5 % raise: a file on another raise would
    # make them say something else, so it is refused before any work
    from turboelectric.control.tuning import Tuning, write_controller_file

    path = tmp_path / "c.toml"
    write_controller_file(path, Tuning(), egt_raise=0.1)
    r = runner.invoke(app, ["paper", "--controller", str(path), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and "design.egt_raise = 0.1" in r.output, r.output
    assert not (tmp_path / "out").exists()
