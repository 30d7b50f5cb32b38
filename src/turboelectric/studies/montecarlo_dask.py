"""The fleet's blocks spread over Dask workers (`dask.distributed`): a LocalCluster of N
worker processes on this machine, or an existing cluster by its scheduler's address (a
Slurm or Kubernetes deployment through dask-jobqueue or dask-kubernetes works unchanged:
it is only an address here).

A task is a run of whole blocks (`studies.montecarlo_fleet`: a case's results depend on
the block it is flown in, never on the task), so any split gives the single process's
results to the last bit (on workers of the same CPU and build: the last bits of floating
point differ between instruction sets). The system, the controller and the nominal trims are
tasks of their own, computed once on a worker and fetched by the others (not scattered:
scattered data a killed worker held cannot be recovered, a task's result can be computed
again). Before the first block, where there is a compiled-program cache on disk (the one
this process uses, which the command sets from TURBOELECTRIC_JAX_CACHE; shared by workers
on one file system), each of a block's programs is compiled by one worker
(`montecarlo_fleet.prepare_programs`), the programs on different workers side by side,
while this process solves the nominal trims: every other worker then loads it from that
cache instead of compiling it too. A worker that dies loses its running task; Dask hands
that task to another worker, and its blocks are counted once because the results are
gathered by task, not appended as they arrive.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable

import jax
import numpy as np

from turboelectric import use_compilation_cache
from turboelectric.errors import InputError
from turboelectric.report.writer import release_memory
from turboelectric.studies.montecarlo_fleet import BLOCK, PROGRAMS, Nominal, fly_blocks, prepare_programs
from turboelectric.studies.montecarlo_inputs import FleetSamples

__all__ = ["BLOCKS_PER_TASK", "CONNECT_TIMEOUT_S", "ClusterError", "check_scheduler", "fly_on_cluster"]

# Blocks per task: a few seconds of work each, so that a lost worker costs little and the
# progress moves, while the per-task overhead (shipping samples, one result) stays small.
BLOCKS_PER_TASK = 4
CONNECT_TIMEOUT_S = 30


class ClusterError(InputError):
    """The Dask cluster given could not run the fleet: no scheduler at its address, or a
    task that killed every worker it was given (the workers' memory, say)."""


def _use(cache: str | None) -> None:
    if cache and jax.config.jax_compilation_cache_dir != cache:
        use_compilation_cache(cache)


def _release_if_alone() -> None:
    """Release what compiling left (`report.writer.release_memory`; kept programs outlive
    it) where this worker runs one task at a time: a cache cleared under another thread's
    tracing would only cost it, never help."""
    from distributed import get_worker  # noqa: PLC0415 (only on a worker)

    if getattr(get_worker(), "nthreads", 1) == 1:
        release_memory()


def _prepare(system, ctrl, program: str, cache: str | None) -> str:
    """Compile one program for the blocks (module notes); a failure here only costs speed
    (each block's worker then compiles for itself), so it is the task's answer, not an
    error that would fail every block."""
    _use(cache)
    try:
        prepare_programs(system, ctrl, program)
    except Exception as err:  # noqa: BLE001  (the blocks compile it themselves, and say what fails)
        return f"{program}: not prepared ({type(err).__name__}: {err})"
    _release_if_alone()
    return program


_FIRST_TASK = [True]


def _task(system, ctrl, nominal: Nominal, part: FleetSamples, first_case: int, cache: str | None,
          compiled: list) -> dict:
    """The blocks of `part`; `compiled`: the programs prepared (their tasks' results), so
    that no block starts before they are in the cache."""
    _use(cache)
    cols = fly_blocks(system, ctrl, nominal, part, range(-(-part.n // BLOCK)))
    cols["case"] = cols["case"] + first_case
    if _FIRST_TASK[0]:  # this worker's first blocks traced and loaded the programs another compiled
        _FIRST_TASK[0] = False
        _release_if_alone()
    return cols


def _placed(where: list, i: int) -> dict:
    """Where the i-th program is compiled: on the i-th worker known (round the list), any
    other allowed should that one be lost; unplaced while no worker has joined yet (a
    cluster still scaling up)."""
    return {"workers": [where[i % len(where)]], "allow_other_workers": True} if where else {}


def _client(where, scheduler: str | None):
    """A Client of a LocalCluster or of the scheduler at its address; ClusterError where
    none answers."""
    from dask.distributed import Client  # noqa: PLC0415 (only for a cluster run)

    try:
        return Client(where, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        raise ClusterError(f"--scheduler {scheduler}: no Dask scheduler answers there ({err})") from None


def check_scheduler(scheduler: str) -> None:
    """Refuse (ClusterError) an address no Dask scheduler answers at: before minutes of
    controller design, not after."""
    _client(scheduler, scheduler).close()


def _shared(value):
    return value


def fly_on_cluster(system, ctrl, nominal: Nominal | Callable[[], Nominal], samples: FleetSamples, *,
                   workers: int | None = None, scheduler: str | None = None, blocks_per_task: int = BLOCKS_PER_TASK,
                   progress=None) -> dict:
    """Every case's figures (as `fly_blocks` gives them, in the order of `samples`), flown on a
    LocalCluster of `workers` processes or on the cluster at `scheduler`; progress(cases
    done) as tasks finish. nominal: the Nominal trims, or a function that solves them
    (called once the workers are compiling, module notes)."""
    from dask.distributed import LocalCluster, as_completed  # noqa: PLC0415 (only for a cluster run)
    from distributed.scheduler import KilledWorker  # noqa: PLC0415 (as above)

    if (workers is None) == (scheduler is None):
        raise InputError("give either a number of workers or a scheduler address")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"--workers {workers!r} is not a whole number of worker processes (1 or more)")

    # the folder this process compiles into (the command sets it from TURBOELECTRIC_JAX_CACHE
    # or its default), for the workers to share
    cache = jax.config.jax_compilation_cache_dir
    step = BLOCK * int(blocks_per_task)
    starts = list(range(0, samples.n, step))
    cluster = None
    if workers is not None:
        # one thread per worker: each worker's XLA already uses the cores it is given
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        with _client(cluster if cluster is not None else scheduler, scheduler) as client:
            # keys of this run alone: a shared cluster takes a known key for the same task
            run = uuid.uuid4().hex[:12]
            # the inputs every task shares, as tasks of their own rather than scattered: a
            # worker killed with them in its memory takes data the scheduler can compute
            # again (it cannot recover scattered data, and every task needing it fails)
            sys_f, ctrl_f = (client.submit(_shared, v, key=f"montecarlo-{run}-{name}", pure=False)
                             for name, v in (("system", system), ("controller", ctrl)))
            # each program on its own worker where there are several; without a cache on
            # disk no worker could load another's, and each compiles its own at once
            where = sorted(client.scheduler_info()["workers"])
            compiled = [client.submit(_prepare, sys_f, ctrl_f, program, cache, pure=False,
                                      key=f"montecarlo-{run}-compile-{program}", **_placed(where, i))
                        for i, program in enumerate(PROGRAMS)] if cache else []
            if callable(nominal):
                nominal = nominal()
                # this process flies nothing: the programs of the design and of the
                # nominal trims only take memory from the workers from here on
                release_memory()
            nom_f = client.submit(_shared, nominal, key=f"montecarlo-{run}-nominal", pure=False)
            futures = {client.submit(_task, sys_f, ctrl_f, nom_f, samples.take(slice(s, s + step)), s, cache, compiled,
                                     key=f"montecarlo-{run}-cases-{s}", pure=False): s for s in starts}
            parts, done = {}, 0
            for fut in as_completed(futures):
                s = futures[fut]
                try:
                    parts[s] = fut.result()
                except KilledWorker as err:
                    raise ClusterError(f"the cases from {s} killed every worker that ran them ({err}); a worker "
                                       "may lack the memory a task needs") from None
                done += len(parts[s]["case"])
                if progress is not None:
                    progress(done)
    finally:
        if cluster is not None:
            cluster.close()
    ordered = [parts[s] for s in starts]
    return {k: np.concatenate([p[k] for p in ordered]) for k in ordered[0]}
