"""The `turboelectric` command line: a thin shell over the Python API.

Every command maps to one or two API calls; a bad argument or a failed solve prints a
one-line `error: ...` on stderr and exits with status 2.
"""

from __future__ import annotations

import json
import sys
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from turboelectric.report import writer

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Dynamic simulation and control design of turboelectric propulsion (NASA STARC-ABL).")

FT = 0.3048


@app.callback()
def _setup() -> None:
    """Keep compiled programs between runs and between a run's stages: a first solve
    compiles for tens of seconds. TURBOELECTRIC_JAX_CACHE names the folder (empty: none)."""
    import os

    from turboelectric import use_compilation_cache

    cache = os.environ.get("TURBOELECTRIC_JAX_CACHE", os.path.expanduser("~/.cache/turboelectric/jax"))
    if cache:
        use_compilation_cache(cache)


class Health(str, Enum):
    new = "new"
    eol = "eol"


class System(str, Enum):
    gtf = "gtf"
    starc_abl = "starc-abl"


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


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

    _emit(design_point(), as_json)


@app.command()
def steady(
    alt_ft: float = typer.Option(..., "--alt-ft", help="Pressure altitude [ft]."),
    mach: float = typer.Option(..., "--mach", help="Flight Mach number [-]."),
    nfc_pct: Optional[float] = typer.Option(None, "--nfc-pct", help="Corrected fan speed target [% of design]."),
    wf_kg_s: Optional[float] = typer.Option(None, "--wf-kg-s", help="Fuel flow [kg/s] instead of a speed target."),
    health: Health = typer.Option(Health.new, "--health", help="Engine health."),
    lp_extraction_w: Optional[float] = typer.Option(None, "--lp-extraction-w", help="LP generator power [W] (default: baseline rule)."),
    dt_isa: float = typer.Option(0.0, "--dt-isa", help="ISA temperature deviation [K]."),
    vbv: Optional[float] = typer.Option(None, "--vbv", help="VBV bleed fraction [-] (default: baseline rule)."),
    vafn: Optional[float] = typer.Option(None, "--vafn", help="VAFN area ratio [-] (default: baseline rule)."),
    system: System = typer.Option(System.gtf, "--system", help="One GTF, or the whole STARC-ABL system."),
    health2: Health = typer.Option(Health.new, "--health2", help="Health of GTF2 (--system starc-abl)."),
    tailfan_power_w: Optional[float] = typer.Option(None, "--tailfan-power-w", help="Tail-fan motor shaft power [W] (starc-abl; default: baseline rule)."),
    tailfan_nc_pct: Optional[float] = typer.Option(None, "--tailfan-nc-pct", help="Tail-fan corrected speed [%] (starc-abl)."),
    string_open: Optional[int] = typer.Option(None, "--string-open", help="Open string 1 or 2 (starc-abl fault)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Solve one steady operating point of the GTF or of the STARC-ABL system."""
    from turboelectric.api import starc_steady_point, steady_point

    if system is System.starc_abl:
        if nfc_pct is None:
            _fail("--system starc-abl needs --nfc-pct (both GTFs' corrected fan speed target)")
        try:
            record = starc_steady_point(alt_ft * FT, mach, nfc_pct, tailfan_power_W=tailfan_power_w,
                                        tailfan_nc_pct=tailfan_nc_pct, health1=health.value, health2=health2.value,
                                        string_open=string_open, dT_isa=dt_isa)
        except (ValueError, RuntimeError) as err:
            _fail(str(err))
        _emit(record, True) if as_json else _emit_nested(record)
        return
    if (nfc_pct is None) == (wf_kg_s is None):
        _fail("give exactly one of --nfc-pct (corrected fan speed target) or --wf-kg-s (fuel flow)")
    try:
        record = steady_point(alt_m=alt_ft * FT, mach=mach, nfc_pct=nfc_pct, Wf=wf_kg_s, health=health.value,
                              P_LP_ext=lp_extraction_w, dT_isa=dt_isa, VBV=vbv, VAFN=vafn)
    except (ValueError, RuntimeError) as err:
        _fail(str(err))
    _emit(record, as_json)


@app.command()
def simulate(
    inputs_csv: Path = typer.Argument(..., help="Input table: t_s plus input columns (see studies/simulate.py)."),
    out: Path = typer.Option(..., "--out", help="Output folder (written atomically)."),
    dt: float = typer.Option(0.015, "--dt", help="Fixed step [s]."),
) -> None:
    """Open-loop transient of the STARC-ABL system from a table of inputs."""
    from turboelectric.api import default_system
    from turboelectric.studies.simulate import simulate_to_folder

    if not inputs_csv.is_file():
        _fail(f"input table {inputs_csv} does not exist")
    if not 1e-4 <= dt <= 0.1:
        _fail(f"step --dt {dt:g} s is outside 1e-4..0.1 s")
    try:
        path = simulate_to_folder(default_system(), inputs_csv, out, dt)
    except (ValueError, RuntimeError) as err:
        _fail(str(err))
    typer.echo(f"time series written to {path}")


class TakeoffCase(str, Enum):
    all = "all"
    mixed = "mixed"
    new = "new"
    eol = "eol"


def _run_study(study, *args, **kwargs) -> dict:
    """Run a study function that designs the controller and reports its stages through
    `progress`, behind a spinner; a ValueError or RuntimeError ends the command with its
    message."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    try:
        with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                      transient=True) as bar:
            task = bar.add_task("designing the controller", total=None)
            return study(*args, progress=lambda s: bar.update(task, description=s), **kwargs)
    except (ValueError, RuntimeError) as err:
        _fail(str(err))


def _echo_json(summary: dict) -> None:
    typer.echo(json.dumps(writer.jsonable(summary), indent=2, allow_nan=False))


@app.command()
def takeoff(out: Path = typer.Option(Path("out/takeoff"), "--out", help="Result folder (replaced atomically)."),
            health: TakeoffCase = typer.Option(TakeoffCase.all, "--health",
                                               help="mixed: GTF1 new, GTF2 end of life (paper Fig. 12); "
                                                    "new; eol; all three."),
            egt_raise: float = typer.Option(0.05, "--egt-raise",
                                            help="Raise the EGT limit by this fraction (the paper's 5 % after "
                                                 "the end-of-life takeoff; the findings rerun without it)."),
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff transient: sea-level static, PLA 51 -> 80 deg at t = 1 s, closed loop."""
    from turboelectric.studies.takeoff import run_takeoff

    cases = ("mixed", "new", "eol") if health == TakeoffCase.all else (health.value,)
    if not 0.0 <= egt_raise <= 0.2:
        _fail(f"--egt-raise {egt_raise:g} is outside 0..0.2")
    summary = _run_study(run_takeoff, out, cases, egt_raise=egt_raise)
    if as_json:
        _echo_json(summary)
    else:
        for c, s in summary["cases"].items():
            typer.echo(f"{c}: t95 total {s['t95_s']['total']:.2f} s, GTF1 {s['t95_s']['GTF1']:.2f} s, "
                       f"GTF2 {s['t95_s']['GTF2']:.2f} s; min LPC SM {min(s['SM_LPC_min_pct'].values()):.1f} %, "
                       f"min HPC SM {min(s['SM_HPC_min_pct'].values()):.1f} %")
        typer.echo(f"written to {out}")


@app.command()
def envelope(out: Path = typer.Option(Path("out/envelope"), "--out", help="Result folder (replaced atomically)."),
             nonlinear: bool = typer.Option(True, "--nonlinear/--no-nonlinear",
                                            help="Rerun a sample of points on the nonlinear closed loop."),
             as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Envelope study: a 10 % PLA step at all 726 points on the PWLM with the designed FADEC."""
    from turboelectric.studies.envelope_response import run_envelope_study

    summary = _run_study(run_envelope_study, out, nonlinear=nonlinear)
    if as_json:
        _echo_json(summary)
    else:
        r = summary["rise_time_s"]
        typer.echo(f"rise time median {r['median']:.2f} s, p95 {r['p95']:.2f} s, max {r['max']:.2f} s; "
                   f"over 3 s: {summary['count_rise_over_3s']}, over 5 s: {summary['count_rise_over_5s']}; "
                   f"HPC SM below 10 %: {summary['count_SM_HPC_below_10pct']}")
        typer.echo(f"written to {out}")


@app.command()
def powersplit(out: Path = typer.Option(Path("out/powersplit"), "--out", help="Result folder (replaced atomically)."),
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Power split at cruise: sweep the tail-fan PLA with the total thrust held, TSFC of each split."""
    from turboelectric.studies.powersplit import run_powersplit

    summary = _run_study(run_powersplit, out)
    if as_json:
        _echo_json(summary)
    else:
        for case, by in summary["cases"].items():
            for key, v in by.items():
                o = v["optimum"]
                typer.echo(f"{case}, {key}: optimum tail-fan {o['tailfan_offset_deg']:+.0f} deg, GTF "
                           f"{o['gtf_offset_deg']:+.1f} deg, TSFC {o['TSFC_change_pct']:+.2f} %, extraction "
                           f"{o['extraction_change_per_string_hp']:+.0f} hp per string; baseline vs nominal "
                           f"{v['baseline_TSFC_vs_nominal_pct']:+.2f} %"
                           + (f"; gradient optimum {v['gradient_optimum']['tailfan_offset_deg']:+.2f} deg, "
                              f"{v['gradient_optimum']['TSFC_change_pct']:+.3f} %" if "gradient_optimum" in v else ""))
        typer.echo(f"written to {out}")


@app.command()
def mission(profile: Path = typer.Option(None, "--profile",
                                         help="Waypoint table (CSV: t_s, alt_ft, mach, pla_deg, pla_offset_gtf_deg, "
                                              "pla_offset_tailfan_deg, phase); default the embedded 900 nmi mission."),
            out: Path = typer.Option(Path("out/mission"), "--out", help="Result folder (replaced atomically)."),
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """900 nmi mission, closed loop: nominal, deteriorated and optimized power split, flown side by side."""
    from turboelectric.studies.mission import read_waypoints, run_mission

    if profile is not None:
        try:
            read_waypoints(profile)  # a bad table fails before minutes of controller design
        except ValueError as err:
            _fail(str(err))
    summary = _run_study(run_mission, out, profile)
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
                                                help="Result folder (replaced atomically)."),
                       as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff through both electrical models (power flow and detailed): Fig. 13's differences."""
    from turboelectric.studies.electrical_compare import QUANTITIES, run_electrical_compare

    summary = _run_study(run_electrical_compare, out)
    if as_json:
        _echo_json(summary)
    else:
        for q in QUANTITIES:
            typer.echo(f"{q}: transient {summary[q]['max_transient_diff_pct']:.2f} %, steady "
                       f"{summary[q]['steady_diff_pct']:+.2f} % (paper: within 3 % / 1 %)")
        typer.echo(f"detailed model: {summary['simulated_s']:.1f} s simulated in "
                   f"{summary['detailed_wall_s_with_compile']:.1f} s (compile included)")
        typer.echo(f"written to {out}")


class FaultKind(str, Enum):
    generator_trip = "generator-trip"
    string_open = "string-open"
    dc_short_limited = "dc-short-limited"


@app.command()
def fault(kind: FaultKind = typer.Option(..., "--kind", help="The event on string 1."),
          at: float = typer.Option(0.5, "--at",
                                   help="Time of the event in seconds, 0..10 (the cruise point is settled first)."),
          out: Path = typer.Option(Path("out/fault"), "--out", help="Result folder (replaced atomically)."),
          as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """An electrical fault at cruise demand on the detailed model: bus excursion, torque dip, recovery."""
    from turboelectric.studies.electrical_faults import run_fault_study

    if not (0.0 < at <= 10.0):
        _fail(f"--at {at:g} s is outside 0..10 s")
    summary = _run_study(run_fault_study, out, kind.value, at)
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
             points: int = typer.Option(12, "--points", help="Envelope points compared, spread over the 726 "
                                                            "(plus the cruise point of Fig. A.1)."),
             all_points: bool = typer.Option(False, "--all", help="Compare at all 726 points (hours with CEA)."),
             health: Health = typer.Option(Health.new, "--health"),
             thermo: PycycleThermo = typer.Option(PycycleThermo.CEA, "--thermo",
                                                  help="pyCycle's gas: CEA equilibrium, or its faster tabular fit."),
             tailfan_speeds: int = typer.Option(2, "--tailfan-speeds",
                                                help="Tail fan (Table A.1) at every flight condition and this many "
                                                     "corrected speeds, 100 % down to 70 %; 0 skips it."),
             out: Path = typer.Option(Path("out/validate"), "--out", help="Result folder (replaced atomically)."),
             as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Our GTF and tail fan against NASA pyCycle (the paper's Table 1 and A.1 against NPSS): W, Pt, Tt at every station."""
    from turboelectric.validation.compare import run_validation_study

    if not all_points and points < 1:
        _fail(f"--points {points} must be at least 1")
    try:
        summary = _run_study(run_validation_study, out, None if all_points else points, health.value, thermo.value,
                             tailfan_speeds=tailfan_speeds)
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
def paper(out: Path = typer.Option(Path("out/paper"), "--out", help="Report folder (replaced atomically)."),
          health: Health = typer.Option(Health.new, "--health")) -> None:
    """The main job: the paper's studies on the embedded STARC-ABL, written as one report."""
    from turboelectric.studies.paper import run_paper

    try:
        summary = run_paper(out, health=health.value)
    except (ValueError, RuntimeError) as err:
        _fail(str(err))
    typer.echo(f"report written to {out}/index.html")
    typer.echo(json.dumps(summary["headline"], indent=2))


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
