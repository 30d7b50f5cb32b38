"""One study runner (studies.runner): a study gives the same figures whichever way it is
started, alone from the command line or as a stage of the paper's run, and a folder the
run may not write is refused before any design."""

import json
import math

import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.report.writer import OutputFolderError, jsonable
from turboelectric.control import design as control_design
from turboelectric.studies import runner as study_runner

cli = CliRunner()


def test_a_folder_that_may_not_be_replaced_is_refused_before_the_controller_is_designed(tmp_path, monkeypatch):
    (tmp_path / "mine.txt").write_text("a user's file")

    def no_design(*args, **kwargs):
        raise AssertionError("the controller was designed before the output folder was checked")

    monkeypatch.setattr(control_design, "design_controller", no_design)
    with pytest.raises(OutputFolderError, match="not empty"):
        study_runner.study_setup(tmp_path)
    assert (tmp_path / "mine.txt").read_text() == "a user's file"


def _numbers(tree, path=""):
    """Every number of a JSON tree by its path, wall times and notes left out."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            if k in ("notes", "wall_s") or k.endswith("_wall_s"):
                continue
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield path, float(tree)


@pytest.mark.slow
def test_the_envelope_study_alone_and_in_the_paper_run_agree(tmp_path, monkeypatch, system, ctrl):
    # both ask for the controller of the embedded system with the EGT limit raised as the
    # paper's later studies fly it, whichever way the study is started (issue 19 item 2:
    # the copies had drifted to two answers). What is compared is what each path asks the
    # design for and what it does with the controller: the design itself, the same code
    # either way, is the session's (designed once, with those options).
    from turboelectric.control.controller_tables import system_fingerprint
    from turboelectric.studies.paper import run_paper
    from turboelectric.studies.runner import EGT_RAISE

    asked = []

    def designed(system_asked, **options):
        assert system_fingerprint(system_asked) == system_fingerprint(system)
        asked.append({k: v for k, v in options.items() if k != "progress"})
        return ctrl

    monkeypatch.setattr(control_design, "design_controller", designed)
    r = cli.invoke(app, ["envelope", "--out", str(tmp_path / "alone"), "--json"])
    assert r.exit_code == 0, r.output
    alone = json.loads(r.stdout)
    staged = jsonable(run_paper(tmp_path / "paper", stages=("envelope",)).envelope_response)
    a, b = dict(_numbers(alone)), dict(_numbers(staged))
    assert a.keys() == b.keys()
    assert len(a) > 20
    worst = max(abs(a[k] - b[k]) / max(abs(a[k]), 1e-300) for k in a if not (math.isnan(a[k]) and math.isnan(b[k])))
    assert worst <= 1e-12, worst
    assert alone["count_rise_over_5s"] == staged["count_rise_over_5s"]
    assert asked == [{"egt_raise": EGT_RAISE}] * 2 and EGT_RAISE == 0.05  # the session's ctrl's raise
