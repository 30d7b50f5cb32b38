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


# Where the suite's time goes is mostly XLA compilation: with TURBOELECTRIC_TEST_COMPILE_LOG
# set to a folder, each worker appends one line per compilation and per cache load (test,
# program, seconds) to its own file there, to find the tests that compile a program another
# test already compiled in a slightly different form (tools/compile_log.py sums them).
_COMPILE_LOG = os.environ.get("TURBOELECTRIC_TEST_COMPILE_LOG")
_current_test = ["(collection)"]
_loaded = [False]
if _COMPILE_LOG:
    import jax.monitoring

    os.makedirs(_COMPILE_LOG, exist_ok=True)

    def _log_compile(event, seconds, **kwargs):
        # JAX times a backend compilation around its cache lookup: a hit reports its
        # retrieval first, then the same "compile" event, which is then a load
        if event == "/jax/compilation_cache/cache_retrieval_time_sec":
            _loaded[0] = True
        elif event == "/jax/core/compile/backend_compile_duration":
            kind = "load" if _loaded[0] else "compile"
            _loaded[0] = False
            worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
            with open(os.path.join(_COMPILE_LOG, f"{worker}.tsv"), "a") as log:
                log.write(f"{_current_test[0]}\t{kind}\t{kwargs.get('fun_name', '?')}\t{seconds:.3f}\n")

    jax.monitoring.register_event_duration_secs_listener(_log_compile)

    @pytest.hookimpl(tryfirst=True)
    def pytest_runtest_setup(item):
        _current_test[0] = item.nodeid


@pytest.fixture(scope="session")
def system():
    """The embedded STARC-ABL default."""
    from turboelectric.api import default_system

    return default_system()


@pytest.fixture(scope="session")
def ctrl(system, tmp_path_factory):
    """The controller of the STARC-ABL default with the EGT limit raised 5 % (the paper's
    handling after the end-of-life takeoff), designed once for every test that flies it.

    Once per session, not per worker: the first worker to ask designs it, holding a lock,
    and leaves its tables in the folder the session's workers share; a worker that asks
    later waits for the lock and loads them (`load_tables`, every array to the bit,
    tests/test_tuning.py). Waiting costs it no more than designing its own would, and
    leaves the designer both cores."""
    import fcntl

    from turboelectric.control.controller_tables import load_tables, save_tables, system_fingerprint
    from turboelectric.control.design import design_controller

    shared = tmp_path_factory.getbasetemp()
    if "PYTEST_XDIST_WORKER" in os.environ:
        shared = shared.parent  # pytest-xdist gives each worker a folder in the session's
    tables = shared / "session-controller.npz"
    fingerprint = system_fingerprint(system)
    with open(shared / "session-controller.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also by a failed design
        if tables.exists():
            return load_tables(tables, fingerprint)
        designed = design_controller(system, egt_raise=0.05)
        save_tables(tables, designed, fingerprint, 0.05)  # atomic: never seen half written
        return designed


@pytest.fixture(scope="session")
def paper_report(system, ctrl, tmp_path_factory):
    """The main report, every stage, on the session's controller: (folder, summary). The
    mission's and the report's tests read it, so the long studies run once per session."""
    from turboelectric.studies.paper import run_paper

    out = tmp_path_factory.mktemp("paper") / "report"
    return out, run_paper(out, system=system, ctrl=ctrl, progress=False)
