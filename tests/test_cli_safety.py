"""What a user trips over first (issue 17, items 1-8): the output folder never destroys what
turboelectric did not write, a bad input is named as the user gave it, a stopped run leaves
nothing behind, and the shell says what it is doing."""

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.notes import ModelNote
from turboelectric.report.progress import StageLog, collect_notes
from turboelectric.report.writer import MANIFEST, OutputFolderError, atomic_folder, check_output

runner = CliRunner()


def _one_error_line(r, needle: str) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2, r.output
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    assert needle in lines[0], lines[0]
    return lines[0]


# -- 1. data safety ---------------------------------------------------------------------

def _write(target, name="index.html", text="ours", force=False):
    with atomic_folder(target, force=force) as f:
        (f / name).write_text(text)
        (f / "sub").mkdir()
        (f / "sub" / "data.csv").write_text("a,b\n")


def test_a_new_or_empty_folder_is_written_with_its_manifest(tmp_path):
    _write(tmp_path / "new")
    import hashlib

    listed = json.loads((tmp_path / "new" / MANIFEST).read_text())["files"]
    assert [f["path"] for f in listed] == ["index.html", "sub/data.csv"]
    assert listed[0]["sha256"] == hashlib.sha256(b"ours").hexdigest() and listed[0]["size_bytes"] == 4
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty")
    assert (tmp_path / "empty" / "index.html").read_text() == "ours"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "new"]  # nothing hidden left beside


def test_a_users_folder_is_never_replaced(tmp_path):
    user = tmp_path / "work"
    user.mkdir()
    (user / "inputs.csv").write_text("t_s\n0\n")
    with pytest.raises(OutputFolderError, match="is not empty; pass --force to replace a previous turboelectric"):
        _write(user)
    with pytest.raises(OutputFolderError, match="not written by turboelectric"):
        _write(user, force=True)
    assert (user / "inputs.csv").read_text() == "t_s\n0\n" and sorted(os.listdir(user)) == ["inputs.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]


def test_force_replaces_only_a_previous_output_holding_nothing_else(tmp_path):
    out = tmp_path / "report"
    _write(out, text="first")
    with pytest.raises(OutputFolderError, match="is not empty"):
        _write(out, text="second")
    _write(out, text="second", force=True)
    assert (out / "index.html").read_text() == "second"
    (out / "sub" / "my_notes.txt").write_text("mine")  # a user's file inside a previous output
    with pytest.raises(OutputFolderError, match="holds sub/my_notes.txt, which turboelectric did not write"):
        _write(out, text="third", force=True)
    assert (out / "sub" / "my_notes.txt").read_text() == "mine" and (out / "index.html").read_text() == "second"


def test_force_refuses_an_edited_file_or_a_users_folder_inside_a_previous_output(tmp_path):
    out = tmp_path / "report"
    _write(out, text="first")
    (out / "index.html").write_text("my annotations")  # same name, the user's content
    with pytest.raises(OutputFolderError, match="index.html has changed since turboelectric wrote it"):
        _write(out, text="second", force=True)
    assert (out / "index.html").read_text() == "my annotations"
    _write(tmp_path / "again", text="first")
    (tmp_path / "again" / "my_plots").mkdir()
    with pytest.raises(OutputFolderError, match="holds the folder my_plots"):
        _write(tmp_path / "again", text="second", force=True)


def test_finished_results_are_kept_when_the_target_cannot_take_them(tmp_path):
    out = tmp_path / "report"
    with pytest.raises(OutputFolderError, match="they are kept in") as err:
        with atomic_folder(out) as f:
            (f / "index.html").write_text("hours of work")
            out.mkdir()
            (out / "mine.txt").write_text("the user's")  # the target filled up during the run
    kept = Path(str(err.value).rsplit("kept in ", 1)[1])
    assert (kept / "index.html").read_text() == "hours of work" and not kept.name.startswith(".")
    assert sorted(os.listdir(out)) == ["mine.txt"]


def test_a_symbolic_link_is_refused(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(OutputFolderError, match="is a symbolic link"):
        check_output(tmp_path / "link")


def test_a_file_is_refused_not_turned_into_a_folder(tmp_path):
    f = tmp_path / "existing.txt"
    f.write_text("keep")
    for force in (False, True):
        with pytest.raises(OutputFolderError, match="is a file, not a folder"):
            check_output(f, force=force)
    with pytest.raises(OutputFolderError, match="cannot be created: .* is a file"):
        check_output(f / "below")
    assert f.read_text() == "keep"


def test_out_dot_refuses_before_computing_and_keeps_the_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("inputs.csv").write_text("t_s,GTF1_Wf_kg_s,GTF2_Wf_kg_s,motor1_torque_Nm,motor2_torque_Nm\n0,0.3,0.3,100,100\n1,0.3,0.3,100,100\n")
    t0 = time.perf_counter()
    r = runner.invoke(app, ["simulate", "inputs.csv", "--out", "."])
    _one_error_line(r, "--out . is not empty; pass --force to replace a previous turboelectric output")
    r = runner.invoke(app, ["takeoff", "--out", "inputs.csv"])
    _one_error_line(r, "--out inputs.csv is a file, not a folder")
    r = runner.invoke(app, ["takeoff", "--out", ".", "--force"])
    _one_error_line(r, "not written by turboelectric")
    assert time.perf_counter() - t0 < 10.0  # refused before any solve or design
    assert sorted(os.listdir(".")) == ["inputs.csv"] and Path("inputs.csv").read_text().startswith("t_s,")


# -- 2. an unwritable --out is found before the run -------------------------------------

@pytest.mark.parametrize("command", [["takeoff"], ["paper"], ["envelope"], ["mission"], ["powersplit"],
                                     ["electrical-compare"], ["fault", "--kind", "string-open"],
                                     ["validate", "--against", "pycycle", "--points", "1"]])
def test_unwritable_out_is_one_error_line_before_the_run(command):
    t0 = time.perf_counter()
    r = runner.invoke(app, [*command, "--out", "/proc/turboelectric-nowhere/out"])
    _one_error_line(r, "--out /proc/turboelectric-nowhere/out cannot be written")
    assert time.perf_counter() - t0 < 10.0


# -- 3. a stopped run leaves nothing ----------------------------------------------------

_SLOW_STUDY = textwrap.dedent("""
    import sys, time
    import turboelectric.studies.takeoff as takeoff
    from turboelectric.report.writer import atomic_folder

    def run_takeoff(out, cases, *, progress, force=False, **kw):
        progress("writing slowly")
        with atomic_folder(out, force=force) as tmp:
            (tmp / "half.csv").write_text("1,2\\n")
            print("inside", flush=True)
            time.sleep(120)
        return {{}}

    takeoff.run_takeoff = run_takeoff
    sys.argv = ["turboelectric", "takeoff", "--out", {out!r}]
    from turboelectric.cli import main
    main()
""")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_removes_the_half_written_folder(tmp_path, sig, code):
    out = tmp_path / "out"
    env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": ""}
    p = subprocess.Popen([sys.executable, "-c", _SLOW_STUDY.format(out=str(out))], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "inside"
    assert [q.name for q in tmp_path.iterdir()][0].startswith(".out.partial-")
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("[")]
    assert lines == [f"error: stopped by {signal.Signals(sig).name}; nothing half-written is left (an unfinished "
                     "output folder was removed)"]
    assert list(tmp_path.iterdir()) == []


_SIGNAL_IN_A_GC_CALLBACK = textwrap.dedent("""
    import gc, os, signal, sys, time
    from turboelectric.studies import takeoff

    def run_takeoff(out, cases, *, egt_raise, force, progress):
        from turboelectric.report.writer import atomic_folder
        with atomic_folder(out, force=force) as tmp:
            (tmp / "half.csv").write_text("1,2\\n")
            sent = []

            def collector_callback(phase, info):
                # the signal arrives while Python runs this callback, where an exception
                # cannot propagate: JAX's own gc callback is where this happened for real
                if not sent:
                    sent.append(True)
                    os.kill(os.getpid(), signal.SIGTERM)
                    for _ in range(1000):
                        pass

            gc.callbacks.append(collector_callback)
            deadline = time.time() + 60
            # a collection now and then, as a run has them (back to back, the main thread
            # would run almost no Python outside the callbacks, and each redelivery would
            # most likely land in one again: a busy machine then took tens of seconds)
            while time.time() < deadline:
                gc.collect()
                time.sleep(0.1)
        return {{}}

    takeoff.run_takeoff = run_takeoff
    sys.argv = ["turboelectric", "takeoff", "--out", {out!r}]
    from turboelectric.cli import main
    main()
""")


def test_a_signal_that_lands_in_a_gc_callback_still_stops_the_run(tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "TURBOELECTRIC_JAX_CACHE": ""}
    t0 = time.time()
    p = subprocess.run([sys.executable, "-c", _SIGNAL_IN_A_GC_CALLBACK.format(out=str(out))], capture_output=True,
                       text=True, env=env, timeout=120)
    assert p.returncode == 143, p.stderr
    assert time.time() - t0 < 50  # stopped, not run to the end of its minute
    assert "Exception ignored" not in p.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_sigterm_stops_the_real_paper_run_cleanly(tmp_path):
    """`timeout` on the main job: the real run, its real stages and compiles."""
    out = tmp_path / "paper"
    exe = Path(sys.executable).with_name("turboelectric")
    p = subprocess.Popen([str(exe), "paper", "--out", str(out)], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True, cwd=tmp_path)
    deadline = time.time() + 300
    while not any(q.name.startswith(".paper.partial-") for q in tmp_path.iterdir()):
        assert time.time() < deadline and p.poll() is None
        time.sleep(0.2)
    time.sleep(2.0)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("error: stopped by SIGTERM")
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# -- 4. steady says when a solved point is not one an engine can run at -----------------

def test_steady_outside_the_envelope_is_solved_but_never_silently():
    r = runner.invoke(app, ["steady", "--alt-ft", "60000", "--mach", "0.78", "--nfc-pct", "90", "--json"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    w = rec["warnings"]
    assert any("outside the 726-point envelope" in x and "60,000 ft" in x for x in w)
    # each warning agrees with the solved numbers it is about
    assert (rec["SM_LPC_pct"] < 0) == any("LPC stall margin" in x and "below zero" in x for x in w)
    assert (rec["T4_K"] > 3400 * 5 / 9) == any("T4" in x for x in w)
    assert any("LPC" in x for x in w) and any("T4" in x for x in w)
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("warning: ")] == [f"warning: {x}" for x in w]


def test_steady_inside_the_envelope_has_no_warnings():
    r = runner.invoke(app, ["steady", "--alt-ft", "35000", "--mach", "0.78", "--nfc-pct", "90", "--json"])
    rec = json.loads(r.stdout)
    assert rec["warnings"] == [] and rec["SM_LPC_pct"] > 10 and rec["SM_HPC_pct"] > 10
    assert "warning:" not in r.stderr


def test_system_steady_warns_per_engine():
    r = runner.invoke(app, ["steady", "--system", "starc-abl", "--alt-ft", "60000", "--mach", "0.78",
                            "--nfc-pct", "90", "--json"])
    assert r.exit_code == 0, r.output
    w = json.loads(r.stdout)["warnings"]
    assert any(x.startswith("GTF1 LPC") for x in w) and any(x.startswith("GTF2 LPC") for x in w)


# -- 5, 6. options that do not apply, and messages in the user's terms ------------------

@pytest.mark.parametrize("args, needle", [
    (["--string-open", "1"], "--string-open applies only to --system starc-abl"),
    (["--tailfan-power-w", "1e6"], "--tailfan-power-w applies only to --system starc-abl"),
    (["--health2", "eol", "--tailfan-nc-pct", "80"], "--health2, --tailfan-nc-pct apply only to --system starc-abl"),
    (["--system", "starc-abl", "--vbv", "0.1"], "--vbv applies only to --system gtf"),
    (["--system", "starc-abl", "--lp-extraction-w", "1e6"], "--lp-extraction-w applies only to --system gtf"),
])
def test_options_for_the_other_system_are_refused(args, needle):
    _one_error_line(runner.invoke(app, ["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90", *args]), needle)


@pytest.mark.parametrize("args, needle", [
    (["steady", "--alt-ft", "80000", "--mach", "0.5", "--nfc-pct", "90", "--system", "starc-abl"],
     "--alt-ft 80000 ft is above the atmosphere model's 65,617 ft ceiling"),
    (["steady", "--alt-ft", "-500", "--mach", "0", "--nfc-pct", "90"], "--alt-ft -500 ft is below"),
    (["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "nan"], "--nfc-pct nan is not a finite number"),
    (["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90", "--vbv", "inf"], "--vbv inf is not a finite"),
    (["steady", "--system", "starc-abl", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90",
      "--tailfan-power-w", "-5"], "--tailfan-power-w -5 W must be >= 0"),
    (["steady", "--system", "starc-abl", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90",
      "--tailfan-power-w", "1e7"], "--tailfan-power-w 1e+07 W is outside 0..2.6e+06 W"),
    (["steady", "--system", "starc-abl", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90",
      "--tailfan-power-w", "1e6", "--tailfan-nc-pct", "80"], "give at most one of --tailfan-power-w and --tailfan-nc"),
    (["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90", "--dt-isa", "60"], "--dt-isa 60 K is outside"),
    (["validate", "--against", "pycycle", "--points", "800"], "--points 800 is outside 1..726"),
    (["validate", "--against", "pycycle", "--tailfan-speeds", "-1"], "--tailfan-speeds -1 must be >= 0"),
    (["fault", "--kind", "string-open", "--at", "0"], "the response is measured against the settled cruise"),
    (["takeoff", "--egt-raise", "nan"], "--egt-raise nan is not a finite number"),
])
def test_messages_name_the_option_as_given(args, needle):
    _one_error_line(runner.invoke(app, args), needle)


def _simulate_table(path, lines):
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


GOOD_TABLE = ["t_s,alt_ft,mach,GTF1_Wf_kg_s,GTF2_Wf_kg_s,motor1_torque_Nm,motor2_torque_Nm",
              "0,35000,0.78,0.3,0.3,900,900", "2,35000,0.78,0.31,0.3,900,900"]


@pytest.mark.parametrize("edit, needle", [
    (lambda t: [t[0], t[1], t[2].replace("0.31", "-0.2")], "inputs.csv, line 3, column GTF1_Wf_kg_s: -0.2 kg/s must be > 0"),
    (lambda t: [t[0], t[1].replace("35000", "90000"), t[2]], "line 2, column alt_ft: 90000 ft is outside 0..65,616.8 ft"),
    (lambda t: [t[0], t[1], t[2].replace("0.78", "1.3")], "line 3, column mach: 1.3 is outside 0..1"),
    (lambda t: [t[0], t[1], "0,35000,0.78,0.3,0.3,900,900"], "line 3, column t_s: 0 s does not increase"),
    (lambda t: [t[0] + ",GTF1_VBV", t[1] + ",0.1", t[2] + ",0.9"], "line 3, column GTF1_VBV: 0.9 is outside 0..0.4"),
    (lambda t: [t[0], t[1], t[2].replace(",900,900", ",1e7,900")],
     "line 3, column motor1_torque_Nm: 1e7 N·m is outside"),
])
def test_simulate_names_the_files_line_and_value(tmp_path, edit, needle):
    table = _simulate_table(tmp_path / "inputs.csv", edit(GOOD_TABLE))
    _one_error_line(runner.invoke(app, ["simulate", str(table), "--out", str(tmp_path / "run")]), needle)
    assert not (tmp_path / "run").exists()


def test_a_quote_or_a_trailing_comma_is_named_by_its_line(tmp_path):
    from turboelectric.studies.tables import TableError, read_table

    p = tmp_path / "q.csv"
    p.write_text('t_s,x\n0,"12\n1,34\n2,5\n')
    with pytest.raises(TableError, match="line 2: "):
        read_table(p)
    p.write_text("t_s,x,\n0,1,\n")
    with pytest.raises(TableError, match="line 1: column 3 of the header has no name"):
        read_table(p)


def test_csv_readers_accept_a_bom_and_spaces_after_commas(tmp_path):
    from turboelectric.studies.mission import PROFILE_FILE, read_waypoints
    from turboelectric.studies.simulate import read_inputs

    plain = _simulate_table(tmp_path / "plain.csv", GOOD_TABLE)
    spaced = tmp_path / "spaced.csv"
    spaced.write_text("\n".join(", ".join(ln.split(",")) for ln in GOOD_TABLE) + "\n", encoding="utf-8-sig")
    assert spaced.read_bytes().startswith(b"\xef\xbb\xbf")
    a, b = read_inputs(plain), read_inputs(spaced)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

    text = PROFILE_FILE.read_text()
    bom = tmp_path / "profile.csv"
    bom.write_text("\n".join(", ".join(ln.split(",")) if not ln.startswith("#") else ln
                             for ln in text.splitlines()), encoding="utf-8-sig")
    w0, w1 = read_waypoints(PROFILE_FILE), read_waypoints(bom)
    assert np.array_equal(w0.t_s, w1.t_s) and np.array_equal(w0.alt_m, w1.alt_m) and w0.phase == w1.phase


# -- 7. help shows every unit and describes every option --------------------------------

COMMANDS = ["design", "steady", "simulate", "takeoff", "envelope", "powersplit", "mission", "electrical-compare",
            "fault", "validate", "paper"]


def test_help_shows_units_and_describes_every_option():
    import typer.main

    def is_option(param):  # typer ships its own click: ask the parameter, not the class
        return getattr(param, "param_type_name", "") == "option"

    group = typer.main.get_command(app)
    for name in COMMANDS:
        command = group.commands[name]
        for param in command.params:
            if is_option(param):
                assert param.help and param.help.strip(), f"{name} {param.opts} has no help"
        shown = runner.invoke(app, [name, "--help"]).stdout
        for param in command.params:
            for unit in ("[ft]", "[kg/s]", "[s]", "[W]", "[K]", "[-]", "[%"):
                if is_option(param) and unit in (param.help or ""):
                    assert unit in " ".join(shown.split()), f"{name} --help drops {unit}"
    steady = " ".join(runner.invoke(app, ["steady", "--help"]).stdout.split())
    assert "Pressure altitude [ft]" in steady and "Fuel flow [kg/s]" in steady and "eol: end of life" in steady
    sim = " ".join(runner.invoke(app, ["simulate", "--help"]).stdout.split())
    from turboelectric.studies.simulate import COLUMNS

    assert all(c in sim for c in COLUMNS) and "GTF1_Wf_kg_s: GTF1 fuel flow [kg/s]" in sim


def test_version():
    from turboelectric import __version__

    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.stdout.strip() == f"turboelectric {__version__}"


# -- 8. progress where a person waits, notes instead of warnings -------------------------

def test_stage_log_prints_a_line_per_stage_off_a_terminal():
    stream = io.StringIO()
    with StageLog("turboelectric x", stream=stream) as log:
        log("first")
        log("first")
        time.sleep(0.05)
        log("second")
    lines = stream.getvalue().splitlines()
    assert [ln.split("] ", 1)[1] for ln in lines] == ["turboelectric x: first", "turboelectric x: second",
                                                     "turboelectric x: done"]
    seconds = [float(ln[1:].split(" s]")[0]) for ln in lines]
    assert seconds == sorted(seconds) and seconds[1] >= 0.05


def test_stage_log_holds_back_only_what_ends_quickly():
    stream = io.StringIO()
    with StageLog("turboelectric x", stream=stream, delay=0.1) as log:
        log("slow stage")
        time.sleep(0.3)
        assert "turboelectric x: slow stage" in stream.getvalue()  # printed while it still runs
    quick = io.StringIO()
    with pytest.raises(ValueError), StageLog("turboelectric x", stream=quick, delay=5.0) as log:
        log("checking")
        raise ValueError("bad input")
    assert quick.getvalue() == ""  # a quick failure leaves its one error line alone


def test_a_study_reports_its_stages_on_a_non_terminal_stderr(monkeypatch, tmp_path):
    import turboelectric.studies.envelope_response as envelope_response

    def slow(out, *, progress, force=False, nonlinear=True):
        progress("10 % PLA steps")
        time.sleep(2.5)
        return SimpleNamespace(rise_time_s=SimpleNamespace(median=1.0, p95=2.0, max=3.0), count_rise_over_3s=0,
                               count_rise_over_5s=0, count_SM_HPC_below_10pct=0)

    monkeypatch.setattr(envelope_response, "run_envelope_study", slow)
    r = runner.invoke(app, ["envelope", "--out", str(tmp_path / "never-written")])
    assert r.exit_code == 0, r.output
    lines = r.stderr.splitlines()
    assert lines[0].endswith("] turboelectric envelope: 10 % PLA steps") and lines[0].startswith("[    0.0 s]")
    assert lines[1].endswith("] turboelectric envelope: done") and float(lines[1][1:].split(" s]")[0]) >= 2.5


def test_a_models_warning_is_a_note_line_and_json_not_a_source_path(monkeypatch, tmp_path):
    import turboelectric.studies.powersplit as powersplit

    def fake(out, *, progress, force=False):
        progress("sweeping")
        warnings.warn("the schedule cannot hold its floor at 3 points", ModelNote, stacklevel=1)
        return {"cases": {}}

    monkeypatch.setattr(powersplit, "run_powersplit", fake)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a note printed as a Python warning would fail here
        r = runner.invoke(app, ["powersplit", "--json", "--out", str(tmp_path / "never-written")])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["notes"] == ["the schedule cannot hold its floor at 3 points"]
    assert "note: the schedule cannot hold its floor at 3 points" in r.stderr
    assert ".py" not in r.stderr and "Warning" not in r.stderr


def test_collect_notes_keeps_model_notes_once_in_order_and_lets_other_warnings_pass():
    with warnings.catch_warnings(record=True) as others:
        warnings.simplefilter("always")
        with collect_notes() as notes:
            for text in ("b", "a", "b"):
                warnings.warn(text, ModelNote, stacklevel=1)
            warnings.warn("a library's own", UserWarning, stacklevel=1)
    assert notes.lines() == ["b", "a"]
    assert [str(w.message) for w in others] == ["a library's own"]
