"""The fleet command: `turboelectric montecarlo`, a Monte Carlo of aircraft through the FAA
takeoff, on this process or on Dask workers. Its study file (the distributions) is read
before any long computation, like every other file of the command line."""

from __future__ import annotations

from pathlib import Path

import typer

from turboelectric.cli.shell import (CONTROLLER_HELP, FORCE_HELP, OUT_HELP, SYSTEM_FILE_HELP, _echo_json, _fail,
                                     _flown, _output, _run_study, app)
from turboelectric.errors import TurboelectricError


@app.command()
def montecarlo(cases: int = typer.Option(1000, "--cases", help="Aircraft to draw and fly (1 or more)."),
               study_file: Path = typer.Option(None, "--study-file",
                                               help="The distributions (TOML): engine-to-engine scatter, wear, ISA "
                                                    "deviation, field elevation, seed and sampling; "
                                                    "--dump-study writes the default to edit."),
               dump_study: bool = typer.Option(False, "--dump-study", help="Print the default study file and exit."),
               workers: int = typer.Option(None, "--workers", help="Run on a Dask LocalCluster of this many "
                                                                   "worker processes."),
               scheduler: str = typer.Option(None, "--scheduler", help="Run on the existing Dask cluster at this "
                                                                       "address (tcp://host:port)."),
               gradient_cases: int = typer.Option(None, "--gradient-cases",
                                                  help="Converged cases differentiated by their health scalars "
                                                       "for the sensitivities, on this process (0: regression "
                                                       "only; default 32)."),
               cruise_step: bool = typer.Option(True, "--cruise-step/--no-cruise-step",
                                                help="Fly each aircraft's cruise 10 % lever step too."),
               out: Path = typer.Option(Path("out/montecarlo"), "--out", help=OUT_HELP),
               force: bool = typer.Option(False, "--force", help=FORCE_HELP),
               controller: Path = typer.Option(None, "--controller", help=CONTROLLER_HELP),
               system_file: Path = typer.Option(None, "--system-file", help=SYSTEM_FILE_HELP),
               as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON.")) -> None:
    """Probabilistic operability: CASES aircraft (each GTF its own scatter and wear, each
    aircraft its own day and field) through the FAA takeoff and a cruise 10 % lever step;
    the probability of failing each requirement with its 95 % interval, the figures'
    distributions, the worst cases, and which inputs drive them."""
    from turboelectric.studies.montecarlo import CASES_MAX, GRADIENT_CASES, GRADIENT_CASES_MAX, run_montecarlo
    from turboelectric.studies.montecarlo_inputs import dump_study_file, read_study_file

    if dump_study:
        typer.echo(dump_study_file(), nl=False)
        return
    if not 1 <= cases <= CASES_MAX:
        _fail(f"--cases {cases} is outside 1..{CASES_MAX:,}")
    if workers is not None and scheduler is not None:
        _fail("give --workers or --scheduler, not both")
    gradient_cases = GRADIENT_CASES if gradient_cases is None else gradient_cases
    if not 0 <= gradient_cases <= GRADIENT_CASES_MAX:
        _fail(f"--gradient-cases {gradient_cases} is outside 0..{GRADIENT_CASES_MAX:,}")
    if workers is not None and workers < 1:
        _fail(f"--workers {workers} is not a number of worker processes (1 or more)")
    spec = None
    if study_file is not None:
        try:
            spec = read_study_file(study_file)
        except TurboelectricError as err:
            _fail(f"--study-file: {err}")
    out = _output(out, force)
    if scheduler is not None:
        from turboelectric.studies.montecarlo_dask import check_scheduler

        try:
            check_scheduler(scheduler)
        except TurboelectricError as err:
            _fail(str(err))
    summary, notes = _run_study("montecarlo", _flown(run_montecarlo, controller=controller, system_file=system_file),
                         out, cases, spec=spec, workers=workers, scheduler=scheduler, gradient_cases=gradient_cases,
                         cruise_step=cruise_step, force=force)
    if as_json:
        _echo_json(summary, notes)
        return
    typer.echo(f"{summary.cases:,} cases, {summary.failed_cases} takeoffs did not converge; P(fail): "
               + ", ".join(f"{k} {v.p:.4f} [{v.ci95[0]:.4f}, {v.ci95[1]:.4f}]" for k, v in summary.p_fail.items()))
    if summary.t95_s is not None:
        t = summary.t95_s
        typer.echo(f"t95 p50 {t.p50:.2f} s, p99 {t.p99:.2f} s; min LPC SM p1 "
                   f"{summary.SM_LPC_min_pct.p1:.1f} %, min HPC SM p1 {summary.SM_HPC_min_pct.p1:.1f} %")
    if summary.cruise_step is not None:
        c = summary.cruise_step
        typer.echo(f"cruise step: {c.failed_cases} did not converge"
                   + (f"; rise p50 {c.rise_s.p50:.2f} s, p99 {c.rise_s.p99:.2f} s; min LPC SM p1 "
                      f"{c.SM_LPC_min_pct.p1:.1f} %, min HPC SM p1 {c.SM_HPC_min_pct.p1:.1f} %"
                      if c.rise_s is not None else ""))
    typer.echo(f"{summary.timing.fleet_wall_s:.0f} s of flying; written to {out}")
