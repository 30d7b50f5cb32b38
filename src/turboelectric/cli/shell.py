"""The `turboelectric` command line: a thin shell over the Python API. This module holds
the shell itself (the app, its error line, signals, output checks, the system and
controller files every command takes); the commands are in `cli.points` (one design, one
steady point, an open-loop run, the system file) and `cli.studies`.

Every command maps to one or two API calls. What a user can get wrong is said in their
terms: a bad argument, an output folder that would replace what turboelectric did not
write, or a failed solve prints one `error: ...` line on stderr naming the option as given
(in its unit) and exits with status 2, before any long computation where it can be
known then. A run stopped by SIGINT or SIGTERM leaves nothing half-written and says so in
one line (exit 130 / 143). Long commands report each stage on stderr: a spinner on a
terminal, a line with the elapsed time anywhere else (a CI log, nohup).
"""

from __future__ import annotations

import _thread
import json
import math
import os
import signal
import sys
from enum import Enum
from pathlib import Path

import typer

from turboelectric import __version__
from turboelectric.errors import TurboelectricError
from turboelectric.report import writer
from turboelectric.report.progress import StageLog, collect_notes
from turboelectric.units import FT

# Plain help text: Rich's markup would eat every unit written in brackets ([ft], [kg/s]).
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Dynamic simulation and control design of turboelectric propulsion (NASA STARC-ABL).")

# What the commands catch and turn into their error line: what the package raises on
# purpose (a bad input, a failed solve, a model that went non-finite), and nothing else,
# so that a bug keeps its traceback. No ValueError or ArithmeticError: typer refuses a
# malformed option itself (exit 2, its usage line), every file the commands read is
# parsed by the package's readers, which raise InputError, and the package's own
# non-finite checks raise ConvergenceError.
USER_ERRORS = (TurboelectricError,)


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"turboelectric {__version__}")
        raise typer.Exit()


@app.callback()
def _setup(version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                        help="Print the version and exit.")) -> None:
    """Dynamic simulation and control design of turboelectric propulsion (NASA STARC-ABL).

    Compiled programs are kept between runs and between a run's stages (a first solve
    compiles for tens of seconds): TURBOELECTRIC_JAX_CACHE names the folder (empty: none)."""
    import os

    from turboelectric import use_compilation_cache

    cache = os.environ.get("TURBOELECTRIC_JAX_CACHE", os.path.expanduser("~/.cache/turboelectric/jax"))
    if cache:
        use_compilation_cache(cache)


class Health(str, Enum):
    new = "new"
    eol = "eol"


HEALTH_HELP = ("new: a new engine; eol: end of life (every turbomachine's flow and efficiency scalars worn; a system "
               "file's [health_new] and [health_eol] say by how much).")


class System(str, Enum):
    gtf = "gtf"
    starc_abl = "starc-abl"


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _finite(**options) -> None:
    """Refuse a float option given as nan or inf, naming it as typed (--nfc-pct)."""
    for name, value in options.items():
        if value is not None and not math.isfinite(value):
            _fail(f"--{name.replace('_', '-')} {value} is not a finite number")


def _check_egt_raise(egt_raise: float) -> None:
    from turboelectric.control.tuning import EGT_RAISE_RANGE

    _finite(egt_raise=egt_raise)
    lo, hi = EGT_RAISE_RANGE
    if not lo <= egt_raise <= hi:
        _fail(f"--egt-raise {egt_raise:g} is outside {lo:g}..{hi:g}")


def _flight_condition(alt_ft: float, mach: float) -> None:
    """The atmosphere's range in the units the user gave (ft), before any solve."""
    from turboelectric.gas.atmosphere import ALT_MAX, ALT_MIN

    _finite(alt_ft=alt_ft, mach=mach)
    if alt_ft * FT > ALT_MAX:
        _fail(f"--alt-ft {alt_ft:g} ft is above the atmosphere model's {ALT_MAX / FT:,.0f} ft ceiling "
              f"({ALT_MAX:.0f} m)")
    if alt_ft * FT < ALT_MIN:
        _fail(f"--alt-ft {alt_ft:g} ft is below the atmosphere model's {ALT_MIN / FT:,.0f} ft floor (sea level)")
    if mach < 0.0:
        _fail(f"--mach {mach:g} must be >= 0")
    if mach > 1.0:
        _fail(f"--mach {mach:g} is above 1 (the models are subsonic)")


def _output(out: Path, force: bool) -> Path:
    """Check --out before any computation (report.writer.check_output)."""
    try:
        return writer.check_output(out, force=force, label="--out")
    except writer.OutputFolderError as err:
        _fail(str(err))


OUT_HELP = "Output folder: new or empty (written atomically when the run has finished)."
FORCE_HELP = "Replace --out if it holds a previous turboelectric output (nothing else is ever replaced)."


class Interrupted(BaseException):
    """A run stopped by a signal; a BaseException, like KeyboardInterrupt, so that only the
    cleanup of half-written folders (report.writer.atomic_folder) sees it on its way out."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum, frame) -> None:
    # once is enough: a second Ctrl-C must not cut short the cleanup the first one started
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    raise Interrupted(signum)


def _redeliver(unraisable) -> None:
    """sys.unraisablehook: a signal's exception raised inside a callback that Python cannot
    propagate from (the garbage collector's callbacks, which JAX installs; an object's
    __del__) is dropped with a warning, and the run would go on with the signal ignored.
    Deliver it again instead, at the next point the main thread takes signals."""
    if isinstance(unraisable.exc_value, Interrupted):
        import threading  # noqa: PLC0415

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _interrupt)
        # from another thread: raised here, in the hook, it would be dropped again
        threading.Timer(0.05, _thread.interrupt_main, args=(unraisable.exc_value.signum,)).start()
        return
    sys.__unraisablehook__(unraisable)


def main() -> None:
    """The console entry point: the app, with SIGINT and SIGTERM turned into a clean stop
    (a folder being written is removed on the way out) and a one-line message."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupt)
    sys.unraisablehook = _redeliver
    try:
        app()
    except Interrupted as stop:
        name = signal.Signals(stop.signum).name
        print(f"error: stopped by {name}; nothing half-written is left (an unfinished output folder was removed)",
              file=sys.stderr)
        # A stop during a compile leaves XLA's compiler threads running, and finalizing the
        # interpreter under them can crash (a segfault instead of the signal's exit status).
        # The folder is already removed and nothing else waits for exit: leave without
        # finalizing.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(128 + stop.signum)


def _emit(record: dict, as_json: bool) -> None:
    if as_json:
        typer.echo(json.dumps(record, indent=2))
        return
    for key, value in record.items():
        if isinstance(value, dict):
            continue
        typer.echo(f"{key:>32s}  {value:.6g}" if isinstance(value, float) else f"{key:>32s}  {value}")


def _emit_nested(record: dict, prefix: str = "") -> None:
    for key, value in record.items():
        if isinstance(value, dict):
            _emit_nested(value, prefix + key + ".")
        elif isinstance(value, float):
            typer.echo(f"{prefix + key:>40s}  {value:.6g}")
        else:
            typer.echo(f"{prefix + key:>40s}  {value}")

def _run_study(name: str, study, *args, **kwargs):
    """Run a study function that reports its stages through `progress` (a StageLog on
    stderr); a bad input or a failed solve ends the command with its message. Returns
    (the study's summary, the model's notes): those met on the way (report.progress.
    collect_notes) after the summary's own, each printed as a line; `_echo_json` adds
    them to the summary's JSON."""
    with StageLog(f"turboelectric {name}") as log, collect_notes() as notes:
        try:
            summary = study(*args, progress=log, **kwargs)
        except USER_ERRORS as err:
            _fail(str(err))
        except OSError as err:  # the file system refused what the run writes
            _fail(f"{err.strerror or err}: {err.filename}" if err.filename else str(err))
    own = summary.get("notes", []) if isinstance(summary, dict) else getattr(summary, "notes", [])
    lines = list(dict.fromkeys([*own, *notes.lines()]))
    for line in lines:
        typer.echo(f"note: {line}", err=True)
    return summary, lines


CONTROLLER_HELP = ("A controller file: `turboelectric controller` writes the designed one (controller.toml with "
                   "its tables), `turboelectric tune` a tuned one; default the controller designed anew. Its "
                   "design.egt_raise is the one flown.")


def _with_controller(study, controller: Path | None, *, takes_egt_raise: bool = False,
                     egt_raise_must_be: float | None = None):
    """The study flown on the controller of a file (`control.tuning`): read first, so that a
    bad file fails before minutes of design; its tables when it has them (refused for
    another system), else designed on the system flown; then tuned (a study that takes
    egt_raise is given the file's; one whose findings assume an EGT raise refuses another)."""
    if controller is None:
        return study
    from turboelectric.control.tuning import read_controller_file

    try:
        spec = read_controller_file(controller)
    except TurboelectricError as err:
        _fail(str(err))
    if egt_raise_must_be is not None and spec.egt_raise != egt_raise_must_be:
        _fail(f"--controller {controller}: design.egt_raise = {spec.egt_raise:g}, but this command's findings are "
              f"the paper's, on the EGT limit raised {egt_raise_must_be:g}; design one with turboelectric controller "
              f"--egt-raise {egt_raise_must_be:g}")

    def run(*args, progress=None, system=None, **kwargs):
        from turboelectric.api import default_system
        from turboelectric.control.tuning import tuned

        system = default_system() if system is None else system
        ctrl = tuned(controller_of(system, spec, progress), spec.tuning)
        if takes_egt_raise:
            kwargs["egt_raise"] = spec.egt_raise
        return study(*args, system=system, ctrl=ctrl, progress=progress, **kwargs)

    return run


def controller_of(system, spec, progress=None):
    """The untuned controller a ControllerFile names: its tables, or designed anew."""
    if spec.tables is not None:
        from turboelectric.control.controller_tables import load_tables, system_fingerprint

        if progress is not None:
            progress(f"controller tables from {spec.tables}")
        return load_tables(spec.tables, system_fingerprint(system))
    from turboelectric.control.design import design_controller

    return design_controller(system, egt_raise=spec.egt_raise, progress=progress)


def _echo_json(summary, notes: list[str] | None = None) -> None:
    """The summary (a typed one or a dict) as strict JSON on stdout, with `notes` (the
    model's, `_run_study`'s) where given."""
    doc = writer.jsonable(summary)
    if notes is not None:
        doc["notes"] = notes
    typer.echo(json.dumps(doc, indent=2, allow_nan=False))


SYSTEM_FILE_HELP = ("A system file (TOML): every design input of the system with its unit, range and source; "
                    "`turboelectric config dump` writes the embedded STARC-ABL's to edit. Default the embedded one.")


def _system_spec(path: Path | None):
    """The SystemSpec of --system-file, read before any long computation (None: embedded)."""
    if path is None:
        return None
    from turboelectric.systems.system_file import read_system_file

    try:
        return read_system_file(path)
    except TurboelectricError as err:
        _fail(str(err))


def _system(spec):
    """The system a spec describes, designed (a design that cannot close fails the command)."""
    from turboelectric.systems.defaults import build_system

    try:
        return build_system(spec)
    except TurboelectricError as err:
        _fail(f"--system-file: the system it describes cannot be designed: {err}")


def _on_system(study, spec):
    """The study run on the system of a spec, designed when the study starts (inside its
    stage log) by `_system`, the one builder of every command: a design that fails ends
    the command with the same error line whichever command it was."""
    if spec is None:
        return study

    def run(*args, **kwargs):
        return study(*args, system=_system(spec), **kwargs)

    return run


def _flown(study, *, controller: Path | None = None, system_file: Path | None = None, **controller_options):
    """The study on the system of --system-file, flown on the controller of --controller:
    both files read now, before any long computation (`_with_controller` takes the
    options)."""
    return _on_system(_with_controller(study, controller, **controller_options), _system_spec(system_file))
