"""One naming scheme over every command's outputs (issue 17, item 9; report.names): the
same quantity has the same name and unit in every CSV and JSON. The main report's files are
checked in test_paper.py, beside the other tests of that one long run."""

import json

import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.report.names import json_problems, name_problem

runner = CliRunner()


@pytest.mark.parametrize("bad", ["SM_LPC1_pct", "nominal_SM_LPC_GTF1_pct", "GTF1_N_L", "nfc_pct", "T4_1_K",
                                 "Fn_gtf1_N", "Nc_cmd_tailfan_pct", "tail_fan_Fn_N", "V_r_1", "Wf1_kg_s", "nfc0_pct",
                                 "Nc1_pct", "Wf_1_kg_s", "SM_LPC_min", "GTF1_nominal_Fn_N"])
def test_the_scheme_refuses_the_names_a_user_tripped_over(bad):
    assert name_problem(bad) is not None


@pytest.mark.parametrize("good", ["GTF1_SM_LPC_pct", "nominal_GTF1_SM_HPC_pct", "GTF1_N_L_rpm", "Nfc_pct", "mach",
                                  "tailfan_Nc_cmd_pct", "string1_V_bus_V", "TSFC_kg_per_N_s", "t95_s"])
def test_the_scheme_takes_its_own_examples(good):
    assert name_problem(good) is None


def test_json_numbers_need_a_unit_on_their_key_or_above():
    assert json_problems({"thrust": {"GTF1": 3.0}}) != []
    assert json_problems({"bus_excursion": [1.0, 2.0]}) != []
    assert json_problems({"Fn_N": {"GTF1": 3.0}, "bus_excursion_pct": [1.0, 2.0], "count_points_over": 3}) == []


def test_declared_columns_keep_the_scheme():
    from turboelectric.studies.electrical_faults import CSV_COLUMNS
    from turboelectric.studies.mission import COLUMNS as MISSION_COLUMNS
    from turboelectric.studies.simulate import COLUMNS as SIMULATE_COLUMNS
    from turboelectric.validation.compare import POINTS_CSV_COLUMNS

    names = [*CSV_COLUMNS, *MISSION_COLUMNS, *SIMULATE_COLUMNS, *POINTS_CSV_COLUMNS]
    assert [p for n in names if (p := name_problem(n))] == []


@pytest.mark.parametrize("args", [["design", "--json"],
                                  ["steady", "--alt-ft", "35000", "--mach", "0.78", "--nfc-pct", "90", "--json"],
                                  ["steady", "--system", "starc-abl", "--alt-ft", "35000", "--mach", "0.78",
                                   "--nfc-pct", "90", "--json"]])
def test_the_point_commands_json_keeps_the_scheme(args):
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert json_problems(json.loads(r.stdout)) == []
