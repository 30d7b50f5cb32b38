"""What every study does before its own work, written once: check the output folder, take
the system (the embedded one unless given), design the controller on it unless one is
given, with the EGT limit raised as the paper's later studies fly it, and name the
progress callback. A study started alone (`turboelectric envelope`) and the same study
started by the paper's run get the same system and the same controller this way, and so
the same figures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from turboelectric.control import design
from turboelectric.control.design import ControllerDesign
from turboelectric.report.writer import check_output
from turboelectric.systems.defaults import default_system
from turboelectric.systems.starc_abl import STARCDesign

__all__ = ["EGT_RAISE", "StudySetup", "study_setup"]

EGT_RAISE = 0.05  # [P §V.B.1]: the EGT limit raised 5 % after the end-of-life takeoff


@dataclass(frozen=True)
class StudySetup:
    """What a study runs on: its checked output folder, the system, the controller and the
    progress callback (never None)."""

    out: Path
    system: STARCDesign
    ctrl: ControllerDesign | None
    say: Callable[[str], None]


def study_setup(out, *, system=None, ctrl=None, egt_raise: float = EGT_RAISE, progress=None,
                force: bool = False) -> StudySetup:
    """The setup (module notes). The output folder is checked first, so that a folder the
    run may not replace is refused before minutes of controller design."""
    out = check_output(out, force=force)
    say = progress or (lambda s: None)
    system = default_system() if system is None else system
    if ctrl is None:
        # through its module: whoever replaces control.design.design_controller (a test, a
        # user's own design) replaces it for every study
        ctrl = design.design_controller(system, egt_raise=egt_raise, progress=say)
    return StudySetup(out=out, system=system, ctrl=ctrl, say=say)
