import jax

jax.config.update("jax_enable_x64", True)

import os
import shutil
import tempfile

from turboelectric import use_compilation_cache

# Tests compile from scratch: never the user's compilation cache, but one of this session
# alone, empty at its start and shared by its workers (they inherit the folder from the
# main process), so a program compiled once is loaded after a module's release_memory or
# in the other worker instead of compiled again.
_OWN_CACHE = None
if "TURBOELECTRIC_TEST_JAX_CACHE" not in os.environ:
    _OWN_CACHE = tempfile.mkdtemp(prefix="turboelectric-test-jax-")
    os.environ["TURBOELECTRIC_TEST_JAX_CACHE"] = _OWN_CACHE
os.environ["TURBOELECTRIC_JAX_CACHE"] = os.environ["TURBOELECTRIC_TEST_JAX_CACHE"]
use_compilation_cache(os.environ["TURBOELECTRIC_JAX_CACHE"])

import pytest  # noqa: E402


def pytest_unconfigure(config):
    if _OWN_CACHE is not None and not hasattr(config, "workerinput"):
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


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
