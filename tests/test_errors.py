"""One exception base (turboelectric.errors): every exception class of the package is a
TurboelectricError, real bad inputs raise the subclass that says what went wrong, and the
command line turns exactly those into its one `error:` line while a bug keeps its
traceback."""

import ast
import importlib
import inspect
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import turboelectric
from turboelectric.cli import app
from turboelectric.errors import ConvergenceError, InputError, LimitError, TurboelectricError

SRC = Path(turboelectric.__file__).parent
runner = CliRunner()

# Exception classes allowed off the base: what they are instead, checked below.
NOT_ERRORS = {"turboelectric.cli.shell.Interrupted"}  # a BaseException, like KeyboardInterrupt, for SIGINT/SIGTERM


def _package_exception_classes() -> dict:
    """Every exception class defined in a module of the package, by qualified name."""
    found = {}
    for info in pkgutil.walk_packages(turboelectric.__path__, "turboelectric."):
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__ == module.__name__:
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


CLASSES = _package_exception_classes()


def test_the_walk_finds_the_package_exceptions():
    # a walk that imported nothing would pass the test below vacuously
    for name in ("turboelectric.maps.npss_parser.MapFormatError", "turboelectric.solvers.steady.SteadyStateError",
                 "turboelectric.studies.tables.TableError", "turboelectric.report.writer.OutputFolderError",
                 "turboelectric.errors.LimitError", *NOT_ERRORS):
        assert name in CLASSES, name
    assert len(CLASSES) >= 15


def test_every_exception_class_of_the_package_is_a_turboelectric_error():
    off_base = {name for name, cls in CLASSES.items()
                if not issubclass(cls, (TurboelectricError, Warning)) and name not in NOT_ERRORS}
    assert not off_base, f"exception classes not on TurboelectricError: {sorted(off_base)}"
    for name in NOT_ERRORS:
        assert not issubclass(CLASSES[name], Exception), name  # so that `except Exception` lets it through


def test_each_error_keeps_the_builtin_it_replaced():
    # existing `except ValueError` / `pytest.raises(RuntimeError)` go on catching them
    assert issubclass(LimitError, InputError) and issubclass(InputError, ValueError)
    assert issubclass(ConvergenceError, RuntimeError) and not issubclass(ConvergenceError, ValueError)
    # the non-finite checks raised FloatingPointError (an ArithmeticError) before the base
    from turboelectric.errors import NonFiniteError  # noqa: PLC0415

    assert issubclass(NonFiniteError, ConvergenceError) and issubclass(NonFiniteError, FloatingPointError)
    for name, cls in CLASSES.items():
        if issubclass(cls, TurboelectricError) and cls is not TurboelectricError:
            assert issubclass(cls, InputError) or issubclass(cls, ConvergenceError), name
            assert issubclass(cls, InputError) == issubclass(cls, ValueError), name


# Raises of a builtin left in place on purpose: module -> how many, each a check a user's
# input cannot trip (or a module the change could not touch, as PENDING).
PLAIN_RAISES = {
    "report/writer.py": 1,  # a bare ValueError caught on the next line: "not our manifest"
    "report/html.py": 1,  # a report page linking to ids it lacks: the package's own bug
    "studies/paper.py": 1,  # the front page linking to what the study pages lack: the same
    "gas/thermo_tables.py": 1,  # the shipped nasa9.json not on the 200/1000/6000 K ranges
}
BUILTINS = {"ValueError", "RuntimeError", "ArithmeticError", "FloatingPointError"}


def test_no_builtin_is_raised_where_a_package_error_belongs():
    counts = {}
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            exc = node.exc.func if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) else (
                node.exc if isinstance(node, ast.Raise) else None)
            if isinstance(exc, ast.Name) and exc.id in BUILTINS:
                key = path.relative_to(SRC).as_posix()
                counts[key] = counts.get(key, 0) + 1
    assert counts == PLAIN_RAISES


# ------------------------------------------------------------- real bad inputs, public API

def test_an_altitude_above_the_envelope_is_a_limit_error():
    from turboelectric.api import steady_point

    with pytest.raises(LimitError, match="altitude 25000.0 m .* above the atmosphere model's 20000 m ceiling"):
        steady_point(25_000.0, 0.5, nfc_pct=90.0)


def test_a_fan_speed_target_outside_its_range_is_a_limit_error():
    from turboelectric.api import steady_point

    with pytest.raises(LimitError, match="corrected fan speed target = 130 % is outside"):
        steady_point(0.0, 0.0, nfc_pct=130.0)


def test_a_pla_outside_the_lever_range_is_a_limit_error():
    from turboelectric.control.power_management import check_pla

    with pytest.raises(LimitError, match="PLA = 90 deg is not within the power lever's 51..80"):
        check_pla(90.0)


def test_an_unknown_health_name_is_an_input_error_not_a_limit():
    from turboelectric.api import health_named

    with pytest.raises(InputError, match="health 'worn' is not one of") as info:
        health_named("worn")
    assert not isinstance(info.value, LimitError)


def test_a_map_file_with_a_typo_is_an_input_error():
    from turboelectric.maps.npss import MapFormatError, read_npss_map

    text = (SRC / "maps" / "data" / "fan.map").read_text()
    assert "150.895" in text
    with pytest.raises(InputError, match=r"bad.map:\d+: .*expected a number") as info:
        read_npss_map(text.replace("150.895", "150.8x95", 1), source="bad.map")
    assert isinstance(info.value, MapFormatError)


def test_a_mission_table_with_a_pla_out_of_range_is_an_input_error(tmp_path):
    from turboelectric.studies.mission import ProfileError, read_waypoints

    with pytest.raises(InputError, match="PLA_deg") as info:
        read_waypoints(_bad_profile(tmp_path))
    assert isinstance(info.value, ProfileError)


def test_a_point_without_a_steady_state_is_a_convergence_error():
    from turboelectric.api import steady_point

    # a fuel flow far below what holds the engine at sea level (tests/test_cli.py)
    with pytest.raises(ConvergenceError, match="did not converge"):
        steady_point(0.0, 0.0, Wf=0.002)


# ------------------------------------------------------------------------ the command line

def _bad_profile(tmp_path) -> Path:
    """The embedded mission with the takeoff's 80° lever written 90°."""
    from turboelectric.studies.mission import PROFILE_FILE

    text = PROFILE_FILE.read_text()
    assert "\n242,0,0.0,80,0,0,takeoff\n" in text
    path = tmp_path / "typo.csv"
    path.write_text(text.replace("\n242,0,0.0,80,0,0,takeoff\n", "\n242,0,0.0,90,0,0,takeoff\n"))
    return path


def test_a_bad_input_gives_one_error_line_and_no_traceback(tmp_path):
    # a real process, as a user runs it: what reaches the terminal is all there is
    code = "import sys; from turboelectric.cli import main; sys.argv[0] = 'turboelectric'; main()"
    run = subprocess.run([sys.executable, "-c", code, "mission", "--profile", str(_bad_profile(tmp_path)),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "TURBOELECTRIC_JAX_CACHE": ""})
    lines = [ln for ln in (run.stdout + run.stderr).splitlines() if ln.strip()]
    assert run.returncode == 2, run.stdout + run.stderr
    assert len(lines) == 1 and lines[0].startswith("error: mission profile ") and "PLA_deg" in lines[0], lines
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists()


def test_a_package_error_from_a_solve_is_the_error_line(monkeypatch):
    import turboelectric.api

    def fails(*args, **kwargs):
        raise ConvergenceError("steady state did not converge at the point (here)")

    monkeypatch.setattr(turboelectric.api, "steady_point", fails)
    r = runner.invoke(app, ["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90"])
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert lines == ["error: steady state did not converge at the point (here)"]


@pytest.mark.parametrize("module, name, args", [
    ("turboelectric.api", "steady_point", ["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90"]),
    ("turboelectric.studies.mission", "read_waypoints", ["mission", "--profile", "any.csv"]),
])
@pytest.mark.parametrize("bug", [ValueError, ArithmeticError, KeyError])
def test_a_bug_is_not_turned_into_an_error_line(monkeypatch, tmp_path, module, name, args, bug):
    raised = bug("a bug")

    def fails(*args, **kwargs):
        raise raised

    monkeypatch.setattr(importlib.import_module(module), name, fails)
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "out")] if args[0] == "mission" else args)
    assert r.exception is raised and "error:" not in r.output, r.output


def test_a_binary_file_given_for_text_is_a_users_mistake(tmp_path):
    # the .npz a controller design writes beside its .toml, given in its place: one error
    # line, no traceback (a UnicodeDecodeError is a ValueError, which the CLI lets through)
    from turboelectric.control.tuning import read_controller_file  # noqa: PLC0415
    from turboelectric.maps.npss import MapFormatError, read_npss_map  # noqa: PLC0415

    binary = tmp_path / "controller.npz"
    binary.write_bytes(b"PK\x03\x04\xff\xfe\x00\x81" * 64)
    with pytest.raises(InputError, match="not a UTF-8 TOML file"):
        read_controller_file(binary)
    with pytest.raises(MapFormatError, match="not a text map file"):
        read_npss_map(binary)
    r = runner.invoke(app, ["takeoff", "--controller", str(binary), "--out", str(tmp_path / "out")])
    assert r.exit_code != 0 and r.output.count("error:") == 1 and "Traceback" not in r.output, r.output
    assert "not a UTF-8 TOML file" in r.output and not (tmp_path / "out").exists()
