"""The study commands: the paper's studies one by one (takeoff, controller, envelope, tune,
power split, mission, electrical comparison, faults, validation) and all of them together
(`paper`). Each reads its files (system, controller, profile) before any long computation,
then runs its study inside a stage log (cli.shell._run_study)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import typer

from turboelectric.cli.shell import (CONTROLLER_HELP, FORCE_HELP, HEALTH_HELP, OUT_HELP, SYSTEM_FILE_HELP, Health,
                                     _check_egt_raise, _echo_json, _fail, _finite, _flown, _output, _run_study, app)
from turboelectric.errors import TurboelectricError

SYSTEM_FILE = typer.Option(None, "--system-file", help=SYSTEM_FILE_HELP)


class TakeoffCase(str, Enum):
    all = "all"
    mixed = "mixed"
    new = "new"
    eol = "eol"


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
            system_file: Path = SYSTEM_FILE,
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff transient: sea-level static, PLA 51 -> 80 deg at t = 1 s, closed loop."""
    from turboelectric.studies.takeoff import run_takeoff

    cases = ("mixed", "new", "eol") if health == TakeoffCase.all else (health.value,)
    _check_egt_raise(egt_raise)
    out = _output(out, force)
    summary, notes = _run_study("takeoff", _flown(run_takeoff, controller=controller, system_file=system_file, takes_egt_raise=True),
                         out, cases,
                         egt_raise=egt_raise, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        for c, s in summary.cases.items():
            typer.echo(f"{c}: t95 total {s.t95_s.total:.2f} s, GTF1 {s.t95_s.GTF1:.2f} s, "
                       f"GTF2 {s.t95_s.GTF2:.2f} s; min LPC SM {min(s.SM_LPC_min_pct.values()):.1f} %, "
                       f"min HPC SM {min(s.SM_HPC_min_pct.values()):.1f} %")
        typer.echo(f"written to {out}")


@app.command()
def controller(out: Path = typer.Option(Path("out/controller"), "--out", help=OUT_HELP),
               force: bool = typer.Option(False, "--force", help=FORCE_HELP),
               egt_raise: float = typer.Option(0.05, "--egt-raise",
                                               help="Raise the EGT limit by this fraction [-], 0..0.2 (the "
                                                    "paper's 5 % after the end-of-life takeoff)."),
               system_file: Path = SYSTEM_FILE,
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Design the controller from the plant (schedules, gains at every PWLM node, limits, the
    acceleration schedule), check every loop's margins with python-control, and save it as
    controller.toml (with its tables) for --controller."""
    from turboelectric.studies.controller import CONTROLLER_FILE, run_controller

    _check_egt_raise(egt_raise)
    out = _output(out, force)
    summary, notes = _run_study("controller", _flown(run_controller, system_file=system_file), out, egt_raise=egt_raise, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        wc = summary.crossover_rad_s
        typer.echo(f"{summary.points} nodes: GM >= {summary.GM_dB_min:.1f} dB, PM >= {summary.PM_deg_min:.1f} "
                   f"deg, crossover {wc.min:.2f} / {wc.median:.2f} / {wc.max:.2f} rad/s (min / median / max)")
        typer.echo(f"written to {out}; fly it with --controller {out / CONTROLLER_FILE}")


@app.command()
def envelope(out: Path = typer.Option(Path("out/envelope"), "--out", help=OUT_HELP),
             force: bool = typer.Option(False, "--force", help=FORCE_HELP),
             nonlinear: bool = typer.Option(True, "--nonlinear/--no-nonlinear",
                                            help="Rerun a sample of points on the nonlinear closed loop."),
             controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
             system_file: Path = SYSTEM_FILE,
             as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Envelope study: a 10 % PLA step at all 726 points on the PWLM with the designed FADEC."""
    from turboelectric.studies.envelope_response import run_envelope_study

    out = _output(out, force)
    summary, notes = _run_study("envelope", _flown(run_envelope_study, controller=controller, system_file=system_file), out,
                         nonlinear=nonlinear, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        r = summary.rise_time_s
        typer.echo(f"rise time median {r.median:.2f} s, p95 {r.p95:.2f} s, max {r.max:.2f} s; "
                   f"over 3 s: {summary.count_rise_over_3s}, over 5 s: {summary.count_rise_over_5s}; "
                   f"HPC SM below 10 %: {summary.count_SM_HPC_below_10pct}")
        typer.echo(f"written to {out}")


@app.command()
def tune(out: Path = typer.Option(Path("out/tune"), "--out", help=OUT_HELP),
         force: bool = typer.Option(False, "--force", help=FORCE_HELP),
         iterations: int = typer.Option(8, "--iterations", help="L-BFGS-B iterations, 1..50."),
         system_file: Path = SYSTEM_FILE,
         as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Tune the controller by gradient through the closed-loop takeoff (new and end-of-life
    engines): the acceleration schedule's scale and the PI gains' scaling. Writes the
    tuned controller as controller.toml, for --controller. Takes minutes."""
    from turboelectric.studies.tune import run_tune

    if not 1 <= iterations <= 50:
        _fail(f"--iterations {iterations} is outside 1..50")
    out = _output(out, force)
    summary, notes = _run_study("tune", _flown(run_tune, system_file=system_file), out, iterations=iterations, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        for k, s in (("designed", summary.designed), ("tuned", summary.tuned)):
            typer.echo(f"{k}: worst t95 {s.t95_s_max:.2f} s; min LPC / HPC / fan SM {s.SM_LPC_min_pct:.1f} / "
                       f"{s.SM_HPC_min_pct:.1f} / {s.SM_fan_min_pct:.1f} %; GM {s.GM_dB_min:.1f} dB, "
                       f"PM {s.PM_deg_min:.1f} deg; factors {dict(s.factors.items())}")
        typer.echo(f"{summary.iterations} iterations, {summary.wall_s:.0f} s; written to {out}")


@app.command()
def powersplit(out: Path = typer.Option(Path("out/powersplit"), "--out", help=OUT_HELP),
               force: bool = typer.Option(False, "--force", help=FORCE_HELP),
               controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
               system_file: Path = SYSTEM_FILE,
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Power split at cruise: sweep the tail-fan PLA with the total thrust held, TSFC of each split."""
    from turboelectric.studies.powersplit import run_powersplit

    out = _output(out, force)
    summary, notes = _run_study("powersplit", _flown(run_powersplit, controller=controller, system_file=system_file), out,
                         force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        for case, by in summary.cases.items():
            for key, v in by.items():
                o, g = v.optimum, v.gradient_optimum
                typer.echo(f"{case}, {key}: optimum tail-fan {o.tailfan_offset_deg:+.0f} deg, GTF "
                           f"{o.GTF_offset_deg:+.1f} deg, TSFC {o.TSFC_change_pct:+.2f} %, extraction "
                           f"{o.extraction_change_per_string_hp:+.0f} hp per string; baseline vs nominal "
                           f"{v.baseline_TSFC_vs_nominal_pct:+.2f} %"
                           + (f"; gradient optimum {g.tailfan_offset_deg:+.2f} deg, "
                              f"{g.TSFC_change_pct:+.3f} %" if g is not None else ""))
        typer.echo(f"written to {out}")


@app.command()
def mission(profile: Path = typer.Option(None, "--profile",
                                         help="Waypoint table (CSV: t_s [s], alt_ft [ft], mach [-], PLA_deg [deg], "
                                              "GTF_PLA_offset_deg [deg], tailfan_PLA_offset_deg [deg], phase); "
                                              "default the embedded 900 nmi mission."),
            out: Path = typer.Option(Path("out/mission"), "--out", help=OUT_HELP),
            force: bool = typer.Option(False, "--force", help=FORCE_HELP),
            controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
            system_file: Path = SYSTEM_FILE,
            as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """900 nmi mission, closed loop: nominal, deteriorated and optimized power split, flown side by side."""
    from turboelectric.studies.mission import read_waypoints, run_mission

    out = _output(out, force)
    if profile is not None:
        try:
            read_waypoints(profile)  # a bad table fails before minutes of controller design
        except TurboelectricError as err:
            _fail(str(err))
    summary, notes = _run_study("mission", _flown(run_mission, controller=controller, system_file=system_file), out, profile,
                         force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        typer.echo(f"range {summary.range_nmi:.0f} nmi in {summary.duration_s / 60:.0f} min")
        for c, s in summary.cases.items():
            v = s.limit_violations
            typer.echo(f"{c}: cruise TSFC {s.cruise_TSFC_change_pct or 0.0:+.2f} %, mean HPC SM "
                       f"{s.SM_HPC_mean_change_pct or 0.0:+.1f} %, extraction "
                       f"{s.power_extracted_mean_change_pct or 0.0:+.2f} %; min LPC SM {s.SM_LPC_min_pct:.1f} %, "
                       f"max EGT {s.EGT_max_K:.0f} K; "
                       + ("within limits" if not v else f"{len(v)} limit violations"))
        typer.echo(f"written to {out}")


@app.command("electrical-compare")
def electrical_compare(out: Path = typer.Option(Path("out/electrical-compare"), "--out",
                                                help=OUT_HELP),
                       force: bool = typer.Option(False, "--force", help=FORCE_HELP),
                       controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
                       system_file: Path = SYSTEM_FILE,
                       as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """FAA takeoff through both electrical models (power flow and detailed): Fig. 13's differences."""
    from turboelectric.studies.electrical_compare import QUANTITIES, run_electrical_compare

    out = _output(out, force)
    summary, notes = _run_study("electrical-compare", _flown(run_electrical_compare, controller=controller, system_file=system_file),
                         out, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        for q in QUANTITIES:
            d = getattr(summary, q)
            typer.echo(f"{q}: transient {d.max_transient_diff_pct:.2f} %, steady "
                       f"{d.steady_diff_pct:+.2f} % (paper: within 3 % / 1 %)")
        typer.echo(f"detailed model: {summary.simulated_s:.1f} s simulated in "
                   f"{summary.detailed_wall_with_compile_s:.1f} s (compile included)")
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
          system_file: Path = SYSTEM_FILE,
          as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """An electrical fault at cruise demand on the detailed model: bus excursion, torque dip, recovery."""
    from turboelectric.studies.electrical_faults import AT_S_MAX, AT_S_MIN, run_fault_study

    _finite(at=at)
    if not AT_S_MIN <= at <= AT_S_MAX:
        _fail(f"--at {at:g} s is outside {AT_S_MIN:g}..{AT_S_MAX:g} s: the response is measured against the "
              f"settled cruise before the event, so the event needs at least {AT_S_MIN * 1e3:g} ms of it before")
    out = _output(out, force)
    summary, notes = _run_study("fault", _flown(run_fault_study, controller=controller, system_file=system_file), out, kind.value, at,
                         force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        lo, hi = summary.healthy_bus_excursion_pct
        typer.echo(f"{summary.kind} at {summary.at_s:g} s: healthy bus {lo:+.1f} / {hi:+.1f} %, motor torque dip "
                   f"{summary.motor_torque_dip_pct:+.1f} %, fan keeps {summary.fan_power_kept_pct:.1f} % of its "
                   f"power, healthy string carries {summary.healthy_string_share_pct:.1f} %, recovery "
                   f"{summary.recovery_s:.3f} s")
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
             system_file: Path = SYSTEM_FILE,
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
        summary, notes = _run_study("validate", _flown(run_validation_study, system_file=system_file), out,
                             None if all_points else points, health.value, thermo.value,
                             tailfan_speeds=tailfan_speeds, force=force)
    except ImportError as err:  # the optional extra is not installed
        _fail(str(err))
    keep = {k: getattr(summary, k) for k in ("health", "thermo", "core", "bypass", "gas", "seconds_per_point")}
    keep["failed_points"] = len(summary.failed_points)
    tf = summary.tailfan
    if tf is not None:
        keep["tailfan"] = {"W_pct": tf.W_pct, "Pt_pct": tf.Pt_pct, "Tt_pct": tf.Tt_pct,
                           "seconds_per_point": tf.seconds_per_point}
    if as_json:
        _echo_json(keep)
    else:
        for path, v in (("core", summary.core), ("bypass", summary.bypass)):
            typer.echo(f"{path}: W {v.W_pct:.3f} %, Pt {v.Pt_pct:.3f} %, Tt {v.Tt_pct:.3f} % (mean |difference|)")
        if tf is not None:
            typer.echo(f"tail fan: W {tf.W_pct:.3f} %, Pt {tf.Pt_pct:.3f} %, Tt {tf.Tt_pct:.3f} %")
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
                                               "paper's 0.05)."),
          system_file: Path = SYSTEM_FILE) -> None:
    """The main job: the paper's studies on the embedded STARC-ABL (or --system-file's), written as one report."""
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
    study = _flown(run_paper, controller=controller, system_file=system_file, egt_raise_must_be=EGT_RAISE)
    out = _output(out, force)
    summary, notes = _run_study("paper", study, out, health=health.value, force=force, validate_live=validate_live)
    typer.echo(f"report written to {out}/index.html")
    _echo_json(summary.headline)
