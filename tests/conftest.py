import jax

jax.config.update("jax_enable_x64", True)

import os

# Tests compile from scratch: no persistent compilation cache shared with the user's runs.
os.environ.setdefault("TURBOELECTRIC_JAX_CACHE", "")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def system():
    """The embedded STARC-ABL default."""
    from turboelectric.api import default_system

    return default_system()


@pytest.fixture(scope="session")
def ctrl(system):
    """The controller of the STARC-ABL default with the EGT limit raised 5 % (the paper's
    handling after the end-of-life takeoff), designed once for every test that flies it
    (about 110 s on the CI machine)."""
    from turboelectric.control.design import design_controller

    return design_controller(system, egt_raise=0.05)


@pytest.fixture(scope="session")
def paper_report(system, ctrl, tmp_path_factory):
    """The main report, every stage, on the session's controller: (folder, summary). The
    mission's and the report's tests read it, so the long studies run once per session."""
    from turboelectric.studies.paper import run_paper

    out = tmp_path_factory.mktemp("paper") / "report"
    return out, run_paper(out, system=system, ctrl=ctrl, progress=False)
