"""The commands on one operating point or one run: the design point, a steady point, an
open-loop transient from a table, and the system file (`config dump`, `config check`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from turboelectric.cli.shell import (FORCE_HELP, HEALTH_HELP, SYSTEM_FILE_HELP, USER_ERRORS, Health, System, _emit,
                                     _emit_nested, _fail, _finite, _flight_condition, _output, _system, _system_spec,
                                     app)
from turboelectric.report.progress import StageLog
from turboelectric.units import FT

SYSTEM_FILE = typer.Option(None, "--system-file", help=SYSTEM_FILE_HELP)


def _designed_point(spec, command: str) -> dict:
    """The design point of the system of a spec (None: the embedded one), designed under a
    stage log; a design that cannot close ends the command with its error line."""
    from turboelectric.api import design_point

    with StageLog(f"turboelectric {command}") as log:
        log("designing the system and solving its GTF's design point")
        try:
            return design_point(_system(spec))
        except USER_ERRORS as err:
            _fail(str(err))


@app.command()
def design(system_file: Path = SYSTEM_FILE,
           as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Design the STARC-ABL GTF (or --system-file's) at its design point and print it."""
    _emit(_designed_point(_system_spec(system_file), "design"), as_json)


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
    system_file: Path = SYSTEM_FILE,
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Solve one steady operating point of the GTF or of the STARC-ABL system.

    The point is solved wherever it is asked for; what makes it a point an engine cannot
    run at (a stall margin below zero or below the controller's floor, 10 % unless the
    system file says otherwise, T4 or EGT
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
    from turboelectric.systems.spec import SystemSpec

    spec = _system_spec(system_file)
    P_rated = 2 * (spec or SystemSpec()).strings.P_motor_rated_W
    if tailfan_power_w is not None and not 0.0 <= tailfan_power_w <= P_rated:
        _fail(f"--tailfan-power-w {tailfan_power_w:g} W is outside 0..{P_rated:g} W (two motors at their "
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
        built = None if spec is None else _system(spec)
        log(f"solving {system.value} at {alt_ft:,.0f} ft, Mach {mach:g}")
        if system is System.starc_abl:
            if nfc_pct is None:
                _fail("--system starc-abl needs --nfc-pct (both GTFs' corrected fan speed target)")
            try:
                record = starc_steady_point(alt_ft * FT, mach, nfc_pct, tailfan_power_W=tailfan_power_w,
                                            tailfan_nc_pct=tailfan_nc_pct, health1=health.value,
                                            health2=(health2 or Health.new).value, string_open=string_open,
                                            dT_isa=dt_isa, system=built)
                record["warnings"] = operability_warnings(alt_ft * FT, mach, nfc_pct,
                                                          gtfs=(("GTF1", record["GTF1"]), ("GTF2", record["GTF2"])),
                                                          tailfan=record["tailfan"], system=built)
            except USER_ERRORS as err:
                _fail(str(err))
        else:
            if (nfc_pct is None) == (wf_kg_s is None):
                _fail("give exactly one of --nfc-pct (corrected fan speed target) or --wf-kg-s (fuel flow)")
            try:
                record = steady_point(alt_m=alt_ft * FT, mach=mach, nfc_pct=nfc_pct, Wf=wf_kg_s, health=health.value,
                                      P_LP_ext=lp_extraction_w, dT_isa=dt_isa, VBV=vbv, VAFN=vafn, system=built)
                record["warnings"] = operability_warnings(alt_ft * FT, mach, record["Nfc_pct"],
                                                          gtfs=(("GTF", record),), system=built)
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
    system_file: Path = SYSTEM_FILE,
) -> None:
    from turboelectric.studies.simulate import read_inputs, simulate_to_folder

    _finite(dt=dt)
    if not inputs_csv.is_file():
        _fail(f"input table {inputs_csv} does not exist")
    if not 1e-4 <= dt <= 0.1:
        _fail(f"--dt {dt:g} s is outside 1e-4..0.1 s")
    out = _output(out, force)
    spec = _system_spec(system_file)
    try:
        system = _system(spec)
        read_inputs(inputs_csv, system)  # a bad table fails before the compile
        with StageLog("turboelectric simulate") as log:
            log("steady start and open-loop transient")
            path = simulate_to_folder(system, inputs_csv, out, dt, force=force)
    except USER_ERRORS as err:
        _fail(str(err))
    typer.echo(f"time series written to {path}")


config = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                     help="The system as a file: dump the embedded one to edit, check an edited one.")
app.add_typer(config, name="config")


@config.command("dump")
def config_dump() -> None:
    """Print the embedded STARC-ABL system as a system file (TOML, every value SI with its
    unit, range and source): turboelectric config dump > my_starc.toml."""
    from turboelectric.systems.system_file import dump_system

    typer.echo(dump_system(), nl=False)


@config.command("check")
def config_check(system_file: Path = typer.Argument(..., help="The system file to check."),
                 as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Read a system file, design its system, and list where it differs from the embedded
    one; a bad file or a design that cannot close is refused with its error line."""
    import json

    from turboelectric.systems.system_file import spec_differences

    spec = _system_spec(system_file)
    record = _designed_point(spec, "config check")
    changes = spec_differences(spec)
    if as_json:
        typer.echo(json.dumps({"differences": changes, "design_point": record}, indent=2))
        return
    typer.echo(f"{system_file}: {len(changes)} input{'s' if len(changes) != 1 else ''} differ from the embedded "
               "STARC-ABL" + (":" if changes else ""))
    for line in changes:
        typer.echo(f"  {line}")
    typer.echo(f"designed: inlet flow {record['W_kg_s']:.2f} kg/s, Fn {record['Fn_N']:,.0f} N, "
               f"TSFC {record['TSFC_kg_per_N_s']:.4g} kg/(N*s) at the design point")
