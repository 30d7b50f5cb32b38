"""The design point as a record (the `design` command's and the paper's steady stage's):
here, below the api, so that a study can report it without importing the api;
`turboelectric.api` re-exports it."""

from __future__ import annotations

from turboelectric.report.records import gtf_point_record
from turboelectric.solvers.steady import solve_steady
from turboelectric.systems.defaults import default_design
from turboelectric.systems.gtf import design_inputs_of
from turboelectric.systems.gtf_design import design_inputs_as_operating_point


def design_point(system=None) -> dict:
    """The design point as a record: the designed engine solved off-design at its own inputs,
    at 100 % Nfc (its fuel flow solved for, and found equal to the design's: the record
    shows it). The speed-target solve is the one every closed-loop trim compiles, so a run
    that reports the design point compiles no program of its own for it. system: a
    STARCDesign (default the embedded one), whose GTF is reported."""
    d = default_design() if system is None else system.gtf
    p = design_inputs_of(d)
    res = solve_steady(d, design_inputs_as_operating_point(p, d), nfc_target=100.0)
    rec = gtf_point_record(res.outputs)
    rec["alt_m"], rec["mach"] = p.alt_m, p.mach
    rec["residual_norm"] = float(res.newton.residual_norm)
    return rec
