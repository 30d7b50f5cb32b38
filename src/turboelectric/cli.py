"""The `turboelectric` command line: a thin shell over the Python API.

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
from typing import Optional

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


HEALTH_HELP = "new: a new engine; eol: end of life (every turbomachine's flow and efficiency scalars worn)."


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


@app.command()
def design(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Design the STARC-ABL GTF at top of climb and print its design point."""
    from turboelectric.api import design_point

    with StageLog("turboelectric design") as log:
        log("designing the GTF and solving its design point")
        record = design_point()
    _emit(record, as_json)


def _steady_ranges(nfc_pct, wf_kg_s, lp_extraction_w, vbv, vafn) -> None:
    """The model's input ranges (solvers.steady, systems.gtf) checked as the options were
    given, before the first solve compiles."""
    from turboelectric.solvers.steady import NFC_TARGET_RANGE
    from turboelectric.systems.parameters import VAFN_RANGE, VBV_MAX

    if nfc_pct is not None and not NFC_TARGET_RANGE[0] <= nfc_pct <= NFC_TARGET_RANGE[1]:
        _fail(f"--nfc-pct {nfc_pct:g} %: the corrected fan speed target = {nfc_pct:g} % is outside "
              f"{NFC_TARGET_RANGE[0]:g}..{NFC_TARGET_RANGE[1]:g} % of design")
    if wf_kg_s is not None and not wf_kg_s > 0:
        _fail(f"--wf-kg-s {wf_kg_s:g} kg/s: the fuel flow Wf = {wf_kg_s:g} kg/s must be > 0")
    for option, what, value, (lo, hi), unit in (
            ("--lp-extraction-w", "LP extraction", lp_extraction_w, (0.0, 5.0e6), " W"),
            ("--vbv", "VBV bleed fraction", vbv, (0.0, VBV_MAX), ""),
            ("--vafn", "VAFN area ratio", vafn, VAFN_RANGE, "")):
        if value is not None and not lo <= value <= hi:
            _fail(f"{option} {value:g}{unit}: the {what} = {value:g}{unit} is outside {lo:g}..{hi:g}{unit}")


@app.command()
def steady(
    alt_ft: float = typer.Option(..., "--alt-ft", help="Pressure altitude [ft]."),
    mach: float = typer.Option(..., "--mach", help="Flight Mach number [-]."),
    nfc_pct: Optional[float] = typer.Option(None, "--nfc-pct", help="Corrected fan speed target [% of design]."),
    wf_kg_s: Optional[float] = typer.Option(None, "--wf-kg-s", help="Fuel flow [kg/s] instead of a speed target (gtf)."),
    health: Health = typer.Option(Health.new, "--health", help="Engine health (GTF1 with --system starc-abl). "
                                                                  + HEALTH_HELP),
    lp_extraction_w: Optional[float] = typer.Option(None, "--lp-extraction-w",
                                                    help="LP generator power [W] (gtf; default: baseline rule)."),
    dt_isa: float = typer.Option(0.0, "--dt-isa", help="ISA temperature deviation [K]."),
    vbv: Optional[float] = typer.Option(None, "--vbv", help="VBV bleed fraction [-] (gtf; default: baseline rule)."),
    vafn: Optional[float] = typer.Option(None, "--vafn", help="VAFN area ratio [-] (gtf; default: baseline rule)."),
    system: System = typer.Option(System.gtf, "--system", help="gtf: one GTF; starc-abl: the whole STARC-ABL "
                                                                "system (two GTFs, two strings, the tail fan)."),
    health2: Optional[Health] = typer.Option(None, "--health2", help="Health of GTF2 (starc-abl; default new). "
                                                                      + HEALTH_HELP),
    tailfan_power_w: Optional[float] = typer.Option(None, "--tailfan-power-w", help="Tail-fan motor shaft power [W] (starc-abl; default: baseline rule)."),
    tailfan_nc_pct: Optional[float] = typer.Option(None, "--tailfan-nc-pct", help="Tail-fan corrected speed [%] (starc-abl)."),
    string_open: Optional[int] = typer.Option(None, "--string-open", help="Open string 1 or 2 (starc-abl fault)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Solve one steady operating point of the GTF or of the STARC-ABL system.

    The point is solved wherever it is asked for; what makes it a point an engine cannot
    run at (a stall margin below zero or below the controller's 10 % floor, T4 or EGT
    above their limits, negative thrust, a point outside the 726-point envelope) is listed
    under "warnings" and printed on stderr, one line each."""
    from turboelectric.api import operability_warnings, starc_steady_point, steady_point

    _finite(nfc_pct=nfc_pct, wf_kg_s=wf_kg_s, lp_extraction_w=lp_extraction_w, dt_isa=dt_isa, vbv=vbv, vafn=vafn,
            tailfan_power_w=tailfan_power_w, tailfan_nc_pct=tailfan_nc_pct)
    _flight_condition(alt_ft, mach)
    only_for = {System.starc_abl: {"--health2": health2, "--tailfan-power-w": tailfan_power_w,
                                   "--tailfan-nc-pct": tailfan_nc_pct, "--string-open": string_open},
                System.gtf: {"--wf-kg-s": wf_kg_s, "--lp-extraction-w": lp_extraction_w, "--vbv": vbv,
                             "--vafn": vafn}}
    for owner, options in only_for.items():
        given = [name for name, value in options.items() if value is not None]
        if owner is not system and given:
            _fail(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} only to --system {owner.value}, "
                  f"not to --system {system.value}")
    from turboelectric.electrical.network import MOTOR_RATED_W

    if tailfan_power_w is not None and not 0.0 <= tailfan_power_w <= 2 * MOTOR_RATED_W:
        _fail(f"--tailfan-power-w {tailfan_power_w:g} W is outside 0..{2 * MOTOR_RATED_W:g} W (two motors at their "
              "rating)" if tailfan_power_w > 0 else f"--tailfan-power-w {tailfan_power_w:g} W must be >= 0")
    if tailfan_power_w is not None and tailfan_nc_pct is not None:
        _fail("give at most one of --tailfan-power-w and --tailfan-nc-pct")
    if tailfan_nc_pct is not None and not 30.0 <= tailfan_nc_pct <= 110.0:
        _fail(f"--tailfan-nc-pct {tailfan_nc_pct:g} % is outside 30..110 %")
    if string_open is not None and string_open not in (1, 2):
        _fail(f"--string-open {string_open}: the strings are 1 and 2")
    if not -40.0 <= dt_isa <= 40.0:
        _fail(f"--dt-isa {dt_isa:g} K is outside -40..40 K")
    _steady_ranges(nfc_pct, wf_kg_s, lp_extraction_w, vbv, vafn)
    with StageLog("turboelectric steady") as log:
        log(f"solving {system.value} at {alt_ft:,.0f} ft, Mach {mach:g}")
        if system is System.starc_abl:
            if nfc_pct is None:
                _fail("--system starc-abl needs --nfc-pct (both GTFs' corrected fan speed target)")
            try:
                record = starc_steady_point(alt_ft * FT, mach, nfc_pct, tailfan_power_W=tailfan_power_w,
                                            tailfan_nc_pct=tailfan_nc_pct, health1=health.value,
                                            health2=(health2 or Health.new).value, string_open=string_open,
                                            dT_isa=dt_isa)
                record["warnings"] = operability_warnings(alt_ft * FT, mach, nfc_pct,
                                                          gtfs=(("GTF1", record["GTF1"]), ("GTF2", record["GTF2"])),
                                                          tailfan=record["tailfan"])
            except USER_ERRORS as err:
                _fail(str(err))
        else:
            if (nfc_pct is None) == (wf_kg_s is None):
                _fail("give exactly one of --nfc-pct (corrected fan speed target) or --wf-kg-s (fuel flow)")
            try:
                record = steady_point(alt_m=alt_ft * FT, mach=mach, nfc_pct=nfc_pct, Wf=wf_kg_s, health=health.value,
                                      P_LP_ext=lp_extraction_w, dT_isa=dt_isa, VBV=vbv, VAFN=vafn)
                record["warnings"] = operability_warnings(alt_ft * FT, mach, record["Nfc_pct"],
                                                          gtfs=(("GTF", record),))
            except USER_ERRORS as err:
                _fail(str(err))
    for line in record["warnings"]:
        typer.echo(f"warning: {line}", err=True)
    if as_json:
        _emit(record, True)
    elif system is System.starc_abl:
        _emit_nested({k: v for k, v in record.items() if k != "warnings"})
    else:
        _emit({k: v for k, v in record.items() if k != "warnings"}, False)


def _simulate_help() -> str:
    from turboelectric.studies.simulate import COLUMNS

    cols = "\n".join(f"  {name}: {what}" + ("" if default is None else f" (default {default:g})")
                      for name, (default, what) in COLUMNS.items())
    return ("Open-loop transient of the STARC-ABL system from a table of inputs.\n\n"
            "The table is CSV (UTF-8, a byte-order mark and spaces after commas are fine, lines starting with # "
            "are comments) with a time column t_s [s], increasing, and any of these columns (a missing one holds "
            "its default):\n\n" + cols + "\n\nInputs are interpolated linearly onto the fixed step; the run "
            "starts from the steady state of the first row. Written: OUT/timeseries.csv.")


@app.command(help=_simulate_help())
def simulate(
    inputs_csv: Path = typer.Argument(..., help="Input table (CSV): t_s plus input columns (listed above)."),
    out: Path = typer.Option(..., "--out", help="Output folder (new or empty; written atomically)."),
    dt: float = typer.Option(0.015, "--dt", help="Fixed step [s], 1e-4..0.1."),
    force: bool = typer.Option(False, "--force", help=FORCE_HELP),
) -> None:
    from turboelectric.api import default_system
    from turboelectric.studies.simulate import read_inputs, simulate_to_folder

    _finite(dt=dt)
    if not inputs_csv.is_file():
        _fail(f"input table {inputs_csv} does not exist")
    if not 1e-4 <= dt <= 0.1:
        _fail(f"--dt {dt:g} s is outside 1e-4..0.1 s")
    out = _output(out, force)
    try:
        read_inputs(inputs_csv, default_system())  # a bad table fails before the compile
        with StageLog("turboelectric simulate") as log:
            log("steady start and open-loop transient")
            path = simulate_to_folder(default_system(), inputs_csv, out, dt, force=force)
    except USER_ERRORS as err:
        _fail(str(err))
    typer.echo(f"time series written to {path}")


class TakeoffCase(str, Enum):
    all = "all"
    mixed = "mixed"
    new = "new"
    eol = "eol"


def _run_study(name: str, study, *args, **kwargs) -> dict:
    """Run a study function that reports its stages through `progress` (a StageLog on
    stderr); a bad input or a failed solve ends the command with its message. The model's
    notes met on the way (report.progress.collect_notes) are printed one line each and
    returned as summary["notes"]."""
    with StageLog(f"turboelectric {name}") as log, collect_notes() as notes:
        try:
            summary = study(*args, progress=log, **kwargs)
        except USER_ERRORS as err:
            _fail(str(err))
        except OSError as err:  # the file system refused what the run writes
            _fail(f"{err.strerror or err}: {err.filename}" if err.filename else str(err))
    summary["notes"] = list(dict.fromkeys([*summary.get("notes", []), *notes.lines()]))
    for line in summary["notes"]:
        typer.echo(f"note: {line}", err=True)
    return summary


CONTROLLER_HELP = ("A controller file: `turboelectric controller` writes the designed one (controller.toml with "
                   "its tables), `turboelectric tune` a tuned one; default the controller designed anew. Its "
                   "design.egt_raise is the one flown.")


def _with_controller(study, controller: Path | None, *, takes_egt_raise: bool = False,
                     egt_raise_must_be: float | None = None):
    """The study flown on the controller of a file (`control.tuning`): read first, so that a
    bad file fails before minutes of design; its tables when it has them (refused for
    another system), else designed on the embedded system; then tuned (a study that takes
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

    def run(*args, progress=None, **kwargs):
        from turboelectric.api import default_system
        from turboelectric.control.tuning import tuned

        system = default_system()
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


def _echo_json(summary: dict) -> None:
    typer.echo(json.dumps(writer.jsonable(summary), indent=2, allow_nan=False))


@app.command()
def takeoff(out: Path = typer.Option(Path("out/takeoff"), "--out", help=OUT_HELP),
            force: bool = typer.Option(False, "--force", help=FORCE_HELP),
            health: TakeoffCase = typer.Option(TakeoffCase.all, "--health",
                                               help="mixed: GTF1 new, GTF2 end of life (paper Fig. 12); "
                                                    "new; eol; all three."),
            egt_raise: float = typer.Option(0.05, "--egt-raise",
                                            help="Raise the EGT limit by this fraction [-], 0..0.2 (the paper's "
                                                 "5 % after the end-of-life takeoff; the findings rerun without "
                                                 "it)."),
            controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff transient: sea-level static, PLA 51 -> 80 deg at t = 1 s, closed loop."""
    from turboelectric.studies.takeoff import run_takeoff

    cases = ("mixed", "new", "eol") if health == TakeoffCase.all else (health.value,)
    _check_egt_raise(egt_raise)
    out = _output(out, force)
    summary = _run_study("takeoff", _with_controller(run_takeoff, controller, takes_egt_raise=True), out, cases,
                         egt_raise=egt_raise, force=force)
    if as_json:
        _echo_json(summary)
    else:
        for c, s in summary["cases"].items():
            typer.echo(f"{c}: t95 total {s['t95_s']['total']:.2f} s, GTF1 {s['t95_s']['GTF1']:.2f} s, "
                       f"GTF2 {s['t95_s']['GTF2']:.2f} s; min LPC SM {min(s['SM_LPC_min_pct'].values()):.1f} %, "
                       f"min HPC SM {min(s['SM_HPC_min_pct'].values()):.1f} %")
        typer.echo(f"written to {out}")


@app.command()
def controller(out: Path = typer.Option(Path("out/controller"), "--out", help=OUT_HELP),
               force: bool = typer.Option(False, "--force", help=FORCE_HELP),
               egt_raise: float = typer.Option(0.05, "--egt-raise",
                                               help="Raise the EGT limit by this fraction [-], 0..0.2 (the "
                                                    "paper's 5 % after the end-of-life takeoff)."),
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Design the controller from the plant (schedules, gains at every PWLM node, limits, the
    acceleration schedule), check every loop's margins with python-control, and save it as
    controller.toml (with its tables) for --controller."""
    from turboelectric.studies.controller import CONTROLLER_FILE, run_controller

    _check_egt_raise(egt_raise)
    out = _output(out, force)
    summary = _run_study("controller", run_controller, out, egt_raise=egt_raise, force=force)
    if as_json:
        _echo_json(summary)
    else:
        wc = summary["crossover_rad_s"]
        typer.echo(f"{summary['points']} nodes: GM >= {summary['GM_dB_min']:.1f} dB, PM >= {summary['PM_deg_min']:.1f} "
                   f"deg, crossover {wc['min']:.2f} / {wc['median']:.2f} / {wc['max']:.2f} rad/s (min / median / max)")
        typer.echo(f"written to {out}; fly it with --controller {out / CONTROLLER_FILE}")


@app.command()
def envelope(out: Path = typer.Option(Path("out/envelope"), "--out", help=OUT_HELP),
             force: bool = typer.Option(False, "--force", help=FORCE_HELP),
             nonlinear: bool = typer.Option(True, "--nonlinear/--no-nonlinear",
                                            help="Rerun a sample of points on the nonlinear closed loop."),
             controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
             as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Envelope study: a 10 % PLA step at all 726 points on the PWLM with the designed FADEC."""
    from turboelectric.studies.envelope_response import run_envelope_study

    out = _output(out, force)
    summary = _run_study("envelope", _with_controller(run_envelope_study, controller), out, nonlinear=nonlinear,
                         force=force)
    if as_json:
        _echo_json(summary)
    else:
        r = summary["rise_time_s"]
        typer.echo(f"rise time median {r['median']:.2f} s, p95 {r['p95']:.2f} s, max {r['max']:.2f} s; "
                   f"over 3 s: {summary['count_rise_over_3s']}, over 5 s: {summary['count_rise_over_5s']}; "
                   f"HPC SM below 10 %: {summary['count_SM_HPC_below_10pct']}")
        typer.echo(f"written to {out}")


@app.command()
def tune(out: Path = typer.Option(Path("out/tune"), "--out", help=OUT_HELP),
         force: bool = typer.Option(False, "--force", help=FORCE_HELP),
         iterations: int = typer.Option(8, "--iterations", help="L-BFGS-B iterations, 1..50."),
         as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Tune the controller by gradient through the closed-loop takeoff (new and end-of-life
    engines): the acceleration schedule's scale and the PI gains' scaling. Writes the
    tuned controller as controller.toml, for --controller. Takes minutes."""
    from turboelectric.studies.tune import run_tune

    if not 1 <= iterations <= 50:
        _fail(f"--iterations {iterations} is outside 1..50")
    out = _output(out, force)
    summary = _run_study("tune", run_tune, out, iterations=iterations, force=force)
    if as_json:
        _echo_json(summary)
    else:
        for k in ("designed", "tuned"):
            s = summary[k]
            typer.echo(f"{k}: worst t95 {s['t95_s_max']:.2f} s; min LPC / HPC / fan SM {s['SM_LPC_min_pct']:.1f} / "
                       f"{s['SM_HPC_min_pct']:.1f} / {s['SM_fan_min_pct']:.1f} %; GM {s['GM_dB_min']:.1f} dB, "
                       f"PM {s['PM_deg_min']:.1f} deg; factors {s['factors']}")
        typer.echo(f"{summary['iterations']} iterations, {summary['wall_s']:.0f} s; written to {out}")


@app.command()
def powersplit(out: Path = typer.Option(Path("out/powersplit"), "--out", help=OUT_HELP),
               force: bool = typer.Option(False, "--force", help=FORCE_HELP),
               controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Power split at cruise: sweep the tail-fan PLA with the total thrust held, TSFC of each split."""
    from turboelectric.studies.powersplit import run_powersplit

    out = _output(out, force)
    summary = _run_study("powersplit", _with_controller(run_powersplit, controller), out, force=force)
    if as_json:
        _echo_json(summary)
    else:
        for case, by in summary["cases"].items():
            for key, v in by.items():
                o = v["optimum"]
                typer.echo(f"{case}, {key}: optimum tail-fan {o['tailfan_offset_deg']:+.0f} deg, GTF "
                           f"{o['GTF_offset_deg']:+.1f} deg, TSFC {o['TSFC_change_pct']:+.2f} %, extraction "
                           f"{o['extraction_change_per_string_hp']:+.0f} hp per string; baseline vs nominal "
                           f"{v['baseline_TSFC_vs_nominal_pct']:+.2f} %"
                           + (f"; gradient optimum {v['gradient_optimum']['tailfan_offset_deg']:+.2f} deg, "
                              f"{v['gradient_optimum']['TSFC_change_pct']:+.3f} %" if "gradient_optimum" in v else ""))
        typer.echo(f"written to {out}")


@app.command()
def mission(profile: Path = typer.Option(None, "--profile",
                                         help="Waypoint table (CSV: t_s [s], alt_ft [ft], mach [-], PLA_deg [deg], "
                                              "GTF_PLA_offset_deg [deg], tailfan_PLA_offset_deg [deg], phase); "
                                              "default the embedded 900 nmi mission."),
            out: Path = typer.Option(Path("out/mission"), "--out", help=OUT_HELP),
            force: bool = typer.Option(False, "--force", help=FORCE_HELP),
            controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """900 nmi mission, closed loop: nominal, deteriorated and optimized power split, flown side by side."""
    from turboelectric.studies.mission import read_waypoints, run_mission

    out = _output(out, force)
    if profile is not None:
        try:
            read_waypoints(profile)  # a bad table fails before minutes of controller design
        except TurboelectricError as err:
            _fail(str(err))
    summary = _run_study("mission", _with_controller(run_mission, controller), out, profile, force=force)
    if as_json:
        _echo_json(summary)
    else:
        typer.echo(f"range {summary['range_nmi']:.0f} nmi in {summary['duration_s'] / 60:.0f} min")
        for c, s in summary["cases"].items():
            v = s["limit_violations"]
            typer.echo(f"{c}: cruise TSFC {s.get('cruise_TSFC_change_pct', 0.0):+.2f} %, mean HPC SM "
                       f"{s.get('SM_HPC_mean_change_pct', 0.0):+.1f} %, extraction "
                       f"{s.get('power_extracted_mean_change_pct', 0.0):+.2f} %; min LPC SM {s['SM_LPC_min_pct']:.1f} %, "
                       f"max EGT {s['EGT_max_K']:.0f} K; "
                       + ("within limits" if not v else f"{len(v)} limit violations"))
        typer.echo(f"written to {out}")


@app.command("electrical-compare")
def electrical_compare(out: Path = typer.Option(Path("out/electrical-compare"), "--out",
                                                help=OUT_HELP),
                       force: bool = typer.Option(False, "--force", help=FORCE_HELP),
                       controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
                       as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff through both electrical models (power flow and detailed): Fig. 13's differences."""
    from turboelectric.studies.electrical_compare import QUANTITIES, run_electrical_compare

    out = _output(out, force)
    summary = _run_study("electrical-compare", _with_controller(run_electrical_compare, controller), out,
                         force=force)
    if as_json:
        _echo_json(summary)
    else:
        for q in QUANTITIES:
            typer.echo(f"{q}: transient {summary[q]['max_transient_diff_pct']:.2f} %, steady "
                       f"{summary[q]['steady_diff_pct']:+.2f} % (paper: within 3 % / 1 %)")
        typer.echo(f"detailed model: {summary['simulated_s']:.1f} s simulated in "
                   f"{summary['detailed_wall_with_compile_s']:.1f} s (compile included)")
        typer.echo(f"written to {out}")


class FaultKind(str, Enum):
    generator_trip = "generator-trip"
    string_open = "string-open"
    dc_short_limited = "dc-short-limited"


@app.command()
def fault(kind: FaultKind = typer.Option(..., "--kind", help="The event on string 1."),
          at: float = typer.Option(0.5, "--at", help="Time of the event [s], 0.01..10 (the settled cruise before it is the reference)."),
          out: Path = typer.Option(Path("out/fault"), "--out", help=OUT_HELP),
          force: bool = typer.Option(False, "--force", help=FORCE_HELP),
          controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
          as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """An electrical fault at cruise demand on the detailed model: bus excursion, torque dip, recovery."""
    from turboelectric.studies.electrical_faults import AT_S_MAX, AT_S_MIN, run_fault_study

    _finite(at=at)
    if not AT_S_MIN <= at <= AT_S_MAX:
        _fail(f"--at {at:g} s is outside {AT_S_MIN:g}..{AT_S_MAX:g} s: the response is measured against the "
              f"settled cruise before the event, so the event needs at least {AT_S_MIN * 1e3:g} ms of it before")
    out = _output(out, force)
    summary = _run_study("fault", _with_controller(run_fault_study, controller), out, kind.value, at, force=force)
    if as_json:
        _echo_json(summary)
    else:
        lo, hi = summary["healthy_bus_excursion_pct"]
        typer.echo(f"{summary['kind']} at {summary['at_s']:g} s: healthy bus {lo:+.1f} / {hi:+.1f} %, motor torque dip "
                   f"{summary['motor_torque_dip_pct']:+.1f} %, fan keeps {summary['fan_power_kept_pct']:.1f} % of its "
                   f"power, healthy string carries {summary['healthy_string_share_pct']:.1f} %, recovery "
                   f"{summary['recovery_s']:.3f} s")
        typer.echo(f"written to {out}")


class TruthModel(str, Enum):
    pycycle = "pycycle"


class PycycleThermo(str, Enum):
    CEA = "CEA"
    TABULAR = "TABULAR"


@app.command()
def validate(against: TruthModel = typer.Option(..., "--against", help="The independent steady-state model."),
             points: int = typer.Option(12, "--points", help="Envelope points compared, 1..726, spread over the "
                                                            "726 (plus the cruise point of Fig. A.1)."),
             all_points: bool = typer.Option(False, "--all", help="Compare at all 726 points (hours with CEA)."),
             health: Health = typer.Option(Health.new, "--health", help=HEALTH_HELP),
             thermo: PycycleThermo = typer.Option(PycycleThermo.CEA, "--thermo",
                                                  help="pyCycle's gas: CEA equilibrium, or its faster tabular fit."),
             tailfan_speeds: int = typer.Option(2, "--tailfan-speeds",
                                                help="Tail fan (Table A.1) at every flight condition and this many "
                                                     "corrected speeds, 100 % down to 70 %; 0 skips it."),
             out: Path = typer.Option(Path("out/validate"), "--out", help=OUT_HELP),
             force: bool = typer.Option(False, "--force", help=FORCE_HELP),
             as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Our GTF and tail fan against NASA pyCycle (the paper's Table 1 and A.1 against NPSS): W, Pt, Tt at every station."""
    from turboelectric.validation.compare import run_validation_study

    from turboelectric.systems.envelope import envelope_points

    n_envelope = envelope_points()["alt_m"].size
    if not all_points and not 1 <= points <= n_envelope:
        _fail(f"--points {points} is outside 1..{n_envelope} (the envelope has {n_envelope} points; --all takes "
              "every one)")
    if tailfan_speeds < 0:
        _fail(f"--tailfan-speeds {tailfan_speeds} must be >= 0 (0 skips the tail fan)")
    out = _output(out, force)
    try:
        summary = _run_study("validate", run_validation_study, out, None if all_points else points, health.value,
                             thermo.value, tailfan_speeds=tailfan_speeds, force=force)
    except ImportError as err:  # the optional extra is not installed
        _fail(str(err))
    keep = {k: summary[k] for k in ("health", "thermo", "core", "bypass", "gas", "seconds_per_point")}
    keep["failed_points"] = len(summary["failed_points"])
    if "tailfan" in summary:
        keep["tailfan"] = {k: summary["tailfan"][k] for k in ("W_pct", "Pt_pct", "Tt_pct", "seconds_per_point")}
    if as_json:
        _echo_json(keep)
    else:
        for path in ("core", "bypass"):
            v = summary[path]
            typer.echo(f"{path}: W {v['W_pct']:.3f} %, Pt {v['Pt_pct']:.3f} %, Tt {v['Tt_pct']:.3f} % (mean |difference|)")
        if "tailfan" in keep:
            v = keep["tailfan"]
            typer.echo(f"tail fan: W {v['W_pct']:.3f} %, Pt {v['Pt_pct']:.3f} %, Tt {v['Tt_pct']:.3f} %")
        typer.echo(f"written to {out}")


@app.command()
def paper(out: Path = typer.Option(Path("out/paper"), "--out", help=OUT_HELP),
          force: bool = typer.Option(False, "--force", help=FORCE_HELP),
          health: Health = typer.Option(Health.new, "--health", help="Health of the steady envelope's engine. "
                                                                      + HEALTH_HELP),
          validate_live: int = typer.Option(0, "--validate-live",
                                            help="Add this many live pyCycle points (0..726) to the Table 1 page; "
                                                 "needs turboelectric[validate]; pyCycle solves each anew."),
          controller: Path = typer.Option(None, "--controller",
                                          help="Fly every study on this controller file instead of designing one "
                                               "(`turboelectric controller` writes it; its EGT raise must be the "
                                               "paper's 0.05).")) -> None:
    """The main job: the paper's studies on the embedded STARC-ABL, written as one report."""
    from turboelectric.studies.paper import run_paper
    from turboelectric.studies.takeoff import EGT_RAISE

    if not 0 <= validate_live <= 726:
        _fail(f"--validate-live {validate_live} is outside 0..726 (the envelope has 726 points)")
    if validate_live:
        try:
            from turboelectric.validation.pycycle_gtf import _require_pycycle

            _require_pycycle()
        except ImportError as err:
            _fail(f"--validate-live needs pyCycle: {err}")
    study = _with_controller(run_paper, controller, egt_raise_must_be=EGT_RAISE)
    out = _output(out, force)
    summary = _run_study("paper", study, out, health=health.value, force=force, validate_live=validate_live)
    typer.echo(f"report written to {out}/index.html")
    typer.echo(json.dumps(summary["headline"], indent=2))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
