"""The load-levelling command: `turboelectric hybrid`, the FAA takeoff with and without a
battery on each DC bus, the sweep over the packs' power and every run's energy balance
(studies.hybrid)."""

from __future__ import annotations

from pathlib import Path

import typer

from turboelectric.cli.shell import (CONTROLLER_HELP, FORCE_HELP, OUT_HELP, SYSTEM_FILE_HELP, _echo_json, _fail,
                                     _finite, _flown, _output, _run_study, _system_spec, app)


@app.command()
def hybrid(battery_kwh: float = typer.Option(None, "--battery-kwh",
                                             help="Usable energy of the pack on each DC bus [kWh], above 0 "
                                                  "(default: the system file's [battery] energy_kWh)."),
           battery_kw: float = typer.Option(None, "--battery-kw",
                                            help="Power the pack on each bus sustains at its lowest SOC [kW], "
                                                 "above 0 (default: the system file's [battery] power_kW)."),
           sweep_kw: str = typer.Option("0,100,250,500,1000", "--sweep-kw",
                                        help="Pack powers per bus for the sweep [kW], comma separated (0: no "
                                             "pack); each at --battery-kwh."),
           mission: bool = typer.Option(True, "--mission/--no-mission",
                                        help="Fly the mission's nominal case with and without the packs too."),
           mission_profile: Path = typer.Option(None, "--mission-profile",
                                                help="The mission's waypoint table (CSV, the columns of "
                                                     "`turboelectric mission --profile`); default the 900 nmi one."),
           faults: bool = typer.Option(True, "--faults/--no-faults",
                                       help="Fly the cruise's string open and generator trip on the detailed "
                                            "model with and without the packs too."),
           pybamm: bool = typer.Option(True, "--pybamm/--no-pybamm",
                                       help="Check the cell model against PyBaMM's where PyBaMM is installed."),
           split: bool = typer.Option(True, "--split/--no-split",
                                      help="Optimize the split between packs and generators over the takeoff by "
                                           "gradient through the closed loop, and fly it (minutes)."),
           split_iterations: int = typer.Option(25, "--split-iterations", min=1, max=50,
                                                help="L-BFGS-B iterations of the split's optimization."),
           out: Path = typer.Option(Path("out/hybrid"), "--out", help=OUT_HELP),
           force: bool = typer.Option(False, "--force", help=FORCE_HELP),
           controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
           system_file: Path = typer.Option(None, "--system-file", help=SYSTEM_FILE_HELP),
           as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Load levelling: the FAA takeoff (new and end-of-life engines) with and without a
    battery on each DC bus under the energy management's rule, the smallest pack that
    meets t95 < 3 s with 10 % stall margins, and every run's energy balance. The cell, its
    thermal path, SOC window and converter are the system file's [battery] section's (the
    embedded Samsung INR18650-30Q pack without one)."""
    # the study's modules load JAX: imported when the command runs, so --help stays quick
    from turboelectric.electrical.battery import BatteryInputs
    from turboelectric.studies.hybrid import run_hybrid

    spec = _system_spec(system_file)
    cell = BatteryInputs() if spec is None else spec.battery
    if battery_kwh is None and battery_kw is None and cell.energy_kWh == 0.0 and cell.power_kW == 0.0:
        _fail("give the packs' size: --battery-kwh and --battery-kw, or a [battery] section with energy_kWh and "
              "power_kW in the --system-file")
    sizes = [("--battery-kwh", battery_kwh, "[battery] energy_kWh", cell.energy_kWh),
             ("--battery-kw", battery_kw, "[battery] power_kW", cell.power_kW)]
    for option, given, key, from_file in sizes:
        name, v = (option, given) if given is not None else (f"{key} of {system_file}", from_file)
        _finite(**{option.strip("-").replace("-", "_"): v})
        if v <= 0.0:
            _fail(f"{name} {v:g} must be above 0 (the run without packs is flown beside)")
    battery_kwh = cell.energy_kWh if battery_kwh is None else battery_kwh
    battery_kw = cell.power_kW if battery_kw is None else battery_kw
    if mission_profile is not None and not mission:
        _fail("--mission-profile is for the mission, which --no-mission leaves out")
    try:
        sweep = tuple(float(k) for k in sweep_kw.split(",") if k.strip())
    except ValueError:
        _fail(f"--sweep-kw {sweep_kw!r} is not a comma-separated list of powers [kW]")
    if not sweep or any(not (k >= 0.0 and k < float("inf")) for k in sweep):
        _fail(f"--sweep-kw {sweep_kw!r}: each power must be finite and 0 or more")
    out = _output(out, force)
    summary, notes = _run_study("hybrid", _flown(run_hybrid, controller=controller, system_file=system_file), out,
                         battery_kwh=battery_kwh, battery_kw=battery_kw, cell_inputs=cell, sweep_kw=sweep, mission=mission,
                         mission_profile=mission_profile, faults=faults, pybamm=pybamm, split=split,
                         split_iterations=split_iterations, force=force)
    if as_json:
        _echo_json(summary, notes)
    else:
        for name, s in summary.takeoff.items():
            typer.echo(f"{name}: t95 {s.t95_s:.3f} s, min LPC SM {s.SM_LPC_min_pct:.1f} %, min HPC SM "
                       f"{s.SM_HPC_min_pct:.1f} %, peak EGT {s.EGT_max_K:.1f} K")
        r = summary.split
        if r is not None:
            typer.echo("optimized split: ramp factors at Nfc " + ", ".join(
                f"{k:g} %: {f:.2f}" for k, f in zip(r.knots_Nfc_pct, r.ramp_factor, strict=True)))
        sp = summary.smallest_pack
        typer.echo("smallest pack meeting t95 < 3 s and SM >= 10 %: " + (
            "none in the sweep" if sp.kW is None else f"{sp.kWh:g} kWh / {sp.kW:g} kW per bus"))
        m = summary.mission
        if m is not None:
            f = m.fuel_burned_kg
            typer.echo(f"mission: fuel {f.without_battery:.1f} kg without packs, {f.with_battery:.1f} kg with; "
                       f"net with the packs' mass {m.net_fuel_effect_pct:+.2f} %; SOC {m.SOC.start:.3f} -> "
                       f"{m.SOC.end:.3f}")
        for kind, r in (summary.faults or {}).items():
            typer.echo(f"{kind}: fan keeps {r.without_battery.fan_power_kept_pct:.1f} % without packs, "
                       f"{r.with_battery.fan_power_kept_pct:.1f} % with, for about "
                       f"{r.with_battery.ride_through_s / 60:.1f} min")
        typer.echo(f"energy balance: largest relative residual {summary.energy_balance_rel_err:.1e}")
        typer.echo(f"written to {out}")
