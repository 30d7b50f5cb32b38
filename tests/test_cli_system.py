"""The command line for the whole system: steady --system starc-abl and simulate."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app

runner = CliRunner()
BASE = ["steady", "--system", "starc-abl", "--alt-ft", "35000", "--mach", "0.78", "--nfc-pct", "90", "--json"]


@pytest.fixture(scope="module")
def nominal():
    r = runner.invoke(app, BASE)
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_system_json_has_gtfs_tailfan_and_network(nominal):
    assert {"Fn_total_N", "TSFC_kg_per_N_s", "GTF1", "GTF2", "tailfan", "network"} <= nominal.keys()
    for s in ("string1", "string2"):
        st = nominal["network"][s]
        assert {"P_generator_W", "P_motor_W", "P_loss_W", "V_bus_V"} <= st.keys()
        assert abs(st["P_generator_W"] - st["P_motor_W"] - st["P_loss_W"]) < 1e-9 * st["P_generator_W"]
        assert abs(st["V_bus_V"] - 1000.0) < 50.0
    total = nominal["GTF1"]["Fn_N"] + nominal["GTF2"]["Fn_N"] + nominal["tailfan"]["Fn_N"]
    assert abs(total - nominal["Fn_total_N"]) < 1e-6 * total
    fuel = nominal["GTF1"]["Wf_kg_s"] + nominal["GTF2"]["Wf_kg_s"]
    assert abs(nominal["TSFC_kg_per_N_s"] - fuel / total) < 1e-12


def test_string_open_keeps_half_the_tail_fan_power(nominal):
    r = runner.invoke(app, BASE + ["--string-open", "2"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert rec["network"]["string2"]["P_motor_W"] == 0.0
    assert rec["tailfan"]["P_shaft_W"] >= 0.5 * nominal["tailfan"]["P_shaft_W"]


def test_bad_system_request_is_one_line():
    r = runner.invoke(app, BASE + ["--string-open", "3"])
    assert r.exit_code == 2 and r.output.strip().startswith("error: --string-open 3: the strings are 1 and 2")


def _table(path, nominal, step_at=1.0):
    g1, g2, tf = nominal["GTF1"], nominal["GTF2"], nominal["tailfan"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "alt_ft", "mach", "GTF1_Wf_kg_s", "GTF2_Wf_kg_s", "GTF1_VBV", "GTF2_VBV", "GTF1_VAFN",
                    "GTF2_VAFN", "motor1_torque_Nm", "motor2_torque_Nm"])
        for t, k in ((0.0, 1.0), (step_at - 1e-6, 1.0), (step_at, 1.03), (3.0, 1.03)):
            w.writerow([t, 35000, 0.78, g1["Wf_kg_s"] * k, g2["Wf_kg_s"], g1["VBV"], g2["VBV"], g1["VAFN"], g2["VAFN"],
                        tf["motor1_torque_Nm"], tf["motor2_torque_Nm"]])


def test_simulate_writes_the_time_series(tmp_path, nominal):
    table = tmp_path / "inputs.csv"
    _table(table, nominal)
    r = runner.invoke(app, ["simulate", str(table), "--out", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((tmp_path / "run" / "timeseries.csv").open()))
    assert len(rows) == 201
    nl1 = np.array([float(x["GTF1_N_L_rpm"]) for x in rows])
    nl2 = np.array([float(x["GTF2_N_L_rpm"]) for x in rows])
    # before the step the system holds the steady state it started from
    assert abs(nl1[60] / nominal["GTF1"]["N_L_rpm"] - 1.0) < 1e-6
    # GTF1 accelerates on its extra fuel; every value is a number
    assert nl1[-1] > nl1[0] * 1.003
    assert all(np.isfinite(float(v)) for row in rows for v in row.values())
    assert abs(nl2[-1] / nl2[0] - 1.0) < 0.02


def test_simulate_reports_a_bad_table_by_line(tmp_path, nominal):
    table = tmp_path / "inputs.csv"
    _table(table, nominal)
    lines = table.read_text().splitlines()
    lines[2] = lines[2].replace(",0.78,", ",0.7x8,", 1)
    table.write_text("\n".join(lines) + "\n")
    r = runner.invoke(app, ["simulate", str(table), "--out", str(tmp_path / "run")])
    assert r.exit_code == 2
    assert "inputs.csv, line 3, column mach: '0.7x8' is not a number" in r.output
    assert not (tmp_path / "run").exists()
